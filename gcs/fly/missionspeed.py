"""Mission-mode timing correction: a timing error becomes a speed command for the current leg.

:func:`speed_correction` turns a timing error (:func:`gcs.fly.conformance.conformance`)
beyond a threshold into a new ground speed for the current leg of a timed mission
(:class:`MissionLeg`, from :func:`mission_legs`): faster when behind, slower when ahead, so
that the leg ends when planned, bounded by the vehicle's limits (:class:`SpeedPolicy`).

Pure numpy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.autopilot import MAV_CMD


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
    horizon_s, horizon_max_s : float
        The time over which an error is made up, seconds: what is left of the leg (so that it
        ends on time), but at least ``horizon_s`` (near the leg's end or past it) and at most
        ``horizon_max_s`` (on a long leg the error would otherwise linger for most of it).
    min_speed_m_s, max_speed_m_s : float
        Limits of the commanded ground speed, m/s (never below a slower leg's own speed).
    max_factor : float
        The command stays within the leg's speed / max_factor .. speed * max_factor.
    """

    threshold_s: float = 0.6
    threshold_m: float = 2.0
    release_s: float = 0.2
    horizon_s: float = 3.0
    horizon_max_s: float = 6.0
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
    policy: SpeedPolicy = SpeedPolicy(), *, correcting: bool = False, rate: float = 1.0,
) -> float | None:
    """Ground speed for the rest of a mission leg so that it ends on time, or None for "the
    leg's own speed".

    Parameters
    ----------
    timing_error_s : float
        > 0 behind the plan, < 0 ahead (see :func:`gcs.fly.conformance.conformance`),
        seconds.
    leg : MissionLeg
        The leg flown now.
    plan_t_s : float
        The vehicle's plan time now, seconds.
    policy : SpeedPolicy
    correcting : bool
        Whether a correction is already in force (then it holds until the error is within
        ``policy.release_s``; hysteresis).
    rate : float
        Plan seconds per flight second (the fleet pace, :mod:`gcs.fly.pace`): the plan's
        remaining seconds take ``1 / rate`` as long, so the command is that much slower.

    Returns
    -------
    float or None
        Commanded ground speed, m/s. The vehicle is where the plan was ``err`` seconds ago,
        so ``remaining`` seconds of the plan's flight take it ``remaining + err``: the leg's
        speed times ``(remaining + err) / remaining``, bounded, with ``remaining`` the planned
        time left on the leg (``leg.arrive_s - plan_t_s``) within ``policy.horizon_s`` ..
        ``policy.horizon_max_s``. Measured against the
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
    remaining = float(np.clip(leg.arrive_s - plan_t_s, policy.horizon_s,
                              policy.horizon_max_s))
    factor = float(np.clip(rate * (remaining + err) / remaining, 1.0 / policy.max_factor,
                           policy.max_factor))
    return scaled_speed_m_s(leg, factor, policy)


def scaled_speed_m_s(leg: MissionLeg, factor: float, policy: SpeedPolicy) -> float:
    """The leg's commanded speed (m/s) times ``factor``, within the policy's speeds: no
    faster than ``policy.max_speed_m_s``, no slower than ``policy.min_speed_m_s`` (or the
    leg's own speed where that is lower)."""
    low = min(policy.min_speed_m_s, leg.speed_m_s)
    return float(np.clip(leg.speed_m_s * factor, low, policy.max_speed_m_s))
