"""Encode a planned 4D trajectory as a MAVLink mission whose flight reproduces its timing.

Layout (see ``docs/mission-files.md``), all in _REL with altitudes
relative to the track's first point (the recorded departure on the ground = the plan's home):

- where the autopilot keeps home in seq 0 (ArduPilot: :attr:`Autopilot.home_at_seq0`), a home
  placeholder there (it overwrites seq 0 with home on upload);
- ``NAV_TAKEOFF`` over the first point to ``max(takeoff_alt_m, first airborne altitude)``;
- for every later point: ``DO_CHANGE_SPEED`` (ground speed = leg length / leg duration) then
  ``NAV_WAYPOINT``; a leg is measured from where the vehicle is when it starts it (the first one
  from the takeoff position over the first point); a leg that does not move (a hover, a wait
  before the start, or the recorded time on the pad and climb-out up to the first airborne point,
  which the takeoff already flies) adds its duration to the hold time (param1) of the waypoint
  before it instead (rounded to the whole seconds ArduPilot keeps, the difference given to
  the next leg);
- ``NAV_LAND`` at the last point (or ``NAV_RETURN_TO_LAUNCH``).

``start_seq`` is the first item after the takeoff: the fleet sets it current and starts every
mission at the shared clock's t = 0. What differs between autopilots (the home item, the yaw of
navigation items) comes from :mod:`gcs.autopilot`. Pure: no I/O, no MAVSDK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.autopilot import MAV_CMD, MAV_FRAME, Autopilot, MissionItem, autopilot_for
from gcs.core.limits import TAKEOFF_ALT_M
from gcs.core.motion import fly_times, path_limits
from gcs.core.trajectory import Trajectory
from gcs.deconflict.retime import Retimed
from gcs.errors import ExportError

__all__ = ["Mission", "MissionItem", "mission_items"]

#: The frame of items without a position (formats.py tells them apart by it).
MAV_FRAME_MISSION = MAV_FRAME.MISSION
_REL = MAV_FRAME.GLOBAL_RELATIVE_ALT

#: A leg shorter than this (m, horizontally and vertically) is a hover: a hold time, not a leg.
HOVER_M = 0.1
#: A point this high above the first one (m) is airborne.
AIRBORNE_M = 1.0
#: Leading points this close (m, horizontally) to the first one, and not above the takeoff
#: altitude, are on the pad or climbing out of it.
PAD_M = 1.0
#: Slowest speed (m/s) a DO_CHANGE_SPEED asks for: autopilots read 0 or less as "no change".
MIN_SPEED_M_S = 0.1


@dataclass(frozen=True)
class Mission:
    """A vehicle's mission.

    Attributes
    ----------
    items : list of MissionItem
    takeoff_seq : int
        Seq of the NAV_TAKEOFF item (its ``z`` is the takeoff altitude, m above home).
    start_seq : int
        First item after the takeoff: set current and start there at the shared t = 0.
    waypoint_points : tuple of int
        For each NAV_WAYPOINT, in order, the index of the trajectory point it flies to.
    warnings : tuple of str
        Legs the vehicle cannot fly as planned (speed clamped or vertical speed too high).
    """

    items: list[MissionItem]
    takeoff_seq: int
    start_seq: int
    waypoint_points: tuple[int, ...] = ()
    warnings: tuple[str, ...] = ()


def deg7(v: float) -> int:
    """Degrees as a MAVLink ``*_INT`` coordinate: degrees x 1e7, rounded."""
    return round(float(v) * 1e7)


def mission_items(
    track: Trajectory,
    *,
    autopilot: str | Autopilot = "px4",
    takeoff_alt_m: float = TAKEOFF_ALT_M,
    end: str = "land",
    acceptance_radius_m: float = 1.0,
    max_speed_h_m_s: float | None = None,
    max_speed_v_m_s: float | None = None,
    timing: Retimed | None = None,
) -> Mission:
    """The mission that flies ``track`` with its timing.

    Parameters
    ----------
    track : Trajectory
        Planned track; its first point is home (on the ground), times on the shared clock (s).
    autopilot : str or Autopilot
        ``"px4"`` or ``"ardupilot"`` (case-insensitive), or the :class:`Autopilot` itself.
    takeoff_alt_m : float
        Lowest takeoff altitude above home, metres.
    end : str
        ``"land"`` (NAV_LAND at the last point) or ``"rtl"`` (NAV_RETURN_TO_LAUNCH).
    acceptance_radius_m : float
        Waypoint acceptance radius (param2), metres.
    max_speed_h_m_s, max_speed_v_m_s : float, optional
        What the vehicle can fly (m/s): faster legs are clamped (horizontal) and flagged.
    timing : Retimed, optional
        The track's retiming with its vehicle profile (``track`` is then its waypoints): the
        mission encodes the modelled flight instead of leg length / leg duration, see
        :func:`timed_items`.

    Returns
    -------
    Mission
    """
    try:
        ap = autopilot_for(autopilot)
    except ValueError as e:
        raise ExportError(f"{track.name}: {e}") from None
    if end not in ("land", "rtl"):
        raise ExportError(f"{track.name}: end must be 'land' or 'rtl', got {end!r}")
    lat, lon, alt = track.geodetic()
    rel = alt - alt[0]
    yaw = ap.nav_yaw_deg
    items: list[MissionItem] = []

    def add(frame, command, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0):
        items.append(MissionItem(len(items), int(frame), int(command), 1 if not items else 0, 1,
                                 float(p1), float(p2), float(p3), float(p4), int(x), int(y),
                                 float(z)))

    if ap.home_at_seq0:
        add(MAV_FRAME.GLOBAL, MAV_CMD.NAV_WAYPOINT, x=deg7(lat[0]), y=deg7(lon[0]), z=alt[0])
    airborne = np.flatnonzero(rel[1:] > AIRBORNE_M)
    first_air = float(rel[1 + airborne[0]]) if airborne.size else 0.0
    takeoff_z = max(float(takeoff_alt_m), first_air)
    takeoff_seq = len(items)
    add(_REL, MAV_CMD.NAV_TAKEOFF, p4=yaw, x=deg7(lat[0]),
        y=deg7(lon[0]), z=takeoff_z)
    start_seq = len(items)
    if timing is not None:
        wp_nodes = _timed_items(timing, add, items, takeoff_z, yaw, end, ap.hold_resolution_s,
                                ap.corner_accel_fraction)
        return Mission(items, takeoff_seq, start_seq, wp_nodes, ())

    wp_points, warnings = _leg_items(track, add, items, rel, takeoff_z, yaw, ap.hold_resolution_s,
                                     acceptance_radius_m, max_speed_h_m_s, max_speed_v_m_s)
    _end_item(add, end, lat[-1], lon[-1], yaw)
    return Mission(items, takeoff_seq, start_seq, tuple(wp_points), tuple(warnings))


def _end_item(add, end: str, lat_deg: float, lon_deg: float, yaw: float) -> None:
    """The mission's last item: ``NAV_LAND`` at the last point, or ``NAV_RETURN_TO_LAUNCH``."""
    if end == "land":
        add(_REL, MAV_CMD.NAV_LAND, p4=yaw, x=deg7(lat_deg), y=deg7(lon_deg), z=0.0)
    else:
        add(_REL, MAV_CMD.NAV_RETURN_TO_LAUNCH)


def _leg_items(track: Trajectory, add, items: list[MissionItem], rel: np.ndarray,
               takeoff_z: float, yaw: float, hold_resolution_s: float,
               acceptance_radius_m: float, max_speed_h_m_s: float | None,
               max_speed_v_m_s: float | None) -> tuple[list[int], list[str]]:
    """The items after the takeoff of a track flown at leg length / leg duration (see the
    module docstring): the waypoints' track points and the warnings about legs too fast."""
    lat, lon, _ = track.geodetic()
    enu = np.asarray(track.enu_m)
    dt = np.diff(track.t_s)
    # Each leg is measured from where the vehicle really is when it starts: after the takeoff
    # that is over the first point at takeoff altitude, not on the ground. A recorded vertical
    # climb to the takeoff altitude is then a wait, and the first leg keeps its time.
    here = enu[0] + np.array([0.0, 0.0, takeoff_z])
    last_wp: int | None = None  # index into items of the latest NAV_WAYPOINT
    wp_points: list[int] = []
    fast_h: list[tuple[int, float]] = []
    fast_v: list[tuple[int, float]] = []
    # The leading points over the pad, no higher than the takeoff altitude, are the recorded
    # ground time and climb-out: the takeoff flies them, their time becomes a wait.
    def settle_hold(wp: int | None) -> float:
        """Round the hold of item ``wp`` to what the autopilot keeps (ArduPilot: whole seconds);
        the seconds it loses or gains go to the next leg, so later points keep their times."""
        if wp is None or hold_resolution_s <= 0:
            return 0.0
        w = items[wp]
        kept = math.floor(w.param1 / hold_resolution_s + 0.5) * hold_resolution_s
        items[wp] = MissionItem(**{**vars(w), "param1": float(kept)})
        return w.param1 - kept

    over_pad = (np.hypot(*(enu[:, :2] - enu[0, :2]).T) < PAD_M) & (rel <= takeoff_z + HOVER_M)
    on_pad = np.cumprod(over_pad).astype(bool)
    for i in range(1, len(track)):
        d = enu[i] - here
        leg_h, leg_v = math.hypot(d[0], d[1]), abs(float(d[2]))
        if (leg_h < HOVER_M and leg_v < HOVER_M) or (on_pad[i] and last_wp is None):
            if last_wp is None:
                # a wait before the first leg: hold over the first point at takeoff altitude
                add(_REL, MAV_CMD.NAV_WAYPOINT, 0.0,
                    acceptance_radius_m, 0.0, yaw, deg7(lat[0]), deg7(lon[0]), takeoff_z)
                last_wp = len(items) - 1
                wp_points.append(0)
            w = items[last_wp]
            items[last_wp] = MissionItem(**{**vars(w), "param1": w.param1 + float(dt[i - 1])})
            continue
        # (a leg never shrinks below half its time for a rounded-up hold before it)
        leg_s = max(float(dt[i - 1]) + settle_hold(last_wp), 0.5 * float(dt[i - 1]))
        speed = math.hypot(leg_h, leg_v) / leg_s
        vs = leg_v / leg_s
        hs = leg_h / leg_s
        if max_speed_h_m_s is not None and hs > max_speed_h_m_s * (1 + 1e-6):
            fast_h.append((i, hs))
            speed = min(speed, math.hypot(max_speed_h_m_s, vs))
        if max_speed_v_m_s is not None and vs > max_speed_v_m_s * (1 + 1e-6):
            fast_v.append((i, vs))
        add(MAV_FRAME.MISSION, MAV_CMD.DO_CHANGE_SPEED, 1.0, max(speed, MIN_SPEED_M_S), -1.0, 0.0)
        add(_REL, MAV_CMD.NAV_WAYPOINT, 0.0, acceptance_radius_m, 0.0,
            yaw, deg7(lat[i]), deg7(lon[i]), rel[i])
        last_wp = len(items) - 1
        wp_points.append(i)
        here = enu[i]
    settle_hold(last_wp)
    return wp_points, _fast_leg_warnings(track.name, fast_h, fast_v, max_speed_h_m_s,
                                         max_speed_v_m_s)


def _fast_leg_warnings(name: str, fast_h: list[tuple[int, float]],
                       fast_v: list[tuple[int, float]], max_speed_h_m_s: float | None,
                       max_speed_v_m_s: float | None) -> list[str]:
    """One line per direction in which legs (``(point, m/s)``) are faster than the limit."""
    warnings = []
    for fast, how, limit, what in ((fast_h, "horizontally", max_speed_h_m_s, "clamped, "),
                                   (fast_v, "vertically", max_speed_v_m_s, "")):
        if fast:
            legs = ", ".join(str(i) for i, _ in fast[:8]) + (", ..." if len(fast) > 8 else "")
            warnings.append(
                f"{name}: {len(fast)} leg(s) (to points {legs}) need up to "
                f"{max(v for _, v in fast):.1f} m/s {how}, more than {limit:g} m/s: "
                f"{what}they will arrive late"
            )
    return warnings


def _timed_items(timing: Retimed, add, items: list[MissionItem], takeoff_z: float, yaw: float,
                 end: str, hold_resolution_s: float = 0.0,
                 corner_accel_fraction: float = 1.0) -> tuple[int, ...]:
    """Mission items for a retimed flight (see :func:`gcs.deconflict.retime.retime`).

    The fleet starts the mission at t = 0 with the vehicle over its pad at the takeoff
    altitude. Then:

    - the leading nodes over the pad (the recorded ground time and climb-out) become one hold
      over the pad at the takeoff altitude, lasting until the flight leaves the last of them;
    - every later node is a ``NAV_WAYPOINT`` (hold time in param1, the profile's acceptance
      radius in param2: with no hold the autopilot passes through it and turns inside that
      radius), preceded by a ``DO_CHANGE_SPEED`` to the leg's cruise speed as ground speed
      (path speed times the leg's horizontal share); a vertical leg has no speed item, the
      autopilot climbs or descends it at its vertical limit, as the retiming assumed;
    - a pass-through waypoint's radius is the profile's divided by the autopilot's
      ``corner_accel_fraction``: PX4 turns with MPC_XY_TRAJ_P = 0.5 of its acceleration limit,
      so at twice the radius it passes the corner at the speed the retiming assumed
      (``sqrt(a r tan(opening / 2))``, :mod:`gcs.core.motion`) instead of 0.71 of it;
    - a final vertical descent to the ground is the ``NAV_LAND`` itself;
    - where the autopilot keeps holds only to ``hold_resolution_s`` (ArduPilot: whole seconds),
      each hold is rounded to what it keeps and the next leg's speed absorbs the difference
      (see :func:`_settle_holds`), so the later waypoints keep their planned times.

    Flying these items with the profile (:func:`gcs.core.motion.fly`) reproduces the retimed
    flight's arrival times. Returns the index of each waypoint's node in ``timing.waypoints``.
    """
    wp = timing.waypoints
    lat, lon, alt = wp.geodetic()
    rel = alt - alt[0]
    nodes = timing.nodes_enu_m
    # node k -> index of its (first) point in the waypoints track
    first_point = [0]
    for i in range(1, len(wp)):
        if float(np.linalg.norm(wp.enu_m[i] - wp.enu_m[i - 1])) > 0:
            first_point.append(i)
    radius = timing.profile.acceptance_radius_m
    m = len(nodes)
    k0 = _climb_out_end(nodes, takeoff_z)
    wp_nodes = [0]
    uh, slow, speed = _commanded_speeds(timing)
    hold = np.array(timing.hold_s, dtype=float)
    wait = _first_wait(timing, k0, takeoff_z, uh, slow, speed, hold, hold_resolution_s)
    add(_REL, MAV_CMD.NAV_WAYPOINT, max(wait, 0.0), radius, 0.0, yaw,
        deg7(lat[0]), deg7(lon[0]), takeoff_z)
    last = m - 1
    lands_vertically = (m >= 2 and uh[-1] < 0.2 and nodes[-1, 2] < nodes[-2, 2])
    stop = last - 1 if (end == "land" and lands_vertically) else last
    for k in range(k0 + 1, stop + 1):
        if uh[k - 1] >= 0.2:
            ground = max(float(speed[k - 1]) * float(uh[k - 1]), MIN_SPEED_M_S)
            add(MAV_FRAME.MISSION, MAV_CMD.DO_CHANGE_SPEED, 1.0, ground, -1.0, 0.0)
        i = first_point[k]
        passes = hold[k] <= 0 and k < stop
        add(_REL, MAV_CMD.NAV_WAYPOINT, float(hold[k]),
            radius / corner_accel_fraction if passes else radius, 0.0, yaw,
            deg7(lat[i]), deg7(lon[i]), float(rel[i]))
        wp_nodes.append(i)
    _end_item(add, end, lat[-1], lon[-1], yaw)
    return tuple(wp_nodes)


def _climb_out_end(nodes: np.ndarray, takeoff_z: float) -> int:
    """The last node of the climb-out: over the pad, rising, no higher than the takeoff."""
    pad = nodes[0]
    m = len(nodes)
    k0 = 0
    while (k0 + 2 < m and math.hypot(*(nodes[k0 + 1, :2] - pad[:2])) < PAD_M
           and nodes[k0 + 1, 2] - pad[2] <= takeoff_z + HOVER_M
           and nodes[k0 + 1, 2] >= nodes[k0, 2] - HOVER_M):
        k0 += 1
    return k0


def _commanded_speeds(timing: Retimed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per leg: the horizontal share of its length, whether its ground speed is below what
    the speed items can ask for (:data:`MIN_SPEED_M_S`), and its path speed with such a ground
    speed raised to the floor (m/s)."""
    lim_unit = np.diff(timing.nodes_enu_m, axis=0)
    lengths = np.linalg.norm(lim_unit, axis=1)
    uh = np.hypot(lim_unit[:, 0], lim_unit[:, 1]) / np.where(lengths > 0, lengths, 1.0)
    slow = (uh >= 0.2) & (np.asarray(timing.speed_m_s) * uh < MIN_SPEED_M_S)
    speed = np.where(slow, MIN_SPEED_M_S / np.where(slow, uh, 1.0), timing.speed_m_s)
    return uh, slow, speed


def _first_wait(timing: Retimed, k0: int, takeoff_z: float, uh: np.ndarray, slow: np.ndarray,
                speed: np.ndarray, hold: np.ndarray, hold_resolution_s: float) -> float:
    """The wait over the pad before the first leg, s; settles ``speed`` and ``hold`` of the
    later legs (in place) so that the mission's waypoints keep their planned times.

    The mission's first leg starts over the pad at the takeoff altitude, where the recorded
    one may have climbed out on a slant: the wait is what makes the vehicle reach the next
    node when the plan does (the model flies the mission's own first leg to find it).
    """
    nodes, flight = timing.nodes_enu_m, timing.flight
    m = len(nodes)
    pad = nodes[0]
    top = np.array([pad[0], pad[1], pad[2] + takeoff_z])
    wait = float(flight.depart_s[k0])
    if k0 + 1 < m and float(np.linalg.norm(nodes[k0 + 1] - top)) >= HOVER_M:
        pts = np.vstack([top, nodes[k0 + 1:]])
        holds = np.concatenate([[0.0], hold[k0 + 1:]])
        _hold_before_slow_legs(pts, speed[k0:], holds, slow[k0:], flight.leg_s[k0:],
                               timing.profile)
        hold[k0 + 1:] = holds[1:]
        rest = fly_times(pts, speed[k0:], holds, timing.profile, takeoff=False)
        wait = max(float(flight.arrive_s[k0 + 1]) - float(rest.arrive_s[1]), 0.0)
        if hold_resolution_s > 0:
            holds[0] = wait
            legs_uh = np.concatenate([[uh[k0]], uh[k0 + 1:]])
            _settle_holds(pts, speed[k0:], holds, legs_uh, flight.arrive_s[k0:],
                          timing.profile, hold_resolution_s)
            wait, hold[k0 + 1:] = float(holds[0]), holds[1:]
    elif hold_resolution_s > 0:
        # the first leg starts where the wait is: no leg between them to absorb a rounding
        wait = _round_to(wait, hold_resolution_s)
        hold[k0 + 1:] = [_round_to(h, hold_resolution_s) for h in hold[k0 + 1:]]
    return wait


def _hold_before_slow_legs(pts: np.ndarray, speed: np.ndarray, holds: np.ndarray,
                           slow: np.ndarray, planned_leg_s: np.ndarray, profile) -> None:
    """Give each leg flown faster than planned (its ground speed raised to the floor the
    speed items can ask for) the time it saves as a hold at the waypoint before it (in place).

    Legs and holds index like ``pts`` (point 0 is the start; leg ``i`` leaves point ``i``);
    the first leg is left alone (the wait over the pad before it absorbs its time). A hold
    makes the vehicle stop at that waypoint, where it would have passed at no more than the
    slow leg's own speed, so the arrival there hardly moves; a second pass flies the legs
    again with those stops.
    """
    legs = np.flatnonzero(slow[1:]) + 1
    if legs.size == 0:
        return
    planned_hold = holds[legs].copy()
    for _ in range(2):
        flown = fly_times(pts, speed, holds, profile, takeoff=False)
        holds[legs] = np.maximum(planned_hold + planned_leg_s[legs] - flown.leg_s[legs], 0.0)


def _round_to(v: float, step: float) -> float:
    return max(math.floor(v / step + 0.5) * step, 0.0)


def _settle_holds(pts: np.ndarray, speed: np.ndarray, holds: np.ndarray, uh: np.ndarray,
                  planned_s: np.ndarray, profile, step_s: float) -> None:
    """Round ``holds`` (in place) to multiples of ``step_s`` and retune ``speed`` (in place).

    Point 0 is the start (t = 0); ``planned_s[j]`` is the planned arrival at point ``j >= 1``.
    Walking the holds in order, the hold that makes the vehicle leave on time (given how late
    the model says it arrives) is rounded down and up to multiples of ``step_s``; for each the
    speed of the leg after it is bisected so the model arrives at the next point when planned,
    and the better one is kept: the rounding is paid by one leg, not by every later waypoint.
    Before a leg with no speed item (vertical: ``uh < 0.2``) the hold is rounded to the nearest
    multiple and the rest left to the next hold.
    """
    n = len(pts)
    lim = path_limits(pts, profile, takeoff=False)  # the same path every time: its limits once

    def arrival(j: int) -> float:
        return float(fly_times(pts, speed, holds, profile, takeoff=False,
                               limits=lim).arrive_s[j])

    for j in range(n - 1):
        if j > 0 and holds[j] <= 0:
            continue
        late = arrival(j) - float(planned_s[j]) if j > 0 else 0.0
        want = max(float(holds[j]) - late, 0.0)
        if uh[j] < 0.2:
            holds[j] = _round_to(want, step_s)
            continue
        # the multiple below or above: whichever the next leg's speed can make good best
        best: tuple[float, float, float] | None = None
        v0 = float(speed[j])
        # a planned stop stays a stop (at least one step): a hold of 0 passes through instead,
        # which changes the arrival the leg before was tuned to
        least = step_s if j > 0 else 0.0
        for kept in sorted({max(math.floor(want / step_s) * step_s, least),
                            max(math.ceil(want / step_s) * step_s, least)}):
            holds[j] = kept
            v = _bisect_speed(arrival, speed, j, float(planned_s[j + 1]),
                              MIN_SPEED_M_S / float(uh[j]), max(10.0 * v0, 100.0))
            # both usually arrive on time: then the one leaving nearer its planned departure
            # (the leg in between is flown at a speed nearer the plan's: less error along it)
            err = round(abs(arrival(j + 1) - float(planned_s[j + 1])), 1) + 1e-3 * abs(kept - want)
            if best is None or err < best[0]:
                best = (err, kept, v)
        assert best is not None
        holds[j], speed[j] = best[1], best[2]


def _bisect_speed(arrival, speed: np.ndarray, j: int, target_s: float, lo: float,
                  hi: float) -> float:
    """Set ``speed[j]`` within [lo, hi] so that ``arrival(j + 1)`` is ``target_s`` (or as near
    as the bounds allow); returns it.

    The answer is the 30-step bisection's (the arrival falls as the speed grows). Its steps
    are decided without flying each: :func:`_narrow` first closes in on the crossing from both
    sides by regula falsi, and a step beyond one of those sides goes the way that side went.
    """
    def late_by(v: float) -> float:
        speed[j] = v
        return arrival(j + 1) - target_s

    f_lo = late_by(lo)
    if f_lo <= 0:  # early even at the slowest: as slow as it goes
        return lo
    f_hi = late_by(hi)
    if f_hi >= 0:  # late even at the fastest
        return hi
    steps = 30
    late, early = _narrow(late_by, (lo, f_lo), (hi, f_hi), (hi - lo) * 0.5 ** (steps + 1))
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        is_late = mid <= late or (mid < early and late_by(mid) > 0)
        if is_late:
            lo = mid
        else:
            hi = mid
    speed[j] = hi
    return hi


def _narrow(late_by, late_at: tuple[float, float], early_at: tuple[float, float],
            width: float) -> tuple[float, float]:
    """Speeds (late, early) closer than ``width`` (or after 24 tries) around where
    ``late_by(v)`` (s, falling in ``v``) turns from > 0 to <= 0, from a late and an early
    (speed, ``late_by``): regula falsi, Illinois-style (the side kept twice has its weight
    halved)."""
    (late, f_late), (early, f_early) = late_at, early_at
    side = 0
    for _ in range(24):
        if early - late <= width:
            break
        v = (late * f_early - early * f_late) / (f_early - f_late)
        if not late < v < early:
            v = 0.5 * (late + early)
        f = late_by(v)
        if f > 0:
            late, f_late = v, f
            f_early = 0.5 * f_early if side == 1 else f_early
            side = 1
        else:
            early, f_early = v, f
            f_late = 0.5 * f_late if side == -1 else f_late
            side = -1
    return late, early
