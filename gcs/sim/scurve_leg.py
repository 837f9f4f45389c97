"""One leg of the simulated ArduCopter's waypoint navigation: a jerk-limited S-curve in time.

ArduCopter's ``SCurve`` moves a target along a leg from rest to rest: the speed changes with a
jerk that ramps up and down over ``2 ATC_INPUT_TC`` (the ramps' peak jerk is WPNAV_JERK; the
snap limit ``WPNAV_JERK / ramp`` is kept when a ramp has to be narrower), holds WPNAV_ACCEL,
cruises at the leg's speed and slows down the same way. A short leg never cruises: its peak is
the speed whose speed-up fills half of its length. :class:`SCurveLeg` holds a leg's
constant-jerk segments and the motion at their boundaries, and :meth:`SCurveLeg.at` evaluates
the along-track position, speed and acceleration at the leg's own clock in closed form, as the
waypoint navigation advances that clock each tick. :meth:`SCurveLeg.reshaped` is a leg's rest
of the way after a speed change in its cruise (ArduCopter's ``SCurve::set_speed_max``).

ArduCopter's ramps are raised cosines; here each is the constant jerk of the same mean (half
the peak): the same durations, accelerations and speeds at the segments' ends, positions
within 1.5 cm. (With raised cosines the corner check passed 20-40 ms earlier at two corners
of the mission in ``tests/sim/test_wpnav.py``, which moved its track from 0.46 m to 0.57 m
off the planner's model, the law ArduCopter SITL was measured to fly.)

Written for the simulator on its own (it shares no code with the planner's motion model).
Pure, scalars.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: ArduCopter's ATC_INPUT_TC default (s): the jerk ramps over twice that.
INPUT_TC_S = 0.15

@dataclass(frozen=True)
class _Segment:
    duration_s: float
    jerk_m_s3: float  # constant over the segment, signed


def _advance(seg: _Segment, u: float, a: float, v: float, p: float) -> tuple[float, float, float]:
    """(accel, speed, position) ``u`` seconds into ``seg`` from (a, v, p) at its start."""
    j = seg.jerk_m_s3
    return a + j * u, v + a * u + j * u * u / 2.0, p + v * u + a * u * u / 2.0 + j * u ** 3 / 6.0


@dataclass(frozen=True)
class _Pulse:
    """A speed change's shape: ramps of ``ramp_s`` at peak jerk ``jerk_m_s3`` up to the
    acceleration ``accel_m_s2`` (``const_s`` at constant jerk between them), held ``hold_s``."""

    ramp_s: float
    jerk_m_s3: float
    accel_m_s2: float
    const_s: float
    hold_s: float

    @property
    def speed_m_s(self) -> float:
        """The speed change it makes."""
        return self.accel_m_s2 * (self.ramp_s + self.const_s + self.ramp_s + self.hold_s)

    @property
    def duration_s(self) -> float:
        return 4.0 * self.ramp_s + 2.0 * self.const_s + self.hold_s

    def segments(self, sign: float) -> list[_Segment]:
        """The change's seven segments (ramps at half the peak jerk), up (+1) or down (-1)."""
        j = sign * self.jerk_m_s3
        return [_Segment(self.ramp_s, j / 2.0), _Segment(self.const_s, j),
                _Segment(self.ramp_s, j / 2.0), _Segment(self.hold_s, 0.0),
                _Segment(self.ramp_s, -j / 2.0), _Segment(self.const_s, -j),
                _Segment(self.ramp_s, -j / 2.0)]


def _pulse(dv_m_s: float, half_m: float, accel_m_s2: float, jerk_m_s3: float,
           ramp_s: float) -> _Pulse:
    """The fastest speed change up to ``dv_m_s`` whose distance from rest stays within
    ``half_m`` (inf: no limit), at most ``accel_m_s2``, ramps of ``ramp_s`` at ``jerk_m_s3``.

    From rest a change with ramps of width ``r`` at peak jerk ``J`` reaching the acceleration
    ``a`` takes ``a / J + r`` to reach it; the speed gained is ``a (a / J + r + hold)`` and the
    distance covered half the final speed times the whole change's duration.
    """
    dv, half = max(dv_m_s, 0.0), max(half_m, 0.0)
    if dv <= 0.0 or half <= 0.0 or jerk_m_s3 <= 0.0 or accel_m_s2 <= 0.0:
        return _Pulse(0.0, 0.0, 0.0, 0.0, 0.0)
    r = min(ramp_s, math.sqrt(accel_m_s2 * ramp_s / jerk_m_s3))  # the ramps alone fit a
    j = jerk_m_s3 * r / ramp_s
    rise = accel_m_s2 / j + r
    # at full acceleration: limited by the speed, or by the half length
    hold_v = dv / accel_m_s2 - rise
    hold_h = 0.5 * (math.sqrt(rise * rise + 8.0 * half / accel_m_s2) - 3.0 * rise) \
        if math.isfinite(half) else math.inf
    hold = min(hold_v, hold_h)
    if hold >= 0.0:
        a = accel_m_s2
    else:
        hold = 0.0

        def speed(x: float) -> float:  # peak acceleration x, no hold
            return x * (x / j + r)

        def half_of(x: float) -> float:
            return x * (x / j + r) ** 2

        lo, hi = 0.0, accel_m_s2
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if speed(mid) <= dv and half_of(mid) <= half:
                lo = mid
            else:
                hi = mid
        a = lo
    if a >= j * r:
        return _Pulse(r, j, a, a / j - r, hold)
    # too slow or too short for full ramps: one narrower pulse at the same snap limit
    t = min(r, (dv * ramp_s / (2.0 * jerk_m_s3)) ** (1.0 / 3.0))
    if math.isfinite(half):
        t = min(t, (half * ramp_s / (4.0 * jerk_m_s3)) ** 0.25)
    jt = jerk_m_s3 * t / ramp_s
    return _Pulse(t, jt, jt * t, 0.0, 0.0)


class SCurveLeg:
    """A leg's along-track motion in time (see the module docstring).

    Attributes
    ----------
    length_m : float
        The leg's length, m.
    peak_m_s : float
        Its cruise speed (a short leg: the speed it tops out at), m/s.
    slow_down_s : float
        How long its final slow-down to rest lasts, s.
    cruise_from_s, slow_down_from_s : float
        Its own times at which the cruise and the slow-down begin, s.
    duration_s : float
        Its own time at rest at the end, s.
    """

    def __init__(self, segments: list[_Segment], length_m: float, peak_m_s: float,
                 start_m: float, start_m_s: float):
        self.length_m = length_m
        self.peak_m_s = peak_m_s
        self._segments = segments
        self._t0: list[float] = []
        self._state: list[tuple[float, float, float]] = []
        t, state = 0.0, (0.0, start_m_s, start_m)
        for seg in segments:
            self._t0.append(t)
            self._state.append(state)
            state = _advance(seg, seg.duration_s, *state)
            t += seg.duration_s
        self.duration_s = t
        self.cruise_from_s = self._t0[7] if len(segments) > 7 else t
        self.slow_down_from_s = self._t0[8] if len(segments) > 8 else t
        self.slow_down_s = t - self.slow_down_from_s

    @classmethod
    def rest_to_rest(cls, length_m: float, speed_m_s: float, accel_m_s2: float,
                     jerk_m_s3: float, ramp_s: float = 2.0 * INPUT_TC_S) -> SCurveLeg:
        """A leg of ``length_m`` at ``speed_m_s`` at most, from rest to rest."""
        pulse = _pulse(speed_m_s, 0.5 * length_m, accel_m_s2, jerk_m_s3, ramp_s)
        peak = pulse.speed_m_s
        cruise_s = max(length_m - peak * pulse.duration_s, 0.0) / peak if peak > 0 else 0.0
        segs = [*pulse.segments(1.0), _Segment(cruise_s, 0.0), *pulse.segments(-1.0)]
        return cls(segs, length_m, peak, 0.0, 0.0)

    def reshaped(self, t_s: float, speed_m_s: float, accel_m_s2: float, jerk_m_s3: float,
                 ramp_s: float = 2.0 * INPUT_TC_S) -> SCurveLeg | None:
        """The rest of the way from this leg's time ``t_s`` (cruising) after a change to
        ``speed_m_s``: a jerk-limited change, a cruise, the slow-down to rest at the end.
        None when that does not fit in what is left of the leg (or changes nothing)."""
        p, v, _ = self.at(t_s)
        dv = speed_m_s - v
        if abs(dv) < 1e-6 or speed_m_s <= 0:
            return None
        change = _pulse(abs(dv), math.inf, accel_m_s2, jerk_m_s3, ramp_s)
        stop = _pulse(speed_m_s, math.inf, accel_m_s2, jerk_m_s3, ramp_s)
        left = (self.length_m - p - 0.5 * (v + speed_m_s) * change.duration_s
                - 0.5 * speed_m_s * stop.duration_s)
        if left < 0.0:
            return None
        segs = [*change.segments(1.0 if dv > 0 else -1.0),
                _Segment(left / speed_m_s, 0.0), *stop.segments(-1.0)]
        return SCurveLeg(segs, self.length_m, speed_m_s, p, v)

    def at(self, t_s: float) -> tuple[float, float, float]:
        """(position m, speed m/s, acceleration m/s²) along the leg at its own time ``t_s``
        (before its start: where it starts; after its end: at rest at its end)."""
        if t_s >= self.duration_s:
            return self.length_m, 0.0, 0.0
        t = max(t_s, 0.0)
        k = len(self._t0) - 1
        while k > 0 and self._t0[k] > t:
            k -= 1
        a, v, p = _advance(self._segments[k], t - self._t0[k], *self._state[k])
        return min(p, self.length_m), v, a
