"""The legs of a waypoint path and what a :class:`VehicleProfile` allows along each.

:func:`leg_limits` gives each leg's length, direction, cruise, acceleration and jerk limits
along the path, and each waypoint's corner speed (see :mod:`gcs.core.motion`); for PX4 also
what its mission controller adds (:class:`Px4Legs`, :mod:`gcs.core.px4motion`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.core import scurve
from gcs.core.profile import MissionMotion, VehicleProfile
from gcs.core.scurve import WPNav

#: A leg shorter than this (m) does not move: it is a hold.
HOVER_M = 0.1


#: A leg steeper than this (|u_h| below it) is vertical: flown at the vertical limit.
VERTICAL_UH = 0.2


#: Turns sharper than this (rad) stop at the waypoint.
STOP_TURN_RAD = math.radians(170.0)


@dataclass(frozen=True)
class LegLimits:
    """Per leg of a waypoint path: geometry and what the profile allows along it (SI).

    ``wpnav``: the legs are flown as ArduCopter flies them (:mod:`gcs.core.scurve`); None:
    one speed profile along the path (PX4).
    """

    length_m: np.ndarray
    unit: np.ndarray
    vmax_m_s: np.ndarray
    accel_m_s2: np.ndarray
    jerk_m_s3: np.ndarray
    vertical: np.ndarray
    corner_m_s: np.ndarray  # per node (n,): 0 at the ends, inf on a straight line
    wpnav: WPNav | None = None
    px4: Px4Legs | None = None  # PX4 missions (:func:`px4_legs`)
    #: per node (n,): where ArduCopter stops whatever the corner (the ends of every path laid
    #: end to end, the top of the takeoff climb, the top of a final vertical descent: the
    #: NAV_LAND); None: only the ends
    stop_node: np.ndarray | None = None

    def take(self, legs: np.ndarray, nodes: np.ndarray) -> LegLimits:
        """The limits of some legs (indices) and nodes, in that order."""
        px4 = None if self.px4 is None else Px4Legs(
            self.px4.speedup_m_s2[legs], self.px4.brake_delay_s[legs], self.px4.radius_m,
            self.px4.lock_s_per_m_s[legs])
        return LegLimits(self.length_m[legs], self.unit[legs], self.vmax_m_s[legs],
                         self.accel_m_s2[legs], self.jerk_m_s3[legs], self.vertical[legs],
                         self.corner_m_s[nodes], self.wpnav, px4,
                         None if self.stop_node is None else self.stop_node[nodes])


def leg_limits(points_enu_m, profile: VehicleProfile, *, takeoff: bool = True,
               starts=None) -> LegLimits:
    """Geometry and limits of the legs between consecutive ``points_enu_m`` (n, 3), metres.

    Every leg must be at least :data:`HOVER_M` long (holds are not legs). ``takeoff``: the
    first point is on the ground, so a vertical first climb is the takeoff (takeoff speed);
    False when flying on from the air (a mission after its takeoff item).

    ``starts``: several paths laid end to end, path ``i`` starting at point ``starts[i]``
    (``starts[0] == 0``). Each path gets its own takeoff and landing rules; the leg from one
    path's last point to the next one's first is a *gap* (:func:`gaps`): it gets unit limits,
    counts as vertical (so both its ends are stops) and is no part of either path.
    """
    p = np.asarray(points_enu_m, dtype=float)
    d = np.diff(p, axis=0)
    length = np.linalg.norm(d, axis=1)
    unit = d / np.where(length > 0, length, 1.0)[:, None]
    uh = np.hypot(unit[:, 0], unit[:, 1])
    uz = np.abs(unit[:, 2])
    up = unit[:, 2] > 0
    vz = np.where(up, profile.climb_m_s, profile.descent_m_s).astype(float)
    n = len(length)
    first, last, gap = _path_legs(n, starts)
    if takeoff:
        k = first[(uz[first] > 0.9) & up[first]]
        vz[k] = np.minimum(vz[k], profile.takeoff_speed_m_s)  # the climb off the pad
    k = last[(uz[last] > 0.9) & ~up[last]]
    vz[k] = np.minimum(vz[k], profile.landing_speed_m_s)  # the final descent to the ground
    with np.errstate(divide="ignore", over="ignore"):  # the where() picks finite ones
        vmax = np.minimum(np.where(uh > 0, profile.speed_h_m_s / uh, np.inf),
                          np.where(uz > 0, vz / uz, np.inf))
        accel = np.minimum(np.where(uh > 0, profile.accel_h_m_s2 / uh, np.inf),
                           np.where(uz > 0, profile.accel_v_m_s2 / uz, np.inf))
        jerk = profile.jerk_m_s3 / np.maximum(np.maximum(uh, uz), 1e-12)
    wpnav = None
    if profile.mission_motion is MissionMotion.SCURVE_LEGS:
        # AC_WPNav: the S-curve's jerk limit holds along the leg whatever its direction
        jerk = np.full(n, float(profile.jerk_m_s3))
        wpnav = WPNav(profile.acceptance_radius_m,
                      scurve.CORNER_ACCEL_SCALE * profile.accel_h_m_s2, profile.accel_v_m_s2)
    corner = np.zeros(n + 1)
    if n >= 2:
        cosd = np.clip(np.einsum("ij,ij->i", unit[:-1], unit[1:]), -1.0, 1.0)
        delta = np.arccos(cosd)
        with np.errstate(divide="ignore"):
            c = np.sqrt(profile.accel_h_m_s2 * profile.acceptance_radius_m
                        / np.tan(np.maximum(delta, 1e-12) / 2))
        c = np.where(delta < 1e-6, np.inf, c)
        c = np.where(delta > STOP_TURN_RAD, 0.0, c)
        corner[1:-1] = c
    vertical = uh < VERTICAL_UH
    # ArduCopter stops at the ends of each path, at the top of the takeoff climb (NAV_TAKEOFF
    # ends at rest; the first waypoint starts from there) and over its landing spot before the
    # final vertical descent (the mission's NAV_LAND: no waypoint next to pass on to)
    stop_node = np.zeros(n + 1, dtype=bool)
    s0 = np.zeros(1, dtype=np.int64) if starts is None else np.asarray(starts, dtype=np.int64)
    stop_node[s0] = stop_node[s0[1:] - 1] = stop_node[n] = True
    if takeoff:
        stop_node[first[(uz[first] > 0.9) & up[first]] + 1] = True
    stop_node[last[vertical[last] & (unit[last, 2] < 0)]] = True
    px4 = None
    if profile.mission_motion is MissionMotion.LOOKAHEAD:
        px4 = px4_legs(unit, accel, jerk, vertical, profile.acceptance_radius_m,
                       profile.accel_h_m_s2)
        # PX4 looks one waypoint ahead and plans to stop at the one after: it passes a
        # waypoint no faster than it can stop on the leg that leaves it
        corner[:-1] = np.minimum(corner[:-1], np.where(
            vertical, np.inf, px4_brake_reach_m_s(0.0, length, accel, px4.brake_delay_s)))
    if gap.size:
        # long enough to reach its unit speed: the solver has no work on it
        length[gap], vmax[gap], accel[gap], jerk[gap] = 1e3, 1.0, 1.0, 1.0
        vertical[gap] = True
        corner[gap] = corner[gap + 1] = 0.0
        if px4 is not None:
            px4.speedup_m_s2[gap], px4.brake_delay_s[gap] = 1.0, 0.0
            px4.lock_s_per_m_s[gap] = 0.0
            after = gap[gap + 1 < n] + 1
            px4.lock_s_per_m_s[after] = 0.0  # a path's first leg starts at rest
    return LegLimits(length, unit, vmax, accel, jerk, vertical, corner, wpnav, px4, stop_node)


def _path_legs(n_legs: int, starts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First legs, last legs and gap legs of paths laid end to end (see :func:`leg_limits`)."""
    s = np.zeros(1, dtype=np.int64) if starts is None else np.asarray(starts, dtype=np.int64)
    ends = np.append(s[1:], n_legs + 1) - 1  # last point of each path
    real = ends > s  # paths of one point have no legs
    return s[real], ends[real] - 1, s[1:] - 1


#: MPC_XY_TRAJ_P: the share of MPC_ACC_HOR PX4 turns a corner with (gcs exports a pass-through
#: waypoint's acceptance radius as the profile's divided by it, so the corner speed is the
#: profile's ``sqrt(a R tan(opening / 2))``).
PX4_XY_TRAJ_P = 0.5


#: Share of the horizontal acceleration PX4 speeds up with along a leg (real PX4 SIH x2, v1.15).
PX4_SPEEDUP_SHARE = 0.6


#: PositionSmoothing::_isTurning: off the direction to the waypoint by more than this (rad,
#: cos 0.98), PX4 keeps the speed it had instead of speeding up.
PX4_ALIGNED_RAD = math.acos(0.98)


@dataclass(frozen=True)
class Px4Legs:
    """What :class:`LegLimits` holds for PX4 missions, per leg (SI)."""

    speedup_m_s2: np.ndarray  # acceleration when speeding up along the leg
    brake_delay_s: np.ndarray  # D = 2 a / j of the slow-down envelope; 0: an S-curve
    radius_m: float  # acceptance radius of a stop (a pass-through one: / PX4_XY_TRAJ_P)
    lock_s_per_m_s: np.ndarray  # after a turn onto the leg: seconds at the corner speed, per m/s


def px4_legs(unit, accel_m_s2, jerk_m_s3, vertical, radius_m: float,
             accel_h_m_s2: float) -> Px4Legs:
    """:class:`Px4Legs` of legs with these unit vectors and along-path limits (arrays, SI)."""
    a = np.asarray(accel_m_s2, dtype=float)
    flat = ~np.asarray(vertical, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        delay = np.where(flat & np.isfinite(a), 2.0 * a / np.asarray(jerk_m_s3, dtype=float), 0.0)
    speedup = np.where(flat, PX4_SPEEDUP_SHARE * a, a)
    # the horizontal turn onto each leg, beyond the ~11° PX4 counts as pointing along it,
    # flown at the corner speed with MPC_XY_TRAJ_P of the acceleration sideways
    u = np.asarray(unit, dtype=float)[:, :2]
    uh = np.linalg.norm(u, axis=1)
    turn = np.zeros(len(u))
    if len(u) >= 2:
        with np.errstate(divide="ignore", invalid="ignore"):
            cos = np.einsum("ij,ij->i", u[:-1], u[1:]) / (uh[:-1] * uh[1:])
        both = flat[:-1] & flat[1:]
        turn[1:] = np.where(both, np.arccos(np.clip(np.nan_to_num(cos, nan=1.0), -1, 1)), 0.0)
    lock = np.maximum(turn - PX4_ALIGNED_RAD, 0.0) / (PX4_XY_TRAJ_P * accel_h_m_s2)
    return Px4Legs(speedup, np.nan_to_num(delay, nan=0.0, posinf=0.0), float(radius_m), lock)


def px4_brake_reach_m_s(end_m_s, distance_m, accel_m_s2, delay_s):
    """PX4's ``computeMaxSpeedFromDistance``: the speed (m/s) it may fly ``distance_m`` (m)
    before a waypoint it must pass at ``end_m_s`` (m/s), with ``delay_s`` = 2 a / j (s)."""
    v = np.asarray(end_m_s, dtype=float)
    a = np.asarray(accel_m_s2, dtype=float)
    ad = a * np.asarray(delay_s, dtype=float)
    with np.errstate(invalid="ignore"):
        out = -ad + np.sqrt(ad * ad + 2.0 * a * np.asarray(distance_m, dtype=float) + v * v)
    return np.maximum(out, v)
