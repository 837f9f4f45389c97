"""The fleet pace: plan time that slows down for the latest vehicle, the same for all.

A verified plan guarantees *relative* timing: every pair stays separated for any relative
offset of the two vehicles within ±``timing_tolerance_s`` (``report.json``). It does not need
the fleet to be on the wall clock. Real vehicles fall behind by different amounts (PX4 SIH was
seen 2–6 s late, one vehicle 2 s more than the other, with the mission speed correction already
at its cap), so the plan clock cannot insist on the absolute schedule: it waits for the latest
vehicle instead.

Plan time ``tau`` runs at a rate ``r(t)`` in ``[min_rate, 1]`` of the flight clock, one rate
for every vehicle (so the relative timing stays what was verified), never backwards:

- the *lag* is the largest timing error (s, positive = late, :mod:`gcs.fly.conformance`) among
  the vehicles flying their plans (airborne, departed, not held, fallen back or finished);
- within ``dead_band_s`` of the plan the target rate is 1; beyond it the target drops by
  ``gain_per_s`` per second of extra lag, down to ``min_rate``
  (:func:`target_rate`);
- the rate moves toward its target by at most ``max_rate_change_per_s`` per second
  (:func:`advance`), so setpoints stay flyable: the setpoint velocity is the plan's times
  ``r`` and its acceleration gains ``v * dr/dt``, which :func:`pace_law` keeps to a fraction of
  the vehicle profile's horizontal acceleration.

:class:`Pace` holds the state (integrated exactly between readings, the rate piecewise linear)
and what is reported (total slow-down, minimum rate, when it paced). Pure, no asyncio.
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


@dataclass(frozen=True)
class PaceLaw:
    """How the pace answers the lag.

    Parameters
    ----------
    dead_band_s : float
        Lag (s) tolerated before slowing down.
    gain_per_s : float
        Target rate drop per second of lag beyond the dead band, 1/s.
    min_rate : float
        Slowest plan rate (plan seconds per flight second), in (0, 1].
    max_rate_change_per_s : float
        Largest change of the rate per flight second, 1/s.
    """

    dead_band_s: float = 0.5
    gain_per_s: float = 1.0
    min_rate: float = 0.5
    max_rate_change_per_s: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 < self.min_rate <= 1.0:
            raise ValueError(f"min_rate must be in (0, 1], got {self.min_rate}")
        if self.dead_band_s < 0 or self.gain_per_s <= 0 or self.max_rate_change_per_s <= 0:
            raise ValueError("dead_band_s >= 0, gain_per_s > 0 and max_rate_change_per_s > 0 "
                             "are required")


def pace_law(timing_tolerance_s: float, *, max_speed_m_s: float, accel_h_m_s2: float,
             min_rate: float = 0.5) -> PaceLaw:
    """The law for a plan: dead band a share of its timing tolerance, the rate's change bounded
    so that ``max_speed_m_s * dr/dt`` stays within :data:`ACCEL_FRACTION` of
    ``accel_h_m_s2``; the target reaches ``min_rate`` at a lag of one tolerance."""
    tol = max(float(timing_tolerance_s), 1e-3)
    band = DEAD_BAND_FRACTION * tol
    gain = (1.0 - min_rate) / max(tol - band, 1e-3)
    change = ACCEL_FRACTION * float(accel_h_m_s2) / max(float(max_speed_m_s), 1e-3)
    return PaceLaw(dead_band_s=band, gain_per_s=max(gain, 1e-3), min_rate=min_rate,
                   max_rate_change_per_s=float(np.clip(change, 1e-3, MAX_RATE_CHANGE_PER_S)))


def target_rate(lag_s, law: PaceLaw):
    """Rate the pace aims at for a lag (s; scalar or array): 1 within the dead band, then down
    by ``gain_per_s`` per second of lag beyond it, never below ``min_rate``."""
    lag = np.asarray(lag_s, dtype=float)
    out = np.clip(1.0 - law.gain_per_s * (lag - law.dead_band_s), law.min_rate, 1.0)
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
    #: Flight-time intervals [start, end] (end None while pacing) with a rate below 1.
    paced: list = field(default_factory=list)

    def at(self, t_s: float) -> float:
        """Plan time at flight time ``t_s`` (an earlier ``t_s`` than the last one answers the
        last plan time: plan time never runs backwards)."""
        if self.law is None:
            return t_s
        if t_s > self.t_s:
            was = self.rate
            self.tau_s, self.rate = advance(self.tau_s, self.rate, self.target, t_s - self.t_s,
                                            self.law.max_rate_change_per_s)
            self.min_rate_seen = min(self.min_rate_seen, self.rate)
            slow = self.rate < 1.0 - 1e-9
            if slow and was >= 1.0 - 1e-9:
                self.paced.append([self.t_s, None])
            elif not slow and self.paced and self.paced[-1][1] is None:
                self.paced[-1][1] = t_s
            self.t_s = t_s
        return self.tau_s

    def steer(self, t_s: float, lag_s: float | None) -> None:
        """A new lag reading at flight time ``t_s`` (None: nobody to wait for)."""
        if self.law is None:
            return
        self.at(t_s)
        self.target = 1.0 if lag_s is None else target_rate(lag_s, self.law)

    def zero(self) -> None:
        """Flight time 0 is plan time 0 (the common start)."""
        self.t_s = self.tau_s = 0.0
        self.rate = self.target = self.min_rate_seen = 1.0
        self.paced = []

    def report(self) -> dict:
        """``slow_down_s`` (flight minus plan time), ``min_rate``, ``paced`` intervals."""
        return {"mode": "off" if self.law is None else "auto",
                "slow_down_s": round(self.t_s - self.tau_s, 3) if self.law else 0.0,
                "min_rate": round(self.min_rate_seen, 3),
                "paced_s": [[round(a, 2), None if b is None else round(b, 2)]
                            for a, b in self.paced],
                "law": None if self.law is None else {
                    "dead_band_s": round(self.law.dead_band_s, 3),
                    "gain_per_s": round(self.law.gain_per_s, 3),
                    "min_rate": self.law.min_rate,
                    "max_rate_change_per_s": round(self.law.max_rate_change_per_s, 4)}}
