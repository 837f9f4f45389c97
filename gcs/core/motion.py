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

:func:`fly` gives the arrival time at every waypoint and a densely sampled trajectory whose
piecewise-linear chords stay within ~0.1 m of the modelled motion. The planner uses it to retime
tracks (``gcs.deconflict.retime``), the tests use it to fly exported missions. Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.core.profile import VehicleProfile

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
    """Per leg of a waypoint path: geometry and what the profile allows along it (SI)."""

    length_m: np.ndarray
    unit: np.ndarray
    vmax_m_s: np.ndarray
    accel_m_s2: np.ndarray
    jerk_m_s3: np.ndarray
    vertical: np.ndarray
    corner_m_s: np.ndarray  # per node (n,): 0 at the ends, inf on a straight line


def leg_limits(points_enu_m, profile: VehicleProfile, *, takeoff: bool = True) -> LegLimits:
    """Geometry and limits of the legs between consecutive ``points_enu_m`` (n, 3), metres.

    Every leg must be at least :data:`HOVER_M` long (holds are not legs). ``takeoff``: the
    first point is on the ground, so a vertical first climb is the takeoff (takeoff speed);
    False when flying on from the air (a mission after its takeoff item).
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
    if takeoff and n and uz[0] > 0.9 and up[0]:
        vz[0] = min(vz[0], profile.takeoff_speed_m_s)  # the climb off the pad
    if n and uz[-1] > 0.9 and not up[-1]:
        vz[-1] = min(vz[-1], profile.landing_speed_m_s)  # the final descent to the ground
    with np.errstate(divide="ignore", over="ignore"):  # the where() picks finite ones
        vmax = np.minimum(np.where(uh > 0, profile.speed_h_m_s / uh, np.inf),
                          np.where(uz > 0, vz / uz, np.inf))
        accel = np.minimum(np.where(uh > 0, profile.accel_h_m_s2 / uh, np.inf),
                           np.where(uz > 0, profile.accel_v_m_s2 / uz, np.inf))
        jerk = profile.jerk_m_s3 / np.maximum(np.maximum(uh, uz), 1e-12)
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
    return LegLimits(length, unit, vmax, accel, jerk, uh < VERTICAL_UH, corner)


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
    """
    top = max(cruise, w0, w1)
    if _dchange(w0, top, a, j) + _dchange(top, w1, a, j) <= length:
        return top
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
    the vehicle stops at (besides the first and last).
    """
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
    w = cap.tolist()
    L, A, J = lim.length_m.tolist(), lim.accel_m_s2.tolist(), lim.jerk_m_s3.tolist()
    C = cruise.tolist()
    for k in range(n):
        w[k + 1] = min(w[k + 1], reach_m_s(w[k], L[k], A[k], J[k]))
    for k in range(n - 1, -1, -1):
        w[k] = min(w[k], reach_m_s(w[k + 1], L[k], A[k], J[k]))
    peak, dur = [0.0] * n, [0.0] * n
    for k in range(n):
        a, j = A[k], J[k]
        vp = _peak(w[k], w[k + 1], C[k], L[k], a, j)
        d1, d2 = _dchange(w[k], vp, a, j), _dchange(vp, w[k + 1], a, j)
        cruise_t = max(L[k] - d1 - d2, 0.0) / vp if vp > 0 else 0.0
        peak[k] = vp
        dur[k] = _tchange(vp - w[k], a, j) + _tchange(vp - w[k + 1], a, j) + cruise_t
    return np.array(w), np.array(peak), cruise, np.array(dur)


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
    p = np.asarray(points_enu_m, dtype=float)
    hold = np.asarray(hold_s, dtype=float)
    lim = leg_limits(p, profile, takeoff=takeoff)
    w, peak, cruise, dur = solve(lim, speed_m_s, hold > 0)
    n = lim.length_m.size
    # start, hold 0, leg 0, hold 1, leg 1, ...: summed in that order
    steps = np.empty(2 * n + 2)
    steps[0], steps[1::2], steps[2::2] = start_s, hold, dur
    acc = np.cumsum(steps)
    depart, arrive = acc[1::2], np.concatenate([[start_s], acc[2::2]])
    t, s = _samples(lim, w, peak, dur, hold, arrive, depart, sample_s)
    keep = np.concatenate([[True], np.diff(t) > 1e-9])
    t, s = t[keep], s[keep]
    s_node = np.concatenate([[0.0], np.cumsum(lim.length_m)])
    enu = np.stack([np.interp(s, s_node, p[:, i]) for i in range(3)], axis=1)
    # a hold repeats the arc length; interp gives the same point, which is what we want
    return Flight(arrive, depart, w, peak, cruise, dur, t, enu)


def _samples(lim: LegLimits, w, peak, dur, hold, arrive, depart, sample_s: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """Dense (time, arc length) samples of every leg at once: chords at most ``sample_s``
    apart inside each speed change, one chord over the cruise, the holds as repeated points."""
    n = lim.length_m.size
    s_node = np.concatenate([[0.0], np.cumsum(lim.length_m)])
    a, j = lim.accel_m_s2, lim.jerk_m_s3
    w0, w1 = w[:-1], w[1:]
    t_a = change_time_s(peak - w0, a, j)
    t_b = change_time_s(peak - w1, a, j)
    d_a = 0.5 * (w0 + peak) * t_a
    t_c = dur - t_a - t_b
    legs = np.arange(n)
    n_a = np.where(t_a > 0, np.maximum(1, np.ceil(t_a / sample_s)), 0).astype(np.int64)
    n_b = np.where(t_b > 0, np.maximum(1, np.ceil(t_b / sample_s)), 0).astype(np.int64)
    has_c = t_c > 1e-9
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
    ke = legs[(n_a == 0) & ~has_c & (n_b == 0)]
    leg = np.concatenate([ka, kc, kb, ke])
    phase = np.concatenate([np.zeros(ka.size), np.ones(kc.size), np.full(kb.size, 2),
                            np.full(ke.size, 3)])
    rank = np.concatenate([ia, np.zeros(kc.size), ib, np.zeros(ke.size)])
    tt = np.concatenate([ta, tc, tb, arrive[ke + 1]])
    ss = np.concatenate([sa, sc, sb, s_node[ke + 1]])
    order = np.lexsort((rank, phase, leg))
    leg, tt, ss = leg[order], tt[order], ss[order]
    last = np.flatnonzero(np.append(leg[1:] != leg[:-1], True))
    tt[last], ss[last] = arrive[leg[last] + 1], s_node[leg[last] + 1]  # exactly on the waypoint
    # holds: after the start and after each leg's arrival
    held = np.flatnonzero(hold[1:] > 0)
    ins = np.searchsorted(leg, held, side="right")
    tt = np.insert(tt, ins, depart[held + 1])
    ss = np.insert(ss, ins, s_node[held + 1])
    head_t = [arrive[0]] + ([depart[0]] if hold[0] > 0 else [])
    t = np.concatenate([head_t, tt])
    s = np.clip(np.concatenate([np.zeros(len(head_t)), ss]), 0.0, s_node[-1])
    return t, s


def _ranks(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For counts per leg: the leg of each of their sum, and its rank 1..count within it."""
    k = np.repeat(np.arange(counts.size), counts)
    r = np.arange(1, counts.sum() + 1) - np.repeat(np.cumsum(counts) - counts, counts)
    return k, r.astype(float)
