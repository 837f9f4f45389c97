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
up. :mod:`gcs.core.scurve` keeps that law; a profile whose ``autopilot`` is ``"ardupilot"``
is flown with it (:class:`LegLimits` carries its :class:`~gcs.core.scurve.WPNav`).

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
from gcs.core.profile import VehicleProfile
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

    def take(self, legs: np.ndarray, nodes: np.ndarray) -> LegLimits:
        """The limits of some legs (indices) and nodes, in that order."""
        return LegLimits(self.length_m[legs], self.unit[legs], self.vmax_m_s[legs],
                         self.accel_m_s2[legs], self.jerk_m_s3[legs], self.vertical[legs],
                         self.corner_m_s[nodes], self.wpnav)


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
    if profile.autopilot == "ardupilot":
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
    if gap.size:
        # long enough to reach its unit speed: the solver has no work on it
        length[gap], vmax[gap], accel[gap], jerk[gap] = 1e3, 1.0, 1.0, 1.0
        vertical[gap] = True
        corner[gap] = corner[gap + 1] = 0.0
    return LegLimits(length, unit, vmax, accel, jerk, vertical, corner, wpnav)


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
        # vertical legs start and end at rest (the autopilots stop around a vertical leg)
        cap[:-1] = np.where(lim.vertical, 0.0, cap[:-1])
        cap[1:] = np.where(lim.vertical, 0.0, cap[1:])
    cap[0] = cap[-1] = 0.0
    if lim.wpnav is not None:
        # ArduCopter decides at each corner itself (even a reversal can overlap)
        passes = ~np.asarray(stops, dtype=bool)
        if n:
            passes[:-1] &= ~lim.vertical
            passes[1:] &= ~lim.vertical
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
        Commanded speed along each leg, m/s (capped by the profile on that leg).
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
    w0, w1 = w[:-1], w[1:]
    t_a = change_time_s(peak - w0, a, j)
    t_b = change_time_s(peak - w1, a, j)
    d_a = 0.5 * (w0 + peak) * t_a
    t_c = dur - t_a - t_b
    legs = np.arange(n)
    n_a = np.where(real & (t_a > 0), np.maximum(1, np.ceil(t_a / sample_s)), 0).astype(np.int64)
    n_b = np.where(real & (t_b > 0), np.maximum(1, np.ceil(t_b / sample_s)), 0).astype(np.int64)
    has_c = real & (t_c > 1e-9)
    # speed-up samples
    ka, ia = _ranks(n_a)
    ua = t_a[ka] * ia / n_a[ka]
    ta = depart[ka] + ua
    sa = s_node[ka] + _change_s(ua, w0[ka], peak[ka] - w0[ka], a[ka], j[ka])
    # end of the cruise
    kc = legs[has_c]
    tc = depart[kc] + t_a[kc] + t_c[kc]
    sc = s_node[kc] + d_a[kc] + peak[kc] * t_c[kc]
    # slow-down samples
    kb, ib = _ranks(n_b)
    ub = t_b[kb] * ib / n_b[kb]
    tb = depart[kb] + t_a[kb] + t_c[kb] + ub
    sb = (s_node[kb] + d_a[kb] + np.maximum(peak[kb] * t_c[kb], 0.0)
          + _change_s(ub, peak[kb], w1[kb] - peak[kb], a[kb], j[kb]))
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
