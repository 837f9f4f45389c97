"""Conformance of a flying vehicle to its planned 4D trajectory, and the timing correction.

Flying a deconflicted plan only keeps its separation if every vehicle is where the plan says
*when* the plan says. For a vehicle at a live position at shared-clock time ``t``, this finds the
closest point of its planned path near the expected time (vectorised over segments), and reports

- ``timing_error_s``: how late the vehicle is along its path (positive = behind schedule: it is
  where the plan had it ``timing_error_s`` seconds ago);
- ``cross_track_m``: its distance from the planned path.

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
