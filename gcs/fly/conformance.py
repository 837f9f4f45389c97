"""Conformance of a flying vehicle to its planned 4D trajectory, and the timing correction.

Flying a deconflicted plan only keeps its separation if every vehicle is where the plan says
*when* the plan says. For a vehicle at a live position at shared-clock time ``t``, this finds the
closest point of its planned path near the expected time (vectorised over segments), and reports

- ``timing_error_s``: how late the vehicle is along its path (positive = behind schedule: it is
  where the plan had it ``timing_error_s`` seconds ago);
- ``cross_track_m``: its distance from the planned path.

:class:`ConformanceBound` says when a vehicle counts as flying its plan (the monitor then
predicts it along its plan, see :mod:`gcs.fly.intent`), and :func:`fit_plan` applies it to a live
position and velocity, phase by phase: while the plan is on or over its take-off pad and once it
is over its landing spot only the horizontal offset counts (the flight takes off to takeoff
height before the plan's clock starts and lands at the autopilot's rate); in between the timing
error, the horizontal and vertical offsets from the plan, and where the live deviation velocity
takes them within ``look_ahead_s``, must all stay within the bound.

:func:`speed_correction` turns a timing error beyond a threshold into a new ground speed for the
current leg (faster when behind, slower when ahead), bounded by the vehicle's limits.

Pure numpy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core.trajectory import Trajectory


@dataclass(frozen=True)
class Conformance:
    """Where a vehicle is relative to its plan at one instant.

    Attributes
    ----------
    t_s : float
        Shared-clock time of the observation, seconds.
    planned_t_s : float
        Plan time of the closest point of the planned path, seconds.
    timing_error_s : float
        ``t_s - planned_t_s``: > 0 behind schedule, < 0 ahead, seconds.
    cross_track_m : float
        Distance to the planned path, metres.
    along_track_error_m : float
        Distance along the path between the planned position now and the closest point, metres
        (signed like ``timing_error_s``).
    leg : int
        Index of the planned segment the vehicle is on (segment k joins points k and k+1).
    planned_speed_m_s : float
        The plan's ground speed on that leg, m/s.
    """

    t_s: float
    planned_t_s: float
    timing_error_s: float
    cross_track_m: float
    along_track_error_m: float
    leg: int
    planned_speed_m_s: float


def conformance(
    plan: Trajectory, pos_enu_m, t_s: float, *, window_s: float = 30.0
) -> Conformance:
    """Compare a live position with the planned trajectory.

    Parameters
    ----------
    plan : Trajectory
        The planned track, ENU in the same frame as ``pos_enu_m``, shared-clock times.
    pos_enu_m : array_like, shape (3,)
        Live position, ENU metres.
    t_s : float
        Shared-clock time of that position, seconds.
    window_s : float
        Only path points planned within ``t_s ± window_s`` seconds are candidates, so a path
        that passes the same place twice is matched to the right pass.

    Returns
    -------
    Conformance
    """
    t = np.asarray(plan.t_s)
    p = np.asarray(plan.enu_m)
    x = np.asarray(pos_enu_m, dtype=float).reshape(3)
    if len(t) == 1:
        d = float(np.linalg.norm(x - p[0]))
        return Conformance(t_s, float(t[0]), 0.0, d, 0.0, 0, 0.0)
    a, b = p[:-1], p[1:]
    t0, t1 = t[:-1], t[1:]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(ll > 0, np.einsum("ij,ij->i", x - a, ab) / ll, 0.0)
    u = np.clip(u, 0.0, 1.0)
    # A hover (zero-length leg) matches any time in it: take the one closest to now.
    tau = np.where(ll > 0, t0 + u * (t1 - t0), np.clip(t_s, t0, t1))
    d = np.linalg.norm(a + ab * u[:, None] - x, axis=1)
    in_window = (t1 >= t_s - window_s) & (t0 <= t_s + window_s)
    if not in_window.any():
        in_window[:] = True
    # Ties (e.g. a hover point shared by two legs) go to the time nearest to now, and at a
    # corner to the leg that starts there (the one the vehicle is about to fly).
    later = 1e-6 * np.arange(len(d)) / len(d)
    cost = np.where(in_window, d + 1e-3 * np.abs(tau - t_s) - later, np.inf)
    k = int(np.argmin(cost))
    seg_len = np.sqrt(ll)
    speed = seg_len / (t1 - t0)
    err_t = float(t_s - tau[k])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])

    def s_at(tq):  # path length covered by the plan at time tq
        return float(np.interp(tq, t, cum))

    along = s_at(t_s) - s_at(tau[k])
    return Conformance(
        t_s=float(t_s),
        planned_t_s=float(tau[k]),
        timing_error_s=err_t,
        cross_track_m=float(d[k]),
        along_track_error_m=float(along),
        leg=k,
        planned_speed_m_s=float(speed[k]),
    )


@dataclass(frozen=True)
class SpeedPolicy:
    """How timing errors become speed commands.

    Parameters
    ----------
    threshold_s : float
        Correct only when ``|timing_error_s|`` exceeds this, seconds.
    release_s : float
        Go back to the planned speed once the error is within this, seconds (< threshold, so
        the command does not chatter).
    horizon_s : float
        Time over which the error should be made up, seconds.
    min_speed_m_s, max_speed_m_s : float
        Limits of the commanded ground speed, m/s.
    max_factor : float
        The command stays within planned / max_factor .. planned * max_factor.
    """

    threshold_s: float = 1.0
    release_s: float = 0.3
    horizon_s: float = 6.0
    min_speed_m_s: float = 0.5
    max_speed_m_s: float = 12.0
    max_factor: float = 2.0


def speed_correction(
    c: Conformance, policy: SpeedPolicy = SpeedPolicy(), *, correcting: bool = False
) -> float | None:
    """New ground speed for the current leg, or None for "fly the plan's speed".

    Parameters
    ----------
    c : Conformance
    policy : SpeedPolicy
    correcting : bool
        Whether a correction is already in force (then it holds until the error is within
        ``policy.release_s``; hysteresis).

    Returns
    -------
    float or None
        Commanded ground speed, m/s; None when no correction is needed. A leg the plan flies at
        (near) zero speed — a hover — is never sped up: the vehicle waits out its hold.
    """
    err = c.timing_error_s
    limit = policy.release_s if correcting else policy.threshold_s
    if abs(err) <= limit or c.planned_speed_m_s < 0.1:
        return None
    # To make up err seconds over horizon_s, fly (horizon + err) / horizon times as fast.
    factor = (policy.horizon_s + err) / policy.horizon_s
    factor = float(np.clip(factor, 1.0 / policy.max_factor, policy.max_factor))
    return float(
        np.clip(c.planned_speed_m_s * factor, policy.min_speed_m_s, policy.max_speed_m_s)
    )


@dataclass(frozen=True)
class ConformanceBound:
    """How far from its plan a vehicle may be and still count as flying it.

    Parameters
    ----------
    cross_track_h_m, cross_track_v_m : float
        Largest horizontal / vertical offset from the plan's path, metres.
    timing_s : float
        Largest |timing error| along the path, seconds.
    look_ahead_s : float
        The offset the live deviation velocity (live velocity minus the plan's) reaches this
        many seconds from now must be within the bound too, so a vehicle leaving its plan is
        not trusted to follow it any more from the moment it starts leaving.
    """

    cross_track_h_m: float = 2.0
    cross_track_v_m: float = 1.5
    timing_s: float = 1.5
    look_ahead_s: float = 0.5

    def __post_init__(self) -> None:
        if not (self.cross_track_h_m > 0 and self.cross_track_v_m > 0 and self.timing_s > 0
                and self.look_ahead_s >= 0):
            raise ValueError("conformance bounds must be > 0 (look_ahead_s >= 0)")


@dataclass(frozen=True)
class PlanFit:
    """A live position and velocity against the plan, judged by a :class:`ConformanceBound`.

    Attributes
    ----------
    phase : str
        ``"takeoff"`` (plan time before the plan leaves its pad: on it or climbing or hovering
        over it), ``"cruise"`` or ``"landing"`` (over its landing spot), see
        :func:`pad_window_s`.
    along_t_s : float
        Plan time of where the vehicle really is along its plan, seconds (its plan time minus
        its timing error; the plan time itself over the pad).
    offset_enu_m : numpy.ndarray, shape (3,)
        Live position minus the plan's position at ``along_t_s``, metres.
    timing_error_s : float
        Plan time minus ``along_t_s``, seconds (> 0 late).
    conforms : bool
    reason : str
        Why not, when it does not conform ("" when it does).
    """

    phase: str
    along_t_s: float
    offset_enu_m: np.ndarray
    timing_error_s: float
    conforms: bool
    reason: str


def pad_window_s(plan: Trajectory, *, pad_radius_m: float = 0.5) -> tuple[float, float]:
    """Plan times at which the plan leaves its take-off pad and reaches its landing spot.

    Before the first time the plan is on its pad or straight above it (waiting, climbing,
    hovering over it), after the second it is above its landing spot; "above" means within
    ``pad_radius_m`` horizontally (metres). A plan that never leaves its pad: (inf, inf).
    """
    xy = plan.enu_m[:, :2]
    away = np.flatnonzero(np.hypot(*(xy - xy[0]).T) > pad_radius_m)
    if not away.size:
        return float("inf"), float("inf")
    off_end = np.flatnonzero(np.hypot(*(xy - xy[-1]).T) > pad_radius_m)
    # the last point still over the pad, and the first one over the landing spot
    return float(plan.t_s[away[0] - 1]), float(plan.t_s[off_end[-1] + 1])


def fit_plan(plan: Trajectory, pos_enu_m, vel_enu_m_s, t_s: float,
             bound: ConformanceBound = ConformanceBound(), *,
             pad_s: tuple[float, float] | None = None) -> PlanFit:
    """Judge a live position and velocity against the plan at plan time ``t_s``.

    Parameters
    ----------
    plan : Trajectory
        ENU in the frame of ``pos_enu_m``, plan-clock times.
    pos_enu_m, vel_enu_m_s : array_like, shape (3,)
        Live position (m) and velocity (m/s, NaN = unknown: no look-ahead check).
    t_s : float
        Where on its plan's clock the vehicle should be now, seconds.
    bound : ConformanceBound
    pad_s : (float, float), optional
        :func:`pad_window_s` of the plan (computed when not given).
    """
    x = np.asarray(pos_enu_m, dtype=float).reshape(3)
    v = np.asarray(vel_enu_m_s, dtype=float).reshape(3)
    t_leave, t_arrive = pad_s if pad_s is not None else pad_window_s(plan)
    if not np.isfinite(x).all():
        return PlanFit("cruise", t_s, np.full(3, np.nan), 0.0, False, "no position")
    if t_s < t_leave or t_s > t_arrive:
        # Over the pad: the flight is at takeoff height while the plan still climbs (or
        # descends at the autopilot's own rate); only where it is horizontally counts.
        phase = "takeoff" if t_s < t_leave else "landing"
        along = t_s
        c_timing = 0.0
    else:
        c = conformance(plan, x, t_s)
        phase, along, c_timing = "cruise", c.planned_t_s, c.timing_error_s
    here = plan.position_at(along)
    off = x - here
    dt = 0.2
    plan_vel = (plan.position_at(along + dt) - plan.position_at(along - dt)) / (2 * dt)
    dev = off + (v - plan_vel) * bound.look_ahead_s if np.isfinite(v).all() else off
    h_now, h_next = float(np.hypot(off[0], off[1])), float(np.hypot(dev[0], dev[1]))
    b = bound
    reason = ""
    if max(h_now, h_next) > b.cross_track_h_m:
        reason = (f"{h_now:.1f} m off its plan horizontally" if h_now > b.cross_track_h_m else
                  f"leaving its plan horizontally ({h_next:.1f} m in {b.look_ahead_s:g} s)")
    elif phase == "cruise":
        v_now, v_next = abs(float(off[2])), abs(float(dev[2]))
        if abs(c_timing) > b.timing_s:
            reason = f"{abs(c_timing):.1f} s {'late' if c_timing > 0 else 'early'}"
        elif max(v_now, v_next) > b.cross_track_v_m:
            reason = (f"{v_now:.1f} m off its plan vertically" if v_now > b.cross_track_v_m else
                      f"leaving its plan vertically ({v_next:.1f} m in {b.look_ahead_s:g} s)")
    return PlanFit(phase, float(along), off, float(c_timing), not reason, reason)
