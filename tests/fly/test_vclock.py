"""The plan clock that follows the vehicles' own time (``time_boot_ms``)."""

import asyncio

import pytest

from gcs.core.clock import run_virtual
from gcs.fly.vclock import RATE_BASELINE_S, VehicleClock
from gcs.link import VehicleState


def _sleep_loop_s(rate: float, vehicle_s: float) -> tuple[float, float]:
    """Loop seconds a sleep of ``vehicle_s`` started at once takes on a vehicle reporting its
    time at 8 Hz (loop) and running ``rate`` times the loop clock; and the clock's rate then."""
    async def main():
        loop = asyncio.get_running_loop()
        state = VehicleState()
        t0 = loop.time()

        async def report():
            while True:
                state.vehicle_time = (100.0 + rate * (loop.time() - t0), loop.time())
                await asyncio.sleep(0.125)

        async with asyncio.TaskGroup() as tg:
            reporter = tg.create_task(report())
            await asyncio.sleep(0.2)  # a few readings, not yet a measured rate
            clock = VehicleClock([state])
            start = loop.time()
            await clock.sleep(vehicle_s)
            took = loop.time() - start
            reporter.cancel()
        return took, clock.rate()

    return run_virtual(main)


def test_a_sleep_begun_before_the_rate_is_measured_ends_on_the_vehicles_time():
    # a simulator at 8x: 2 vehicle s are 0.25 loop s, not the 2 s of the fallback rate
    # (ArduCopter's 10 s pre-flight auto-disarm then fell between arming and takeoff)
    took, _ = _sleep_loop_s(8.0, 2.0)
    assert took == pytest.approx(0.25, abs=0.15)


def test_a_sleep_at_the_measured_rate():
    took, rate = _sleep_loop_s(8.0, 40.0)
    assert took > RATE_BASELINE_S and rate == pytest.approx(8.0)
    assert took == pytest.approx(5.0, abs=0.15)
    took, _ = _sleep_loop_s(1.0, 3.0)
    assert took == pytest.approx(3.0, abs=0.15)
