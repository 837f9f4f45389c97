"""Conformance of a flying vehicle to its planned 4D trajectory, and the timing correction.

Flying a deconflicted plan only keeps its separation if every vehicle is where the plan says
*when* the plan says. For a vehicle at a live position at shared-clock time ``t``, this finds the
closest point of its planned path near the expected time (vectorised over segments), and reports

- ``timing_error_s``: how late the vehicle is along its path (positive = behind schedule: it is
  where the plan had it ``timing_error_s`` seconds ago);
- ``cross_track_m``: its distance from the planned path.

:func:`speed_correction` turns a timing error beyond a threshold into a new ground speed for the
current leg of a timed mission (:class:`MissionLeg`, from :func:`mission_legs`): faster when
behind, slower when ahead, so that the leg ends when planned, bounded by the vehicle's limits.

Pure numpy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.autopilot import MAV_CMD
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
    """How timing errors become speed commands in mission mode.

    Parameters
    ----------
    threshold_s : float
        Correct only when ``|timing_error_s|`` exceeds this, seconds ...
    threshold_m : float
        ... or, on a faster leg, the distance it stands for at the leg's speed (metres), but
        never less than ``release_s``.
    release_s : float
        Go back to the leg's own speed once the error is within this, seconds (< threshold,
        so the command does not chatter).
    horizon_s : float
        Shortest time over which an error is made up, seconds: a leg is corrected so that it
        ends on time, but within the last ``horizon_s`` of it (or once its planned end has
        passed) the error is spread over this much.
    min_speed_m_s, max_speed_m_s : float
        Limits of the commanded ground speed, m/s (never below a slower leg's own speed).
    max_factor : float
        The command stays within the leg's speed / max_factor .. speed * max_factor.
    """

    threshold_s: float = 0.6
    threshold_m: float = 2.0
    release_s: float = 0.2
    horizon_s: float = 3.0
    min_speed_m_s: float = 0.5
    max_speed_m_s: float = 12.0
    max_factor: float = 2.0


@dataclass(frozen=True)
class MissionLeg:
    """A leg of a timed mission: the ``NAV_WAYPOINT`` it flies to and its speed item.

    Attributes
    ----------
    seq : int
        Seq of the leg's ``NAV_WAYPOINT`` (the mission's current item while flying the leg).
    speed_m_s : float
        Ground speed its ``DO_CHANGE_SPEED`` asks for, m/s (what the mission resets to when
        the leg begins).
    arrive_s : float
        Planned arrival at the waypoint, plan-clock seconds.
    hold_s : float
        The waypoint's hold time as the autopilot keeps it, seconds (0: passed through).
    """

    seq: int
    speed_m_s: float
    arrive_s: float
    hold_s: float


def mission_legs(items, start_seq: int, waypoint_t_s) -> dict[int, MissionLeg]:
    """The timed legs of a mission by waypoint seq.

    ``items`` as uploaded (``gcs.autopilot.MissionItem``), ``waypoint_t_s`` the planned arrival
    at each ``NAV_WAYPOINT`` from ``start_seq`` on (``report.json``). A waypoint right after a
    ``DO_CHANGE_SPEED`` has that speed; one without (the wait over the pad, a vertical leg
    flown at the vertical limit) has ``speed_m_s`` 0: its leg is not sped up or slowed down.
    """
    out: dict[int, MissionLeg] = {}
    wps = [it for it in items[start_seq:] if it.command == MAV_CMD.NAV_WAYPOINT]
    for it, arrive in zip(wps, waypoint_t_s, strict=False):
        before = items[it.seq - 1] if it.seq > 0 else None
        speed = (float(before.param2) if before is not None
                 and before.command == MAV_CMD.DO_CHANGE_SPEED else 0.0)
        out[it.seq] = MissionLeg(it.seq, speed, float(arrive), float(it.param1))
    return out


def speed_correction(
    timing_error_s: float, leg: MissionLeg, plan_t_s: float,
    policy: SpeedPolicy = SpeedPolicy(), *, correcting: bool = False,
) -> float | None:
    """Ground speed for the rest of a mission leg so that it ends on time, or None for "the
    leg's own speed".

    Parameters
    ----------
    timing_error_s : float
        > 0 behind the plan, < 0 ahead (see :func:`conformance`), seconds.
    leg : MissionLeg
        The leg flown now.
    plan_t_s : float
        The vehicle's plan time now, seconds.
    policy : SpeedPolicy
    correcting : bool
        Whether a correction is already in force (then it holds until the error is within
        ``policy.release_s``; hysteresis).

    Returns
    -------
    float or None
        Commanded ground speed, m/s. The vehicle is where the plan was ``err`` seconds ago,
        so what remains of the leg takes the plan ``remaining + err`` seconds where
        ``remaining`` (``leg.arrive_s - plan_t_s``, at least ``policy.horizon_s``) are left:
        the leg's speed times ``(remaining + err) / remaining``, bounded. Measured against the
        leg's commanded speed, not the plan's speed at this instant (which is lower while the
        plan accelerates or slows into a waypoint), and aimed at the leg's end, not a fixed
        horizon, so a leg is neither overdone early nor left to creep. A leg without a speed
        item (a hold, a vertical leg) is never corrected.
    """
    err = timing_error_s
    if leg.speed_m_s <= 0:
        return None
    threshold = max(min(policy.threshold_s, policy.threshold_m / leg.speed_m_s),
                    policy.release_s)
    if abs(err) <= (policy.release_s if correcting else threshold):
        return None
    remaining = max(leg.arrive_s - plan_t_s, policy.horizon_s)
    factor = float(np.clip((remaining + err) / remaining, 1.0 / policy.max_factor,
                           policy.max_factor))
    low = min(policy.min_speed_m_s, leg.speed_m_s)
    return float(np.clip(leg.speed_m_s * factor, low, policy.max_speed_m_s))
