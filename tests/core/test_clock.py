"""Virtual time: sleeps and timeouts follow the loop's jumping clock, and no wall time passes."""

from __future__ import annotations

import asyncio
import time

import pytest

from gcs.core.clock import LoopClock, run_virtual


def test_virtual_sleep_and_timeout_take_no_wall_time():
    async def main():
        loop = asyncio.get_running_loop()
        clock = LoopClock(scale=4.0)
        await asyncio.sleep(100.0)
        with pytest.raises(TimeoutError):
            async with asyncio.timeout(3.0):
                await asyncio.sleep(10.0)
        await clock.sleep(8.0)  # 2 loop seconds
        return loop.time(), clock.now_s()

    wall0 = time.monotonic()
    loop_s, clock_s = run_virtual(main)
    assert loop_s == pytest.approx(105.0)
    assert clock_s == pytest.approx(4.0 * 105.0)
    assert time.monotonic() - wall0 < 1.0


def test_virtual_tasks_interleave_by_time():
    order: list[str] = []

    async def after(delay_s: float, tag: str) -> None:
        await asyncio.sleep(delay_s)
        order.append(tag)

    async def main():
        async with asyncio.TaskGroup() as tg:
            tg.create_task(after(3.0, "c"))
            tg.create_task(after(1.0, "a"))
            tg.create_task(after(2.0, "b"))

    run_virtual(main, start_s=50.0)
    assert order == ["a", "b", "c"]


def test_loop_clock_rejects_bad_scale():
    async def main():
        LoopClock(scale=0.0)

    with pytest.raises(ValueError, match="scale"):
        run_virtual(main)
