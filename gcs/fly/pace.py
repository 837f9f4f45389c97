"""The fleet pace: plan time that gives way to the latest vehicle by its lag and no more.

A verified plan guarantees *relative* timing: every pair stays separated for any relative
offset of the two vehicles within ±``timing_tolerance_s`` (``report.json``). It does not need
the fleet to be on the wall clock. Real vehicles fall behind by different amounts (real
ArduCopter SITL in mission mode ends 11 s behind the plan's clock, PX4 SIH 8 s), so the plan
clock cannot insist on the absolute schedule: it waits for the latest vehicle instead.

Plan time ``tau`` runs at a rate ``r(t)`` of the flight clock, one rate for every vehicle (so
the relative timing stays what was verified), never backwards. The *slow-down* is
``D = t - tau``, how far the plan clock is behind the flight clock.

- The *lag* is the largest timing error (s, positive = late, :mod:`gcs.fly.conformance`) among
  the vehicles flying their plans (airborne, departed, not held, fallen back or finished),
  measured on the paced clock. The latest vehicle is then ``D + lag`` behind the unpaced
  schedule.
- The pace aims at the smallest slow-down that keeps that vehicle within ``dead_band_s`` of
  the plan clock: ``D* = max(0, D + lag - dead_band_s)`` (:func:`wanted_slow_down_s`). So the
  plan clock never falls further behind the flight clock than the latest vehicle really is.
  Once the lag is absorbed the rate is back at 1, so the late vehicle (whose mission-mode
  speed commands are the leg's speed times the rate, :mod:`gcs.fly.conformance_loop`) is
  slowed only while the fleet waits for it, and its speed correction makes up what it can on
  the paced clock. In mission mode it is not slowed with the fleet it is late for either
  (:func:`own_rate`): the latest vehicle, lagging beyond the dead band, flies (from 1.25 bands
  on) its plan's own pace while the others slow down, so it catches up. In trajectory mode
  every vehicle's setpoints run at the fleet's rate (:mod:`gcs.fly.follow`), the latest's
  too (docs/known-limits.md). A law with ``max_rate`` above 1 also gives back slow-down no
  longer needed (the rate above 1, within the speed the vehicle profiles have beyond the
  plan's fastest leg, until ``D = 0``; plan time is never ahead of the flight clock).
  ``gcs fly`` does not by
  default (``FlyOptions.pace_max_rate`` 1): on ``gcs sim`` in mission mode, where every
  vehicle then flies faster than its plan, it raised the 4D error (pad fleet 10, ArduPilot,
  p95 2.81 -> 2.90 m at 1.1, 3.15 m at 1.2) and made a pair on adjacent pads warn.
- The rate moves toward ``D*`` as fast as its bounded change allows without overshooting
  (:func:`target_rate`: the time-optimal law for ``dD/dt = 1 - r`` with ``|dr/dt| <=
  max_rate_change_per_s``, linear near the target), within ``[min_rate, max_rate]``
  (:func:`advance`), so setpoints stay flyable: the setpoint velocity is the plan's times ``r``
  and its acceleration gains ``v * dr/dt``, which :func:`pace_law` keeps to a fraction of the
  vehicle profile's horizontal acceleration.

The earlier law slowed to a rate set by the lag alone. In mission mode the late vehicle's speed
commands are scaled by that rate too, so it stayed as late on the slowed clock as before and the
rate held 0.5 as long as the lag lasted: on real ArduCopter SITL the fleet was slowed 15.2 s for
a vehicle 11.4 s late.

:class:`Pace` holds the state (integrated exactly between readings, the rate piecewise linear)
and what is reported (slow-down now and at its most, rate extremes, when it paced). Pure, no
asyncio.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Share of the plan's timing tolerance a vehicle may lag before the fleet slows down.
DEAD_BAND_FRACTION = 0.5
#: Share of the vehicle profile's horizontal acceleration the pace may add to a setpoint.
ACCEL_FRACTION = 0.25
#: Upper bound of the rate change, 1/s (a slow plan would otherwise allow any).
MAX_RATE_CHANGE_PER_S = 0.2
#: Fastest catch-up rate, whatever speed the profiles have to spare.
MAX_CATCH_UP_RATE = 1.2
#: A vehicle lagging this much less (s) than the latest is not the one the fleet waits for
#: (:func:`own_rate`).
LATEST_S = 0.25
#: :meth:`Pace.at` integrates in steps no longer than this (s), so that a rate above 1 starts
#: braking in time to be back at 1 when the slow-down is all given back.
SUBSTEP_S = 0.05


@dataclass(frozen=True)
class PaceLaw:
    """How the pace answers the lag.

    Parameters
    ----------
    dead_band_s : float
        Lag (s) the latest vehicle may keep on the paced clock.
    gain_per_s : float
        Near the wanted slow-down the rate differs from 1 by ``gain_per_s`` per second of
        slow-down still to gain or give back, 1/s (further away the bounded rate change
        decides, :func:`target_rate`).
    min_rate : float
        Slowest plan rate (plan seconds per flight second), in (0, 1].
    max_rate_change_per_s : float
        Largest change of the rate per flight second, 1/s.
    max_rate : float
        Fastest plan rate while giving slow-down back, >= 1 (1: never).
    """

    dead_band_s: float = 0.5
    gain_per_s: float = 1.0
    min_rate: float = 0.5
    max_rate_change_per_s: float = 0.1
    max_rate: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 < self.min_rate <= 1.0 <= self.max_rate:
            raise ValueError(f"min_rate must be in (0, 1] and max_rate >= 1, got "
                             f"{self.min_rate} and {self.max_rate}")
        if self.dead_band_s < 0 or self.gain_per_s <= 0 or self.max_rate_change_per_s <= 0:
            raise ValueError("dead_band_s >= 0, gain_per_s > 0 and max_rate_change_per_s > 0 "
                             "are required")


def pace_law(timing_tolerance_s: float, *, max_speed_m_s: float, accel_h_m_s2: float,
             min_rate: float = 0.5, max_rate: float = 1.0,
             profile_speed_h_m_s: float | None = None) -> PaceLaw:
    """The law for a plan: dead band a share of its timing tolerance, the rate's change bounded
    so that ``max_speed_m_s * dr/dt`` (the plan's fastest speed) stays within
    :data:`ACCEL_FRACTION` of ``accel_h_m_s2``, and giving back no faster than ``max_rate``
    nor than ``profile_speed_h_m_s / max_speed_m_s`` (the vehicles' speed limit over the
    plan's fastest leg; None: not known, no giving back), at most :data:`MAX_CATCH_UP_RATE`."""
    tol = max(float(timing_tolerance_s), 1e-3)
    speed = max(float(max_speed_m_s), 1e-3)
    change = ACCEL_FRACTION * float(accel_h_m_s2) / speed
    top = 1.0 if profile_speed_h_m_s is None else float(
        np.clip(min(float(profile_speed_h_m_s) / speed, max_rate), 1.0, MAX_CATCH_UP_RATE))
    return PaceLaw(dead_band_s=DEAD_BAND_FRACTION * tol, gain_per_s=1.0, min_rate=min_rate,
                   max_rate_change_per_s=float(np.clip(change, 1e-3, MAX_RATE_CHANGE_PER_S)),
                   max_rate=top)


def wanted_slow_down_s(slow_down_s, lag_s, law: PaceLaw):
    """The smallest slow-down (s) that keeps the latest vehicle within the dead band: it is
    ``slow_down_s + lag_s`` behind the unpaced schedule, so ``max(0, that - dead_band_s)``
    (scalars or arrays)."""
    out = np.maximum(np.asarray(slow_down_s, float) + np.asarray(lag_s, float)
                     - law.dead_band_s, 0.0)
    return float(out) if out.ndim == 0 else out


def target_rate(slow_down_s, wanted_s, law: PaceLaw):
    """Rate (scalar or array) that brings the slow-down ``slow_down_s`` to ``wanted_s`` as
    fast as the bounded rate change allows without overshooting it.

    With ``e = wanted - slow_down`` (s still to lose, > 0, or to give back, < 0) and the slow
    -down changing at ``1 - r``, a rate that can change by ``a`` per second must be back at 1
    when ``e`` reaches 0, so ``|1 - r| <= sqrt(2 a |e|)``; near the target the law is linear,
    ``gain_per_s * |e|``. Bounded to ``[min_rate, max_rate]``.
    """
    e = np.asarray(wanted_s, float) - np.asarray(slow_down_s, float)
    a = law.max_rate_change_per_s
    step = np.minimum(law.gain_per_s * np.abs(e), np.sqrt(2.0 * a * np.abs(e)))
    out = np.clip(1.0 - np.sign(e) * step, law.min_rate, law.max_rate)
    return float(out) if out.ndim == 0 else out


def own_rate(rate, lag_s, latest_lag_s, law: PaceLaw):
    """The rate a vehicle's own speed follows (scalars or arrays): the fleet's ``rate``,
    except for the vehicle the fleet waits for — the latest (``lag_s`` within
    :data:`LATEST_S` of ``latest_lag_s``, the lag the pace follows) and lagging beyond the
    dead band — which flies its plan's own pace (at least 1) once it lags 1.25 dead bands
    (linear in both between).

    The fleet slows down *for* the vehicle it waits for; that one does not slow down with it.
    Were it slowed too (mission mode scales its speed commands by the rate), a vehicle that
    trails the plan clock by a steady delay would trail the slowed clock by the same delay and
    the fleet would go on slowing as long as it flies. Every other vehicle slows with the
    fleet, late or not: on real ArduCopter SITL a vehicle 2 s late but not the latest, let fly
    its own pace, caught up with the plan clock while the latest stayed 3 s behind it, and the
    pair came to 0.90 of the cylinder.
    """
    lag = np.asarray(lag_s, float)
    band = law.dead_band_s
    latest = np.clip(1.0 - (np.asarray(latest_lag_s, float) - lag) / LATEST_S, 0.0, 1.0)
    w = latest * np.clip((lag - band) / max(0.25 * band, 1e-6), 0.0, 1.0)
    r = np.asarray(rate, float)
    out = r + w * (np.maximum(r, 1.0) - r)
    return float(out) if out.ndim == 0 else out


def advance(tau_s: float, rate: float, target: float, dt_s: float,
            max_change_per_s: float) -> tuple[float, float]:
    """Plan time and rate after ``dt_s`` flight seconds with the rate moving linearly toward
    ``target`` at ``max_change_per_s`` (then staying there): the exact integral."""
    dt = max(float(dt_s), 0.0)
    gap = target - rate
    t_ramp = min(abs(gap) / max_change_per_s, dt) if gap else 0.0
    r_end = rate + np.sign(gap) * max_change_per_s * t_ramp
    tau = tau_s + 0.5 * (rate + r_end) * t_ramp + r_end * (dt - t_ramp)
    return float(tau), float(r_end)


@dataclass
class Pace:
    """Plan time of the fleet (see module docstring); ``law=None``: plan time = flight time.

    Call :meth:`at` for the plan time at a flight time (non-decreasing), :meth:`steer` with
    the lag at every conformance tick.
    """

    law: PaceLaw | None = None
    t_s: float = 0.0
    tau_s: float = 0.0
    rate: float = 1.0
    target: float = 1.0
    min_rate_seen: float = 1.0
    max_rate_seen: float = 1.0
    max_slow_down_s: float = 0.0
    #: The lag of the last :meth:`steer` (the latest vehicle's), s; None: nobody flying.
    lag_s: float | None = None
    #: Flight-time intervals [start, end] (end None while pacing) with a rate below 1.
    paced: list = field(default_factory=list)
    #: Per vehicle, (flight time, rate) of its last :meth:`own_rate`.
    _own: dict = field(default_factory=dict)
    #: Flight times of the last two :meth:`steer` calls (the conformance tick).
    _steers: tuple = (None, None)

    @property
    def slow_down_s(self) -> float:
        """Flight time minus plan time, s (>= 0)."""
        return self.t_s - self.tau_s

    def at(self, t_s: float) -> float:
        """Plan time at flight time ``t_s`` (an earlier ``t_s`` than the last one answers the
        last plan time: plan time never runs backwards, nor ahead of the flight clock)."""
        if self.law is None:
            return t_s
        a = self.law.max_rate_change_per_s
        while t_s > self.t_s:
            h = min(t_s - self.t_s, SUBSTEP_S)
            was, target = self.rate, self.target
            up = self.rate - 1.0
            if up > 0 and up * up / (2 * a) + 2 * up * h >= self.slow_down_s:
                # giving back: brake now so as to be at rate 1 when the slow-down is gone
                target = min(target, 1.0)
            tau, self.rate = advance(self.tau_s, self.rate, target, h, a)
            self.t_s += h
            self.tau_s = min(tau, self.t_s)
            self.min_rate_seen = min(self.min_rate_seen, self.rate)
            self.max_rate_seen = max(self.max_rate_seen, self.rate)
            slow = self.rate < 1.0 - 1e-9
            if slow and was >= 1.0 - 1e-9:
                self.paced.append([self.t_s - h, None])
            elif not slow and self.paced and self.paced[-1][1] is None:
                self.paced[-1][1] = self.t_s
            self.max_slow_down_s = max(self.max_slow_down_s, self.slow_down_s)
        return self.tau_s

    def own_rate(self, k: int, lag_s: float) -> float:
        """The rate vehicle ``k``'s own speed follows now, lagging ``lag_s`` on the paced
        clock: :func:`own_rate` against the lag of the last :meth:`steer`, reached with the
        same bounded change as the fleet's rate (a timing error that jumps at a waypoint does
        not make its speed commands jump; real ArduCopter SITL got 8.5 and 11.6 m/s by turns
        every 0.25 s without it). After a gap of more than a tick (held, not departed, no
        speed item: no call) it starts again from the fleet's rate, as a new vehicle does (the
        bounded change over the whole gap would allow any jump)."""
        if self.law is None:
            return self.rate
        want = self.rate if self.lag_s is None else own_rate(self.rate, lag_s, self.lag_s,
                                                             self.law)
        t_was, r_was = self._own.get(k, (self.t_s, self.rate))
        a, b = self._steers
        if a is not None and self.t_s - t_was > 1.5 * (b - a):
            t_was, r_was = self.t_s, self.rate
        step = self.law.max_rate_change_per_s * max(self.t_s - t_was, 0.0)
        r = r_was + float(np.clip(want - r_was, -step, step))
        self._own[k] = (self.t_s, r)
        return r

    def steer(self, t_s: float, lag_s: float | None) -> None:
        """A new lag reading at flight time ``t_s`` (None: nobody to wait for; the slow-down
        stays as it is)."""
        if self.law is None:
            return
        self.at(t_s)
        self._steers = (self._steers[1], t_s)
        self.lag_s = lag_s
        d = self.slow_down_s
        want = d if lag_s is None else wanted_slow_down_s(d, lag_s, self.law)
        self.target = target_rate(d, want, self.law)

    def zero(self) -> None:
        """Flight time 0 is plan time 0 (the common start)."""
        self.t_s = self.tau_s = self.max_slow_down_s = 0.0
        self.rate = self.target = self.min_rate_seen = self.max_rate_seen = 1.0
        self.lag_s = None
        self.paced = []
        self._own = {}
        self._steers = (None, None)

    def report(self) -> dict:
        """``slow_down_s`` (flight minus plan time at the end), ``max_slow_down_s``,
        ``min_rate`` / ``max_rate`` seen, ``paced_s`` intervals (rate below 1), the law."""
        on = self.law is not None
        return {"mode": "auto" if on else "off",
                "slow_down_s": round(self.slow_down_s, 3) if on else 0.0,
                "max_slow_down_s": round(self.max_slow_down_s, 3) if on else 0.0,
                "min_rate": round(self.min_rate_seen, 3),
                "max_rate": round(self.max_rate_seen, 3),
                "paced_s": [[round(a, 2), None if b is None else round(b, 2)]
                            for a, b in self.paced],
                "law": None if self.law is None else {
                    "dead_band_s": round(self.law.dead_band_s, 3),
                    "gain_per_s": round(self.law.gain_per_s, 3),
                    "min_rate": self.law.min_rate,
                    "max_rate": round(self.law.max_rate, 3),
                    "max_rate_change_per_s": round(self.law.max_rate_change_per_s, 4)}}
