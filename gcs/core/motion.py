"""A kinematic model of a multicopter flying a waypoint mission with a :class:`VehicleProfile`.

The vehicle follows the straight legs between waypoints. Along the path (arc length ``s``) its
speed obeys, per leg:

- a cruise speed: the commanded speed of the leg, never more than the profile allows on that
  leg's slope (``speed_h / |u_h|`` and ``climb / |u_z|`` or ``descent / |u_z|``; the takeoff
  climb and the final descent use the takeoff and landing speeds);
- speed changes with a jerk-limited (S-curve) profile: acceleration ramps up at the jerk limit,
  holds at the acceleration limit, ramps down; a change ``dv`` takes ``dv/a + a/j`` seconds
  (``2 sqrt(dv/j)`` when it never reaches ``a``) and, by symmetry, covers that time times the
  mean of the two speeds;
- at a waypoint it stops (start, end, hold) or passes at the corner speed
  ``sqrt(a_h R / tan(d/2))`` for a turn by ``d`` with acceptance radius ``R`` (the speed at which
  an arc tangent to both legs inside the acceptance radius needs lateral acceleration ``a_h``, as
  PX4 and ArduPilot compute it), capped by both legs' cruise speeds;
- between those constraints it flies as fast as the limits let it (forward/backward pass).

That is PX4's mission motion. ArduCopter flies a mission differently: every leg is its own
rest-to-rest S-curve (never faster than what half the leg reaches from rest), and at a
pass-through waypoint the next leg's S-curve starts while this one slows down, the two adding
up. :mod:`gcs.core.scurve` keeps that law; a profile whose ``mission_motion`` is
:attr:`~gcs.core.profile.MissionMotion.SCURVE_LEGS` is flown with it (:class:`LegLimits`
carries its :class:`~gcs.core.scurve.WPNav`).

:func:`fly` gives the arrival time at every waypoint and a densely sampled trajectory whose
piecewise-linear chords stay within ~0.1 m of the modelled motion. The planner uses it to retime
tracks (``gcs.deconflict.retime``), the tests use it to fly exported missions. Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.core import scurve
from gcs.core.arrays import ranks
from gcs.core.profile import MissionMotion, VehicleProfile
from gcs.core.scurve import WPNav

#: A leg shorter than this (m) does not move: it is a hold.
HOVER_M = 0.1
#: A leg steeper than this (|u_h| below it) is vertical: flown at the vertical limit.
VERTICAL_UH = 0.2
#: Turns sharper than this (rad) stop at the waypoint.
STOP_TURN_RAD = math.radians(170.0)
#: Longest chord of the dense trajectory inside a speed change (s): chord error a dt²/8.
SAMPLE_S = 0.5


def change_time_s(dv_m_s, a_m_s2, j_m_s3):
    """Time (s) of a jerk-limited speed change by ``|dv|`` (m/s) with accel ``a`` and jerk ``j``."""
    dv = np.abs(np.asarray(dv_m_s, dtype=float))
    a = np.asarray(a_m_s2, dtype=float)
    j = np.asarray(j_m_s3, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        full = dv / a + a / j
        short = 2.0 * np.sqrt(dv / j)
    return np.where(dv <= 0, 0.0, np.where(dv >= a * a / j, full, short))


def change_distance_m(v1_m_s, v2_m_s, a_m_s2, j_m_s3):
    """Distance (m) a jerk-limited change from ``v1`` to ``v2`` (m/s) covers."""
    v1 = np.asarray(v1_m_s, dtype=float)
    v2 = np.asarray(v2_m_s, dtype=float)
    return 0.5 * (v1 + v2) * change_time_s(v2 - v1, a_m_s2, j_m_s3)


def reach_m_s(v_m_s: float, length_m: float, a: float, j: float) -> float:
    """Fastest speed (m/s) reachable from ``v`` (m/s) within ``length_m`` (closed form)."""
    if length_m <= 0:
        return v_m_s
    if math.isinf(a) or math.isinf(j):
        return math.inf
    # change reaching the full acceleration: dv^2/a + dv (2v/a + a/j) + 2va/j - 2L = 0
    b = 2 * v_m_s / a + a / j
    c = 2 * v_m_s * a / j - 2 * length_m
    dv = (-b + math.sqrt(max(b * b - 4 * c / a, 0.0))) / (2 / a)
    if dv >= a * a / j:
        return v_m_s + dv
    # short change: with x = sqrt(dv), x^3 + 2v x - L sqrt(j) = 0 (one real root, Cardano)
    p, q = 2 * v_m_s, -length_m * math.sqrt(j)
    r = math.sqrt(q * q / 4 + p**3 / 27)
    x = math.copysign(abs(-q / 2 + r) ** (1 / 3), -q / 2 + r) + math.copysign(
        abs(-q / 2 - r) ** (1 / 3), -q / 2 - r)
    for _ in range(2):  # Newton polish: the two cube roots cancel when v is small
        x -= (x**3 + p * x + q) / (3 * x * x + p)
    return v_m_s + x * x


def _change_s(u_s, v1, dv, a, j):
    """Distance covered ``u_s`` seconds into a jerk-limited change from ``v1`` by ``dv``.

    Every argument may be an array (they broadcast): one call serves the samples of all legs.
    """
    u = np.asarray(u_s, dtype=float)
    v1 = np.asarray(v1, dtype=float)
    dv = np.asarray(dv, dtype=float)
    a = np.asarray(a, dtype=float)
    j = np.asarray(j, dtype=float)
    sg = np.where(dv >= 0, 1.0, -1.0)
    mag = np.abs(dv)
    plain = (mag <= 0) | np.isinf(a) | np.isinf(j)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ap = np.where(mag >= a * a / j, a, np.sqrt(mag * j))
        t1 = ap / j
        t2 = np.maximum(mag / ap - ap / j, 0.0)
        s1 = v1 * t1 + sg * j * t1**3 / 6
        va = v1 + sg * j * t1**2 / 2
        s2 = s1 + va * t2 + sg * ap * t2**2 / 2
        vb = va + sg * ap * t2
        p1 = np.minimum(u, t1)
        out = np.where(u <= t1, v1 * p1 + sg * j * p1**3 / 6, 0.0)
        w = np.clip(u - t1, 0.0, t2)
        out = np.where((u > t1) & (u <= t1 + t2), s1 + va * w + sg * ap * w**2 / 2, out)
        z = np.clip(u - t1 - t2, 0.0, t1)
        out = np.where(u > t1 + t2, s2 + vb * z + sg * (ap * z**2 / 2 - j * z**3 / 6), out)
    return np.where(plain, v1 * u, out)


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


@dataclass(frozen=True)
class Flight:
    """What :func:`fly` computed.

    Attributes
    ----------
    arrive_s : numpy.ndarray (n,)
        Arrival time at each waypoint, seconds (the first: the start time).
    depart_s : numpy.ndarray (n,)
        Departure time from each waypoint (arrival plus its hold), seconds.
    node_speed_m_s : numpy.ndarray (n,)
        Speed when passing each waypoint (0 where it stops), m/s.
    peak_m_s : numpy.ndarray (n - 1,)
        Highest speed on each leg, m/s.
    cruise_m_s : numpy.ndarray (n - 1,)
        The cruise speed each leg was flown with (commanded speed capped by the limits), m/s.
    leg_s : numpy.ndarray (n - 1,)
        Duration of each leg, seconds.
    t_s, enu_m : numpy.ndarray
        Dense samples of the flight (strictly increasing times; holds as two samples).
    """

    arrive_s: np.ndarray
    depart_s: np.ndarray
    node_speed_m_s: np.ndarray
    peak_m_s: np.ndarray
    cruise_m_s: np.ndarray
    leg_s: np.ndarray
    t_s: np.ndarray
    enu_m: np.ndarray


def _tchange(dv: float, a: float, j: float) -> float:
    """Scalar :func:`change_time_s` (the solver's inner loop runs on a few legs at a time)."""
    dv = abs(dv)
    if dv <= 0:
        return 0.0
    if math.isinf(a) or math.isinf(j):
        return 0.0
    return dv / a + a / j if dv >= a * a / j else 2.0 * math.sqrt(dv / j)


def _dchange(v1: float, v2: float, a: float, j: float) -> float:
    return 0.5 * (v1 + v2) * _tchange(v2 - v1, a, j)


def _dchange_dv(w: float, v: float, a: float, j: float) -> float:
    """Derivative of :func:`_dchange` ``(w, v)`` in ``v`` for ``v >= w`` (m/s per m/s)."""
    x = v - w
    if x <= 0:
        return math.inf  # a short change starts with an infinite slope
    if x >= a * a / j:
        return 0.5 * (x / a + a / j) + 0.5 * (w + v) / a
    return math.sqrt(x / j) + 0.5 * (w + v) / math.sqrt(x * j)


def _peak(w0: float, w1: float, cruise: float, length: float, a: float, j: float) -> float:
    """Highest speed on a leg: its cruise speed, or lower when the leg is too short.

    The distance to speed up from ``w0`` to ``v`` and slow down to ``w1`` grows with ``v``.
    Equal end speeds have a closed form (half the leg from the end speed); otherwise its root
    at ``length`` is bracketed and found by Newton steps in ``sqrt(v - max(w0, w1))`` that aim
    a hair past the root (so the bracket closes from both sides), bisecting where a step would
    leave the bracket; the answer is the side that fits, within ~1e-12 m/s of the root.
    Only for a leg too short for ``max(cruise, w0, w1)``: the caller (:func:`solve`) has
    tested that already.
    """
    top = max(cruise, w0, w1)
    if w0 == w1:
        # symmetric: the peak is what half the leg reaches from the end speed (closed form),
        # nudged down to the side that fits
        v = min(reach_m_s(w0, 0.5 * length, a, j), top)
        for _ in range(4):
            if _dchange(w0, v, a, j) + _dchange(v, w1, a, j) <= length or v <= w0:
                return max(v, w0)
            v -= 1e-12 * (1.0 + v)
    # Newton in x = sqrt(v - max(w0, w1)), where the distance is smooth (in v its slope is
    # infinite at the start of a short change)
    wm = max(w0, w1)
    lo, hi = 0.0, math.sqrt(top - wm)
    x = hi
    for _ in range(100):
        v = wm + x * x
        f = _dchange(w0, v, a, j) + _dchange(v, w1, a, j) - length
        if f <= 0:
            lo = x
        else:
            hi = x
        eps = 2e-14 * (1.0 + hi)
        if hi - lo <= 10 * eps:
            break
        slope = 2 * x * (_dchange_dv(w0, v, a, j) + _dchange_dv(w1, v, a, j)) if x > 0 \
            else math.inf
        nxt = x - f / slope - math.copysign(eps, f) if math.isfinite(slope) and slope > 0 \
            else 0.5 * (lo + hi)
        x = nxt if lo < nxt < hi else 0.5 * (lo + hi)
    return wm + lo * lo


def solve(lim: LegLimits, speed_m_s, stops) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                    np.ndarray]:
    """Node speeds, leg peak speeds, cruise speeds and leg durations (no sampling).

    ``speed_m_s`` (n - 1,) are the commanded path speeds, ``stops`` (n,) a mask of waypoints
    the vehicle stops at (besides the first and last). Paths laid end to end
    (``leg_limits(..., starts=...)``) are solved in one call. The passes run leg by leg: on
    the few legs of a planned track numpy's per-call cost is more than the loop's (a
    vectorised version measured 2-5x slower on 3-80 legs). ArduCopter's law
    (``lim.wpnav``) is solved leg by leg in closed form instead (:func:`_solve_wpnav`).
    """
    w, peak, cruise, dur, *_ = _solve(lim, speed_m_s, stops)
    return w, peak, cruise, dur


def _solve(lim: LegLimits, speed_m_s, stops) -> tuple:
    """:func:`solve`, and for ArduCopter's law also its curves and overlaps."""
    n = lim.length_m.size
    cruise = np.minimum(np.asarray(speed_m_s, dtype=float), lim.vmax_m_s)
    cruise = np.where(lim.vertical, lim.vmax_m_s, cruise)
    cap = lim.corner_m_s.copy()
    cap[np.asarray(stops, dtype=bool)] = 0.0
    if n:
        cap[1:-1] = np.minimum(cap[1:-1], np.minimum(cruise[:-1], cruise[1:]))
        # vertical legs start and end at rest (PX4 stops around a vertical leg)
        cap[:-1] = np.where(lim.vertical, 0.0, cap[:-1])
        cap[1:] = np.where(lim.vertical, 0.0, cap[1:])
    cap[0] = cap[-1] = 0.0
    if lim.px4 is not None:
        return _solve_px4(lim, cruise, cap)
    if lim.wpnav is not None:
        # ArduCopter decides at each corner itself (even a reversal, even onto or off a
        # vertical leg, can overlap), except where its mission has it stop
        passes = ~np.asarray(stops, dtype=bool)
        if lim.stop_node is not None:
            passes &= ~lim.stop_node
        passes[0] = passes[-1] = False
        return _solve_wpnav(lim, cruise, passes)
    w = cap.tolist()
    L, A, J = lim.length_m.tolist(), lim.accel_m_s2.tolist(), lim.jerk_m_s3.tolist()
    C = cruise.tolist()
    for k in range(n):
        w[k + 1] = min(w[k + 1], reach_m_s(w[k], L[k], A[k], J[k]))
    for k in range(n - 1, -1, -1):
        w[k] = min(w[k], reach_m_s(w[k + 1], L[k], A[k], J[k]))
    peak, dur = [0.0] * n, [0.0] * n
    for k in range(n):
        a, j, w0, w1 = A[k], J[k], w[k], w[k + 1]
        # most legs reach their cruise speed (the first test of _peak): the changes into and
        # out of it are then the leg's own, computed once
        vp = max(C[k], w0, w1)
        t1, t2 = _tchange(vp - w0, a, j), _tchange(vp - w1, a, j)
        d1, d2 = 0.5 * (w0 + vp) * t1, 0.5 * (vp + w1) * t2
        if d1 + d2 > L[k]:
            vp = _peak(w0, w1, C[k], L[k], a, j)
            t1, t2 = _tchange(vp - w0, a, j), _tchange(vp - w1, a, j)
            d1, d2 = 0.5 * (w0 + vp) * t1, 0.5 * (vp + w1) * t2
        cruise_t = max(L[k] - d1 - d2, 0.0) / vp if vp > 0 else 0.0
        peak[k] = vp
        dur[k] = t1 + t2 + cruise_t
    return np.array(w), np.array(peak), cruise, np.array(dur)


def _solve_wpnav(lim: LegLimits, cruise: np.ndarray, passes: np.ndarray) -> tuple:
    """ArduCopter's law (:mod:`gcs.core.scurve`): node speeds, peaks, cruise speeds and leg
    durations (arrival to departure, the overlaps split at their middles), the curves and the
    overlaps (s, per node)."""
    assert lim.wpnav is not None
    c = scurve.curves(lim.length_m, cruise, lim.accel_m_s2, lim.jerk_m_s3, lim.wpnav.ramp_s)
    r, w = scurve.overlaps(c, lim.unit, cruise, passes, lim.wpnav)
    dur = c.duration_s - 0.5 * (r[:-1] + r[1:])
    return w, c.peak_m_s, cruise, dur, c, r


def fly(points_enu_m, speed_m_s, hold_s, profile: VehicleProfile, *, start_s: float = 0.0,
        sample_s: float = SAMPLE_S, takeoff: bool = True) -> Flight:
    """Fly waypoints ``points_enu_m`` (n, 3) with commanded path speeds and holds.

    Parameters
    ----------
    points_enu_m : array (n, 3)
        Waypoints, metres ENU; consecutive ones at least :data:`HOVER_M` apart.
    speed_m_s : array (n - 1,)
        Commanded speed along each leg, m/s (capped by the profile on that leg); > 0 on
        every leg (ValueError naming the leg otherwise).
    hold_s : array (n,)
        Time to hold at each waypoint after arriving (s); the vehicle stops where it is > 0.
    profile : VehicleProfile
    start_s : float
        Departure time from the first waypoint (after its hold), seconds.
    sample_s : float
        Longest chord (s) of the dense samples inside a speed change.
    takeoff : bool
        The first point is on the ground (see :func:`leg_limits`).
    """
    return fly_many([(points_enu_m, speed_m_s, hold_s, start_s)], profile, sample_s=sample_s,
                    takeoff=takeoff)[0]


def fly_many(paths, profile: VehicleProfile, *, sample_s: float = SAMPLE_S,
             takeoff: bool = True) -> list[Flight]:
    """:func:`fly` for several paths with one profile, in one pass over all their legs.

    ``paths`` holds ``(points_enu_m, speed_m_s, hold_s, start_s)`` per path. The paths are
    laid end to end (``leg_limits(..., starts=...)``), solved and sampled together; each one's
    :class:`Flight` is what :func:`fly` gives it alone (its clock and arc length are summed
    on their own, in the same order).
    """
    pts = [np.asarray(p, dtype=float).reshape(-1, 3) for p, *_ in paths]
    for i, (p, (_, v, _, _)) in enumerate(zip(pts, paths, strict=True)):
        _check_speeds(p, v, f"path {i} " if len(paths) > 1 else "")
    sizes = np.array([len(p) for p in pts], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    hold = np.concatenate([np.asarray(h, dtype=float).reshape(-1) for _, _, h, _ in paths])
    gap = np.ones(1)
    speed = np.concatenate([z for i, (_, v, _, _) in enumerate(paths)
                            for z in ((np.asarray(v, dtype=float).reshape(-1),)
                                      + ((gap,) if i + 1 < len(paths) else ()))])
    nodes = np.concatenate(pts)
    lim = leg_limits(nodes, profile, takeoff=takeoff, starts=starts)
    return fly_laid(lim, nodes, speed, hold, starts, [t0 for *_, t0 in paths],
                    sample_s=sample_s)


def _check_speeds(points_enu_m: np.ndarray, speed_m_s, where: str) -> None:
    """ValueError naming the first leg that moves (length > 0) with no positive speed: the
    model would fly it in no time (or not at all)."""
    v = np.asarray(speed_m_s, dtype=float).reshape(-1)
    moves = np.linalg.norm(np.diff(points_enu_m, axis=0), axis=1) > 0
    if v.size != moves.size:
        raise ValueError(f"{where}{moves.size} legs but {v.size} speeds")
    bad = np.flatnonzero(moves & ~(v > 0))
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{where}leg {k} (waypoint {k} -> {k + 1}): commanded speed "
                         f"{v[k]:g} m/s, must be > 0")


def fly_laid(lim: LegLimits, nodes_enu_m: np.ndarray, speed_m_s: np.ndarray,
             hold_s: np.ndarray, starts: np.ndarray, start_s, *,
             sample_s: float = SAMPLE_S) -> list[Flight]:
    """The flights of paths already laid end to end (:func:`fly_many`'s second half, for a
    caller that has their :class:`LegLimits`): ``nodes_enu_m`` (n, 3) m, ``speed_m_s`` per
    leg (the legs joining two paths included, at 1 m/s), ``hold_s`` per node, ``starts`` the
    first node of each path, ``start_s`` each path's start time, s."""
    hold = hold_s
    sizes = np.diff(np.append(starts, len(nodes_enu_m))).astype(np.int64)
    pts = [nodes_enu_m[s0:s0 + m] for s0, m in zip(starts.tolist(), sizes.tolist(), strict=True)]
    w, peak, cruise, dur, *curved = _solve(lim, speed_m_s, hold > 0)
    # each path's clock and arc length summed on their own: start, hold 0, leg 0, hold 1, ...
    arrive, depart, s_node = np.empty(hold.size), np.empty(hold.size), np.empty(hold.size)
    for t0, s0, m in zip(start_s, starts.tolist(), sizes.tolist(), strict=True):
        steps = np.empty(2 * m)
        steps[0], steps[1::2], steps[2::2] = t0, hold[s0:s0 + m], dur[s0:s0 + m - 1]
        acc = np.cumsum(steps)
        depart[s0:s0 + m] = acc[1::2]
        arrive[s0], arrive[s0 + 1:s0 + m] = t0, acc[2::2]
        s_node[s0] = 0.0
        s_node[s0 + 1:s0 + m] = np.cumsum(lim.length_m[s0:s0 + m - 1])
    if curved:
        c, r = curved
        t, xyz, path = _samples_wpnav(lim, c, r, nodes_enu_m, hold, arrive, depart, starts,
                                      sample_s)
    else:
        t, s, path = _samples(lim, w, peak, dur, hold, arrive, depart, s_node, starts,
                              sample_s)
    cuts = np.cumsum(np.bincount(path, minlength=len(pts)))[:-1]
    per = np.split(xyz, cuts) if curved else np.split(s, cuts)
    out = []
    for p, s0, m, tp, q in zip(pts, starts.tolist(), sizes.tolist(), np.split(t, cuts), per,
                               strict=True):
        keep = np.concatenate([[True], np.diff(tp) > 1e-9])
        tp, q = tp[keep], q[keep]
        if curved:
            enu = q
        else:
            sn = s_node[s0:s0 + m]
            # a hold repeats the arc length; interp gives the same point, which is what we want
            enu = np.stack([np.interp(q, sn, p[:, i]) for i in range(3)], axis=1)
        legs = slice(s0, s0 + m - 1)
        out.append(Flight(arrive[s0:s0 + m], depart[s0:s0 + m], w[s0:s0 + m], peak[legs],
                          cruise[legs], dur[legs], tp, enu))
    return out


def _samples(lim: LegLimits, w, peak, dur, hold, arrive, depart, s_node, starts,
             sample_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense (time, arc length, path) samples of every leg of every path at once: chords at most
    ``sample_s`` apart inside each speed change, one chord over the cruise, the holds as
    repeated points. ``s_node``: each path's own arc length at its nodes; the legs between
    paths (their ``starts``) have no samples."""
    n = lim.length_m.size
    real = np.ones(n, dtype=bool)
    real[starts[1:] - 1] = False
    a, j = lim.accel_m_s2, lim.jerk_m_s3
    up = a if lim.px4 is None else lim.px4.speedup_m_s2
    w0, w1 = w[:-1], w[1:]
    t_a = change_time_s(peak - w0, up, j)
    t_b = change_time_s(peak - w1, a, j)
    env = None
    if lim.px4 is not None:
        env = _px4_envelope(peak, w1, a, lim.px4)
        t_b = np.where(env[0], env[1] + env[2], t_b)
    d_a = 0.5 * (w0 + peak) * t_a
    # PX4: a leg after a turn begins with K w0 seconds at w0 (the speed-up follows)
    lock = np.zeros(n) if lim.px4 is None else lim.px4.lock_s_per_m_s * w0
    t_c = dur - lock - t_a - t_b
    legs = np.arange(n)
    n_a = np.where(real & (t_a > 0), np.maximum(1, np.ceil(t_a / sample_s)), 0).astype(np.int64)
    n_b = np.where(real & (t_b > 0), np.maximum(1, np.ceil(t_b / sample_s)), 0).astype(np.int64)
    if env is not None:
        # along the envelope, then one more sample: the waypoint after the tail
        n_env = np.where(real & env[0] & (env[1] > 0),
                         np.maximum(1, np.ceil(env[1] / sample_s)), 0).astype(np.int64)
        n_b = np.where(env[0], n_env + (env[2] > 0), n_b)
    has_c = real & (t_c > 1e-9)
    # speed-up samples
    ka, ia = _ranks(n_a)
    ua = t_a[ka] * ia / n_a[ka]
    ta = depart[ka] + lock[ka] + ua
    sa = (s_node[ka] + lock[ka] * w0[ka]
          + _change_s(ua, w0[ka], peak[ka] - w0[ka], up[ka], j[ka]))
    # end of the cruise
    kc = legs[has_c]
    tc = depart[kc] + lock[kc] + t_a[kc] + t_c[kc]
    sc = s_node[kc] + lock[kc] * w0[kc] + d_a[kc] + peak[kc] * t_c[kc]
    # slow-down samples
    kb, ib = _ranks(n_b)
    ub = t_b[kb] * ib / n_b[kb]
    tb = depart[kb] + lock[kb] + t_a[kb] + t_c[kb] + ub
    db = _change_s(ub, peak[kb], w1[kb] - peak[kb], a[kb], j[kb])
    if env is not None and lim.px4 is not None:
        on = env[0][kb]
        ue, de = _px4_envelope_at(np.minimum(ib / np.maximum(n_env[kb], 1), 1.0), peak[kb],
                                  env[3][kb], a[kb], lim.px4.brake_delay_s[kb])
        # past the envelope's end: the tail at the waypoint speed (snapped to it below)
        past = on & (ib > n_env[kb])
        ue = np.where(past, t_b[kb], ue)
        de = np.where(past, de + env[3][kb] * env[2][kb], de)
        ub, db = np.where(on, ue, ub), np.where(on, de, db)
        tb = depart[kb] + lock[kb] + t_a[kb] + t_c[kb] + ub
    sb = (s_node[kb] + lock[kb] * w0[kb] + d_a[kb] + np.maximum(peak[kb] * t_c[kb], 0.0)
          + db)
    # a leg with no sample gets one: its end
    ke = legs[real & (n_a == 0) & ~has_c & (n_b == 0)]
    leg = np.concatenate([ka, kc, kb, ke])
    phase = np.concatenate([np.zeros(ka.size), np.ones(kc.size), np.full(kb.size, 2),
                            np.full(ke.size, 3)])
    rank = np.concatenate([ia, np.zeros(kc.size), ib, np.zeros(ke.size)])
    tt = np.concatenate([ta, tc, tb, arrive[ke + 1]])
    ss = np.concatenate([sa, sc, sb, s_node[ke + 1]])
    order = np.lexsort((rank, phase, leg))
    leg, tt, ss = leg[order], tt[order], ss[order]
    last = np.flatnonzero(np.append(leg[1:] != leg[:-1], leg.size > 0))
    tt[last], ss[last] = arrive[leg[last] + 1], s_node[leg[last] + 1]  # exactly on the waypoint
    # holds after each leg's arrival, and each path's start (with its hold there); where
    # several fall between the same samples, they go path by path
    held = np.flatnonzero((hold[1:] > 0) & real)
    h0 = starts[hold[starts] > 0]
    pos = np.concatenate([np.searchsorted(leg, held, side="right"),
                          np.searchsorted(leg, starts, side="left"),
                          np.searchsorted(leg, h0, side="left")])
    tie = np.concatenate([np.zeros(held.size), np.ones(starts.size), np.full(h0.size, 2)])
    node = np.concatenate([held + 1, starts, h0])
    val_t = np.concatenate([depart[held + 1], arrive[starts], depart[h0]])
    owner = np.searchsorted(starts, np.arange(hold.size), side="right") - 1  # path of each node
    ins = np.lexsort((tie, owner[node], pos))
    t = np.insert(tt, pos[ins], val_t[ins])
    s = np.insert(ss, pos[ins], s_node[node[ins]])
    path = np.insert(owner[leg], pos[ins], owner[node[ins]])
    ends = np.append(starts[1:], hold.size) - 1
    s = np.clip(s, 0.0, s_node[ends][path])
    return t, s, path


def _px4_envelope(peak: np.ndarray, w1: np.ndarray, a: np.ndarray, px4: Px4Legs
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per leg: (slows on PX4's envelope, its time s, the tail s, its end speed m/s), as
    :func:`_px4_brake` has them."""
    d, r = px4.brake_delay_s, px4.radius_m
    stop = w1 <= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        vend = np.where(stop, -a * d + np.sqrt(a * a * d * d + 2.0 * a * r), w1)
        on = (d > 0) & (peak > vend)
        t_env = np.where(on, (peak - vend) / a + d * np.log(peak / vend), 0.0)
        tail = np.where(on & ~stop, np.maximum(d - r / (PX4_XY_TRAJ_P * w1), 0.0), 0.0)
    return on, np.nan_to_num(t_env), np.nan_to_num(tail), vend


def _px4_envelope_at(frac: np.ndarray, peak: np.ndarray, vend: np.ndarray, a: np.ndarray,
                     d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(time s, distance m) into PX4's envelope where its speed has gone ``frac`` of the way
    from ``peak`` to ``vend`` (m/s): samples by speed, each in closed form."""
    v = peak + frac * (vend - peak)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (peak - v) / a + d * np.log(peak / v)
    return np.nan_to_num(t), (peak * peak - v * v) / (2 * a) + d * (peak - v)


def _samples_wpnav(lim: LegLimits, c: scurve.Curves, r: np.ndarray, nodes_enu_m: np.ndarray,
                   hold, arrive, depart, starts,
                   sample_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense (time, ENU, path) samples of ArduCopter's law: each leg's superposed motion
    (:func:`gcs.core.scurve.samples`, at half ``sample_s`` while the speed changes: a corner
    turns at up to twice the acceleration, chord error ``a dt² / 8``), each path's start and
    the holds as repeated points. The legs between paths have no samples."""
    n = lim.length_m.size
    real = np.ones(n, dtype=bool)
    real[starts[1:] - 1] = False
    legs = np.flatnonzero(real)
    leg_start = depart[:-1] - 0.5 * r[:-1]
    t, enu, leg = scurve.samples(c, r, lim.unit, nodes_enu_m, leg_start, depart, arrive, legs,
                                 0.5 * sample_s)
    _, rank = _ranks(np.bincount(leg, minlength=n) if n else np.zeros(0, dtype=np.int64))
    held = np.flatnonzero((hold[1:] > 0) & real) + 1
    h0 = starts[hold[starts] > 0]
    # sort key: the node a sample belongs after, then its order there (start, hold, legs)
    node = np.concatenate([leg, starts, h0, held])
    sub = np.concatenate([rank, np.full(starts.size, -2.0), np.full(h0.size, -1.0),
                          np.zeros(held.size)])
    tt = np.concatenate([t, arrive[starts], depart[h0], depart[held]])
    xyz = np.concatenate([enu, nodes_enu_m[starts], nodes_enu_m[h0], nodes_enu_m[held]])
    order = np.lexsort((sub, node))
    path = np.searchsorted(starts, node[order], side="right") - 1
    return tt[order], xyz[order], path


def _ranks(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For counts per leg: the leg of each of their sum, and its rank 1..count within it."""
    k = np.repeat(np.arange(counts.size), counts)
    r = ranks(counts) + 1
    return k, r.astype(float)


# --- PX4 missions ----------------------------------------------------------------------------
# PX4 (v1.15 multicopter, FlightTaskAuto / PositionSmoothing / TrajMath) flies a mission leg
# differently from the symmetric S-curves above:
# - it looks one waypoint ahead and plans to stop at the one after (computeXYSpeedFromWaypoints
#   over [position, target, next]): it passes a waypoint no faster than it can stop on the leg
#   leaving it (leg_limits folds that into the corner speeds);
# - it slows down on computeMaxSpeedFromDistance's conservative envelope
#   v^2 + 2 a D v = 2 a d + v_end^2 with D = 2 a / j ("a delay of 2 a / j"): the
#   speed it may have at distance d from the waypoint. Flown along it, slowing from v1 to v2
#   takes (v1 - v2) / a + D ln(v1 / v2) over (v1^2 - v2^2) / (2 a) + D (v1 - v2); it reaches
#   the corner speed D v_end before the waypoint and holds it until the acceptance radius
#   switches it to the next leg (the tail); a stop ends when it enters the acceptance radius
#   R (its hold time counts from there), at the envelope's speed there;
# - on real PX4 SIH it sped up at ~0.6 of MPC_ACC_HOR (1.7-1.8 m/s² of 3, jerk 4: the
#   trajectory slows when the vehicle lags it by a share of MPC_XY_ERR_MAX).
# Vertical legs keep the S-curves.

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


def _px4_stop_m_s(a: float, d: float, r: float) -> float:
    """Speed (m/s) on PX4's envelope when entering the acceptance radius ``r`` of a stop."""
    return -a * d + math.sqrt(a * a * d * d + 2.0 * a * r)


def _px4_brake(vp: float, w1: float, a: float, d: float, r: float) -> tuple[float, float]:
    """(time s, distance m) of PX4's slow-down from ``vp`` into a waypoint passed at ``w1``
    (0: a stop, which ends at the envelope's speed there) along its envelope (module notes)."""
    if w1 > 0:
        if vp <= w1:
            return 0.0, 0.0
        tail = max(d - r / (PX4_XY_TRAJ_P * w1), 0.0)
        return ((vp - w1) / a + d * math.log(vp / w1) + tail,
                (vp * vp - w1 * w1) / (2 * a) + d * (vp - w1) + w1 * tail)
    vr = _px4_stop_m_s(a, d, r)
    if vp <= vr:
        return 0.0, 0.0
    return (vp - vr) / a + d * math.log(vp / vr), (vp * vp - vr * vr) / (2 * a) + d * (vp - vr)


def _px4_back(w1: float, length: float, a: float, d: float, r: float) -> float:
    """Fastest speed (m/s) from which :func:`_px4_brake` into ``w1`` fits in ``length`` m."""
    if w1 > 0:
        tail = max(d - r / (PX4_XY_TRAJ_P * w1), 0.0)
        room = length - w1 * tail
        if room <= 0:
            return w1
        return -a * d + math.sqrt((a * d + w1) ** 2 + 2 * a * room)
    vr = _px4_stop_m_s(a, d, r)
    return -a * d + math.sqrt((a * d + vr) ** 2 + 2 * a * length)


def _solve_px4(lim: LegLimits, cruise: np.ndarray, cap: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`solve` for PX4 (``lim.px4``): S-curves speeding up at ``speedup_m_s2``, the
    envelope slowing down (S-curves where ``brake_delay_s`` is 0: vertical legs)."""
    assert lim.px4 is not None
    n = lim.length_m.size
    w = cap.tolist()
    L, A, J = lim.length_m.tolist(), lim.accel_m_s2.tolist(), lim.jerk_m_s3.tolist()
    U, D = lim.px4.speedup_m_s2.tolist(), lim.px4.brake_delay_s.tolist()
    K = lim.px4.lock_s_per_m_s.tolist()
    r = lim.px4.radius_m
    C = cruise.tolist()
    # a leg after a turn begins at its corner speed w for K w seconds (the rest: L - K w^2)
    for k in range(n):
        room = max(L[k] - K[k] * w[k] * w[k], 0.0)
        w[k + 1] = min(w[k + 1], reach_m_s(w[k], room, U[k], J[k]))
    for k in range(n - 1, -1, -1):
        room = max(L[k] - K[k] * w[k] * w[k], 0.0)
        back = (_px4_back(w[k + 1], room, A[k], D[k], r) if D[k] > 0
                else reach_m_s(w[k + 1], room, A[k], J[k]))
        w[k] = min(w[k], back)
    peak, dur = [0.0] * n, [0.0] * n
    for k in range(n):
        lock = K[k] * w[k]
        if lock > 0:
            vp, t1, t2, d12 = _px4_leg(w[k], w[k + 1], C[k], max(L[k] - lock * w[k], 0.0),
                                       U[k], J[k], A[k], D[k], r)
            peak[k] = vp
            rest = max(L[k] - lock * w[k] - d12, 0.0)
            dur[k] = lock + t1 + t2 + (rest / vp if vp > 0 else 0.0)
            continue
        if D[k] <= 0:  # an S-curve leg, as solve() flies it
            a, j, w0, w1 = A[k], J[k], w[k], w[k + 1]
            vp = max(C[k], w0, w1)
            if _dchange(w0, vp, a, j) + _dchange(vp, w1, a, j) > L[k]:
                vp = _peak(w0, w1, C[k], L[k], a, j)
            t1, t2 = _tchange(vp - w0, a, j), _tchange(vp - w1, a, j)
            d12 = 0.5 * (w0 + vp) * t1 + 0.5 * (vp + w1) * t2
        else:
            vp, t1, t2, d12 = _px4_leg(w[k], w[k + 1], C[k], L[k], U[k], J[k], A[k], D[k], r)
        peak[k] = vp
        dur[k] = t1 + t2 + (max(L[k] - d12, 0.0) / vp if vp > 0 else 0.0)
    return np.array(w), np.array(peak), cruise, np.array(dur)


def _px4_leg(w0: float, w1: float, cruise: float, length: float, up: float, j: float,
             a: float, d: float, r: float) -> tuple[float, float, float, float]:
    """(peak m/s, speed-up s, slow-down s, their distance m) of one PX4 leg: its cruise
    speed, or the highest speed the leg has room for (bisection: both parts grow with it)."""
    def parts(v: float) -> tuple[float, float, float]:
        t1 = _tchange(v - w0, up, j)
        t2, d2 = _px4_brake(v, w1, a, d, r)
        return t1, t2, 0.5 * (w0 + v) * t1 + d2

    vp = max(cruise, w0, w1)
    t1, t2, dist = parts(vp)
    if dist > length:
        lo, hi = max(w0, w1), vp
        for _ in range(48):
            mid = 0.5 * (lo + hi)
            if parts(mid)[2] > length:
                hi = mid
            else:
                lo = mid
            if hi - lo <= 1e-9 * (1.0 + hi):
                break
        vp = lo
        t1, t2, dist = parts(vp)
    return vp, t1, t2, dist
