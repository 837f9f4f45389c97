"""The plan clock that follows the vehicles' own time.

A plan is a schedule in the vehicles' seconds. A simulator running at a speedup, a loaded
machine, or PX4 in lockstep all make vehicle seconds differ from wall seconds, so timing the
plan by the wall clock leaves vehicles seconds behind it (7–10 s on a 43 s plan was seen on
real SITL). :class:`VehicleClock` instead reads every vehicle's ``time_boot_ms`` (SYSTEM_TIME,
about 1 Hz) and runs the plan clock at the vehicles' rate: the median over vehicles of
the vehicle time elapsed since the clock's zero, extrapolated between messages with each
vehicle's measured rate. Before any vehicle has reported its time, or when none reports it, it
runs at ``fallback_scale`` of the loop clock (``--time-scale`` sets a fixed scale instead and
bypasses all of this).

Pure bookkeeping over :class:`~gcs.link.VehicleState`; time comes from the running loop.
"""

from __future__ import annotations

import asyncio
import math
import statistics
from collections.abc import Sequence

from gcs.link import VehicleState

#: Loop seconds of observation before a vehicle's measured rate is trusted.
RATE_BASELINE_S = 1.0
#: Longest single wait, loop s, of :meth:`VehicleClock.sleep` while no rate is measured yet:
#: the fallback rate may be far from the vehicles' (a simulator at 8x), so it re-aims often.
UNMEASURED_WAIT_S = 0.1


class _Track:
    """One vehicle's time line: first and latest (vehicle s, loop s) readings."""

    def __init__(self) -> None:
        self.first: tuple[float, float] | None = None
        self.latest: tuple[float, float] | None = None

    def update(self, reading: tuple[float, float] | None) -> None:
        if reading is None or reading == self.latest:
            return
        if self.first is None or (self.latest is not None and reading[0] < self.latest[0]):
            self.first = reading  # first reading, or the vehicle rebooted
        self.latest = reading

    @property
    def measured(self) -> bool:
        """Whether its readings span enough loop time for its rate to be trusted."""
        return (self.first is not None and self.latest is not None
                and self.latest[1] - self.first[1] >= RATE_BASELINE_S)

    def rate(self, fallback: float) -> float:
        if not self.measured:
            return fallback
        assert self.first is not None and self.latest is not None
        return max(1e-3, (self.latest[0] - self.first[0]) / (self.latest[1] - self.first[1]))

    def at(self, loop_s: float, fallback: float) -> float | None:
        if self.latest is None:
            return None
        v, stamp = self.latest
        return v + (loop_s - stamp) * self.rate(fallback)


class VehicleClock:
    """Plan seconds since :meth:`zero`, at the rate the vehicles' own clocks run.

    Parameters
    ----------
    states : sequence of VehicleState
        Read on every call (``vehicle_time`` readings).
    fallback_scale : float
        Vehicle seconds per loop second while no vehicle reports its time.
    """

    def __init__(self, states: Sequence[VehicleState], *, fallback_scale: float = 1.0):
        self.states = list(states)
        self.fallback_scale = float(fallback_scale)
        self._tracks = [_Track() for _ in self.states]
        loop_now = asyncio.get_running_loop().time()
        self._zero_loop = loop_now
        self._zero_v: list[float | None] = [None] * len(self.states)
        self._zero_plan = 0.0
        # The flight asks for the time many times per loop step while readings arrive at
        # ~1 Hz: answers are kept until the readings (rate) or also the loop time (now) change.
        self._readings: tuple | None = None
        self._rate: float | None = None
        self._now: tuple[float, float] | None = None
        self.zero()

    def _update(self) -> float:
        loop_now = asyncio.get_running_loop().time()
        readings = tuple(st.vehicle_time for st in self.states)
        if readings != self._readings:
            self._readings = readings
            for tr, reading in zip(self._tracks, readings, strict=True):
                tr.update(reading)
            self._rate = self._now = None
        return loop_now

    def rate(self) -> float:
        """Vehicle seconds per loop second (median over vehicles that report their time)."""
        self._update()
        if self._rate is None:
            rates = [tr.rate(math.nan) for tr in self._tracks]
            rates = [r for r in rates if math.isfinite(r)]
            # a handful of values: statistics.median sorts a small list in ~1 us where
            # numpy.median costs ~20-60 us
            self._rate = float(statistics.median(rates)) if rates else self.fallback_scale
        return self._rate

    def zero(self) -> None:
        """Make now the clock's zero."""
        loop_now = self._update()
        self._zero_loop = loop_now
        self._zero_plan = 0.0
        self._zero_v = [tr.at(loop_now, self.fallback_scale) for tr in self._tracks]
        self._now = None

    def now_s(self) -> float:
        loop_now = self._update()
        if self._now is not None and self._now[0] == loop_now:
            return self._now[1]
        value = self._now_s(loop_now)
        self._now = (loop_now, value)
        return value

    def _now_s(self, loop_now: float) -> float:
        fallback = self.fallback_scale
        elapsed = []
        for k, tr in enumerate(self._tracks):
            v = tr.at(loop_now, fallback)
            if v is None:
                continue
            if self._zero_v[k] is None:
                # First reading after the zero: start this vehicle's time line from the
                # loop clock's estimate of how long ago the zero was.
                self._zero_v[k] = v - (loop_now - self._zero_loop) * tr.rate(fallback)
            zero = self._zero_v[k]
            assert zero is not None
            elapsed.append(v - zero)
        if not elapsed:
            return (loop_now - self._zero_loop) * fallback
        return float(statistics.median(elapsed))

    def to_loop_s(self, duration_s: float) -> float:
        return duration_s / self.rate()

    def age_s(self, loop_stamp: float) -> float:
        """Age in vehicle seconds of a loop-clock stamp."""
        return (asyncio.get_running_loop().time() - loop_stamp) * self.rate()

    async def sleep(self, duration_s: float) -> None:
        """Wait ``duration_s`` vehicle seconds (re-aimed as the measured rate settles)."""
        target = self.now_s() + max(0.0, duration_s)
        while True:
            left = target - self.now_s()
            if left <= 1e-6:
                return
            wait = left / self.rate()
            if not any(tr.measured for tr in self._tracks):
                # at the fallback rate a simulator at 8x would be slept through 8x too long
                wait = min(wait, UNMEASURED_WAIT_S)
            await asyncio.sleep(max(wait, 1e-4))


class ScaledClock:
    """A fixed scale of the loop clock (``--time-scale``): vehicle s = scale * loop s."""

    def __init__(self, scale: float = 1.0):
        if not scale > 0:
            raise ValueError(f"time scale must be > 0, got {scale}")
        self.scale = float(scale)
        self._zero = asyncio.get_running_loop().time()

    def zero(self) -> None:
        self._zero = asyncio.get_running_loop().time()

    def rate(self) -> float:
        return self.scale

    def now_s(self) -> float:
        return (asyncio.get_running_loop().time() - self._zero) * self.scale

    def to_loop_s(self, duration_s: float) -> float:
        return duration_s / self.scale

    def age_s(self, loop_stamp: float) -> float:
        return (asyncio.get_running_loop().time() - loop_stamp) * self.scale

    async def sleep(self, duration_s: float) -> None:
        await asyncio.sleep(max(0.0, duration_s) / self.scale)
