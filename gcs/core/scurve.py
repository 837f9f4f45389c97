"""ArduCopter's mission motion: every leg its own rest-to-rest S-curve, overlapped at corners.

ArduCopter's waypoint navigation (AC_WPNav with its S-curves) does not run one speed profile
along the mission. It plans **each leg on its own**, from rest at its start to rest at its end:

- a leg of length ``L`` speeds up with a jerk-limited profile over at most half its length,
  cruises, and slows down the same way: its peak is ``min(cruise, what L / 2 reaches from
  rest)`` (22 m at WPNAV_ACCEL 2.5 m/s² and WPNAV_JERK 1 m/s³: 4.7 m/s, whatever the
  commanded speed);
- the jerk ramps up and down over ``2 ATC_INPUT_TC`` (0.3 s by default: the S-curve's snap
  limit comes from the jerk limit and the attitude controller's time constant), so a ramp
  of the acceleration to ``a`` takes ``a / j + 2 TC`` s;
- at a pass-through ("fast") waypoint the next leg's S-curve starts while this one slows
  down, and the two add up (positions, velocities and accelerations): the vehicle cuts the
  corner. The next leg starts at the first moment at which this leg is slowing down, has no
  more time left than the next leg's speed-up lasts, and the motion at the middle of the
  overlap that would follow is inside WPNAV_RADIUS of the waypoint, slower than both legs'
  speed limits, and within the cornering acceleration (WPNAV_ACCEL_C, 0: twice WPNAV_ACCEL)
  horizontally and WPNAV_ACCEL_Z vertically. The waypoint counts as reached at the middle
  of the overlap. Where no overlap meets those conditions the vehicle stops there.
- a waypoint with a hold time, the last one before a landing and the ends stop (no overlap).

So a chain of short legs is flown at the legs' own rest-to-rest peaks, never faster, and a
straight chain of equal legs passes its waypoints at that peak.

This module keeps that law in closed form for arrays of legs: :func:`curves` (each leg's
profile as 15 constant-jerk segments), :func:`state` (along-track position, speed and
acceleration at given times), :func:`overlaps` (how long each pass-through waypoint's two legs
overlap) and :func:`samples` (the superposed motion, densely). The raised-cosine jerk ramps of
ArduCopter are modelled as constant jerk of the same mean (same durations and speeds;
positions differ by millimetres). Not modelled: the progress slowing when the vehicle lags
its target (``track_dt_scalar``: 1 while it tracks), speed changes reshaping a leg already
started, spline waypoints. Pure numpy; only elementwise operations on each leg, so a leg's
answer does not depend on which others are computed with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: ArduCopter's ATC_INPUT_TC default (s); its S-curves ramp the jerk over twice that.
INPUT_TC_S = 0.15
#: WPNAV_ACCEL_C = 0: the cornering acceleration is this many times WPNAV_ACCEL.
CORNER_ACCEL_SCALE = 2.0
#: Descending grid of overlap fractions tried before the overlap is refined by bisection.
_GRID = 24
_BISECT = 14


@dataclass(frozen=True)
class WPNav:
    """The scalars of ArduCopter's waypoint navigation the leg law needs (SI).

    Attributes
    ----------
    radius_m : float
        WPNAV_RADIUS: the middle of a corner's overlap must be inside it.
    corner_accel_m_s2 : float
        Horizontal acceleration allowed at the middle of the overlap.
    accel_z_m_s2 : float
        WPNAV_ACCEL_Z: the same vertically.
    ramp_s : float
        Duration of a jerk ramp (``2 ATC_INPUT_TC``).
    """

    radius_m: float
    corner_accel_m_s2: float
    accel_z_m_s2: float
    ramp_s: float = 2.0 * INPUT_TC_S


@dataclass(frozen=True)
class Curves:
    """Each leg's rest-to-rest profile: 15 constant-jerk segments (speed-up 7, cruise 1,
    slow-down 7). ``t_s``, ``accel``, ``speed``, ``pos`` (n, 16) hold the segment boundaries
    (along-track s, m/s², m/s, m from the leg's start), ``jerk`` (n, 15) each segment's jerk."""

    t_s: np.ndarray
    jerk: np.ndarray
    accel: np.ndarray
    speed: np.ndarray
    pos: np.ndarray
    length_m: np.ndarray
    peak_m_s: np.ndarray
    accel_s: np.ndarray  # duration of the speed-up (= the slow-down), s
    duration_s: np.ndarray  # rest to rest, s


def _pulse(vmax, half_m, accel, jerk, ramp):
    """Peak acceleration, constant-acceleration time and effective (jerk, ramp) per leg.

    A ramp of width ``tau`` at peak jerk ``J tau / ramp`` (the snap limit is fixed) reaches
    ``a_p = J tau^2 / ramp`` before any constant jerk; legs too slow or too short for a full
    ramp get a narrower one (few: done leg by leg).
    """
    vmax, half_m = np.maximum(vmax, 0.0), np.maximum(half_m, 0.0)  # (below 0: none at all)
    tau = np.minimum(ramp, np.sqrt(accel * ramp / jerk))  # a ramp never overshoots accel
    j = jerk * tau / ramp
    c = accel / j + tau  # time to ramp the acceleration up to its limit
    full_v = vmax >= accel * c
    ap_v = np.where(full_v, accel, 0.5 * j * (np.sqrt(tau * tau + 4.0 * vmax / j) - tau))
    t4_v = np.where(full_v, vmax / accel - c, 0.0)
    full_h = half_m >= accel * c * c
    t4_h = np.where(full_h, 0.5 * (np.sqrt(c * c + 8.0 * half_m / accel) - 3.0 * c), 0.0)
    ap_h = accel.copy()
    short = np.flatnonzero(~full_h)
    if short.size:
        # x (x / j + tau)^2 = half: Newton from above (convex, increasing), on the short legs
        x, js, ts, hs = accel[short], j[short], tau[short], half_m[short]
        for _ in range(16):
            y = x / js + ts
            x = x - (x * y * y - hs) / (y * y + 2.0 * x * y / js)
        ap_h[short] = x
    v_v = ap_v * (ap_v / j + tau + t4_v)
    v_h = ap_h * (ap_h / j + tau + t4_h)
    by_v = v_v <= v_h
    ap = np.where(by_v, ap_v, ap_h)
    t4 = np.maximum(np.where(by_v, t4_v, t4_h), 0.0)
    for k in np.flatnonzero(ap < j * tau * (1.0 - 1e-12)).tolist():
        # a single pulse (no constant jerk), narrowed until it fits the speed or the length
        # (no speed or no length: no pulse at all, tau = j = 0)
        r, jj = float(ramp), float(jerk[k])
        t = min(float(tau[k]), (float(vmax[k]) * r / (2.0 * jj)) ** (1.0 / 3.0),
                math.sqrt(math.sqrt(float(half_m[k]) * r / (4.0 * jj))))
        tau[k], j[k], ap[k], t4[k] = t, jj * t / r, jj * t * t / r, 0.0
    return ap, t4, j, tau


def _change_s(ap, j, tau, t4):
    """(t2, total), s, of a speed change whose pulse is ``_pulse``'s ``ap, t4, j, tau``: t2 the
    time at constant jerk ``j`` between the two ramps of width ``tau`` reaching the
    acceleration ``ap`` (0 where there is no pulse: ``j = 0`` for a leg of no length or
    speed), total the whole change (two pulses and the hold ``t4`` at ``ap`` between them)."""
    q = np.divide(ap, j, out=np.zeros_like(ap), where=j > 0)
    t2 = np.maximum(q - tau, 0.0)
    return t2, 4.0 * tau + 2.0 * t2 + t4


def curves(length_m, vmax_m_s, accel_m_s2, jerk_m_s3, ramp_s: float) -> Curves:
    """The rest-to-rest S-curve of every leg (arrays (n,) of length m, cruise speed m/s,
    acceleration m/s² and jerk m/s³ along the leg; ``ramp_s`` the jerk ramp, s)."""
    L = np.asarray(length_m, dtype=float)
    vm = np.asarray(vmax_m_s, dtype=float)
    a = np.asarray(accel_m_s2, dtype=float)
    jm = np.asarray(jerk_m_s3, dtype=float)
    ap, t4, j, tau = _pulse(vm, 0.5 * L, a, jm, ramp_s)
    t2, t_acc = _change_s(ap, j, tau, t4)
    peak = ap * (t2 + 2.0 * tau + t4)
    with np.errstate(divide="ignore", invalid="ignore"):
        cruise = np.where(peak > 0, np.maximum(L - peak * t_acc, 0.0) / peak, 0.0)
    z = np.zeros_like(L)
    durs = np.stack([tau, t2, tau, t4, tau, t2, tau, cruise, tau, t2, tau, t4, tau, t2, tau],
                    axis=1)
    h = 0.5 * j
    jerk = np.stack([h, j, h, z, -h, -j, -h, z, -h, -j, -h, z, h, j, h], axis=1)
    t, acc, vel, pos = _integrate(durs, jerk, z, z)
    return Curves(t, jerk, acc, vel, pos, L, peak, t_acc, t[:, 15])


def continuation(pos_m: float, speed_m_s: float, length_m: float, vmax_m_s: float,
                 accel_m_s2: float, jerk_m_s3: float, ramp_s: float) -> Curves | None:
    """A leg's rest of the way after a speed change (one leg).

    From ``pos_m`` along the leg at ``speed_m_s`` (cruising, no acceleration): a jerk-limited
    change to
    ``vmax_m_s``, a cruise, and the slow-down to rest at ``length_m``, as ArduCopter reshapes a
    leg's cruise for a new speed (``SCurve::set_speed_max``). None when that does not fit in
    what is left of the leg. Its ``accel_s`` is the slow-down's duration.
    """
    one = np.ones(1)
    dv = vmax_m_s - speed_m_s
    if abs(dv) < 1e-6 or vmax_m_s <= 0:
        return None
    room = np.full(1, np.inf)  # a speed change is limited by its speeds, not by a length
    ap, t4, j, tau = _pulse(abs(dv) * one, room, accel_m_s2 * one, jerk_m_s3 * one, ramp_s)
    t2, t_change = _change_s(ap, j, tau, t4)
    ad, t4d, jd, taud = _pulse(vmax_m_s * one, room, accel_m_s2 * one, jerk_m_s3 * one, ramp_s)
    t2d, t_slow = _change_s(ad, jd, taud, t4d)
    left = length_m - pos_m - 0.5 * (speed_m_s + vmax_m_s) * t_change - 0.5 * vmax_m_s * t_slow
    if float(left[0]) < 0.0:
        return None
    sg = 1.0 if dv > 0 else -1.0
    h, hd = 0.5 * j, 0.5 * jd
    durs = np.concatenate([tau, t2, tau, t4, tau, t2, tau, left / vmax_m_s,
                           taud, t2d, taud, t4d, taud, t2d, taud])[None, :]
    jerk = np.concatenate([sg * h, sg * j, sg * h, 0 * h, -sg * h, -sg * j, -sg * h, 0 * h,
                           -hd, -jd, -hd, 0 * hd, hd, jd, hd])[None, :]
    t, acc, vel, pos = _integrate(durs, jerk, speed_m_s * one, pos_m * one)
    return Curves(t, jerk, acc, vel, pos, np.array([length_m]), np.array([vmax_m_s]), t_slow,
                  t[:, 15])


def _integrate(durs, jerk, v0, p0):
    """Boundary times, accelerations, speeds and positions of constant-jerk segments (n, 15)
    starting at speed ``v0`` and position ``p0`` (n,) with no acceleration."""
    n = durs.shape[0]
    zero = np.zeros((n, 1))
    d2 = durs * durs
    t = np.concatenate([zero, np.cumsum(durs, axis=1)], axis=1)
    acc = np.concatenate([zero, np.cumsum(jerk * durs, axis=1)], axis=1)
    a0 = acc[:, :15]
    vel = np.concatenate([zero, np.cumsum(a0 * durs + jerk * d2 / 2.0, axis=1)], axis=1)
    vel += np.asarray(v0, dtype=float).reshape(n, 1)
    v_0 = vel[:, :15]
    pos = np.concatenate([zero, np.cumsum(v_0 * durs + a0 * d2 / 2.0 + jerk * d2 * durs / 6.0,
                                          axis=1)], axis=1)
    pos += np.asarray(p0, dtype=float).reshape(n, 1)
    return t, acc, vel, pos


def state(c: Curves, leg, tau_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Along-track position (m), speed (m/s) and acceleration (m/s²) of legs ``leg`` at their
    own times ``tau_s`` (clipped to the leg: before it starts it is at rest at its start, after
    it ends at rest at its end)."""
    leg = np.asarray(leg, dtype=np.int64)
    tau = np.clip(np.asarray(tau_s, dtype=float), 0.0, c.duration_s[leg])
    T = c.t_s[leg]
    i = np.minimum(np.sum(T[:, 1:] <= tau[:, None], axis=1), 14)
    dt = tau - T[np.arange(leg.size), i]
    j = c.jerk[leg, i]
    a0, v0, p0 = c.accel[leg, i], c.speed[leg, i], c.pos[leg, i]
    p = p0 + v0 * dt + a0 * dt * dt / 2.0 + j * dt ** 3 / 6.0
    v = v0 + a0 * dt + j * dt * dt / 2.0
    a = a0 + j * dt
    done = tau >= c.duration_s[leg]
    return (np.where(done, c.length_m[leg], np.minimum(p, c.length_m[leg])),
            np.where(done, 0.0, v), np.where(done, 0.0, a))


def corner(c: Curves, unit, vmax, k, r, nav: WPNav):
    """At the middle of an overlap ``r`` (s) of legs ``k`` and ``k + 1``: inside the radius,
    slower than both legs' limits, within the corner accelerations (mask), and its speed."""
    half = 0.5 * r
    pk, vk, ak = state(c, k, c.duration_s[k] - half)
    pn, vn, an = state(c, k + 1, half)
    uk, un = unit[k], unit[k + 1]
    pos = un * pn[:, None] - uk * (c.length_m[k] - pk)[:, None]
    vel = uk * vk[:, None] + un * vn[:, None]
    acc = uk * ak[:, None] + un * an[:, None]
    speed = np.sqrt(np.einsum("ij,ij->i", vel, vel))
    ok = ((np.sqrt(np.einsum("ij,ij->i", pos, pos)) < nav.radius_m)
          & (speed < np.minimum(vmax[k], vmax[k + 1]))
          & (np.hypot(acc[:, 0], acc[:, 1]) < nav.corner_accel_m_s2)
          & (np.abs(acc[:, 2]) < nav.accel_z_m_s2))
    return ok, speed


def overlaps(c: Curves, unit, vmax, passes, nav: WPNav) -> tuple[np.ndarray, np.ndarray]:
    """How long (s) the two legs at each node overlap, and the speed (m/s) at the middle.

    ``unit`` (n, 3) the legs' directions, ``vmax`` (n,) their speed limits, ``passes`` (n + 1,)
    the nodes where the vehicle may pass through (the others stop: overlap 0, speed 0). The
    overlap is the first one ArduCopter's check accepts while time runs on (the longest
    accepted one, see the module docstring): a descending grid, then bisection.
    """
    n = c.length_m.size
    r = np.zeros(n + 1)
    w = np.zeros(n + 1)
    nodes = np.flatnonzero(np.asarray(passes, dtype=bool)[1:-1]) + 1 if n >= 2 else \
        np.zeros(0, dtype=np.int64)
    if nodes.size == 0:
        return r, w
    k = nodes - 1
    top = np.minimum(c.accel_s[k], c.accel_s[k + 1])
    frac = 1.0 - np.arange(_GRID) / _GRID  # 1, ..., 1/GRID
    kk = np.repeat(k, _GRID)
    ok, _ = corner(c, unit, vmax, kk, np.repeat(top, _GRID) * np.tile(frac, k.size), nav)
    ok = ok.reshape(k.size, _GRID)
    anyok = ok.any(axis=1)
    first = np.argmax(ok, axis=1)
    hi = np.where(first == 0, top, top * (1.0 - (first - 1) / _GRID))  # rejected (or top)
    lo = top * (1.0 - first / _GRID)  # accepted
    refine = anyok & (first > 0)
    for _ in range(_BISECT if refine.any() else 0):
        mid = 0.5 * (lo + hi)
        good, _ = corner(c, unit, vmax, k, mid, nav)
        lo = np.where(refine & good, mid, lo)
        hi = np.where(refine & ~good, mid, hi)
    ov = np.where(anyok, lo, 0.0)
    _, speed = corner(c, unit, vmax, k, ov, nav)
    r[nodes] = ov
    w[nodes] = np.where(ov > 0, speed, 0.0)
    return r, w


def samples(c: Curves, r: np.ndarray, unit: np.ndarray, nodes_enu_m: np.ndarray,
            leg_start_s: np.ndarray, depart_s: np.ndarray, arrive_s: np.ndarray,
            legs: np.ndarray, step_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense samples of the superposed motion on ``legs``: (times s, ENU m, leg of each).

    ``leg_start_s`` (n,) the time each leg's S-curve starts, ``depart_s`` and ``arrive_s``
    (n + 1,) the times each node is left and reached (a passed node: the middle of its
    overlap). A leg's samples run from its start node's departure to its end node's arrival:
    at most ``step_s`` apart while it changes speed, one chord over its cruise; each lies
    where the leg and the overlapping neighbours put the vehicle.
    """
    k = np.asarray(legs, dtype=np.int64)
    s0 = leg_start_s[k]
    b0, b3 = depart_s[k], arrive_s[k + 1]
    b1 = np.minimum(s0 + c.accel_s[k], b3)
    b2 = np.clip(s0 + c.duration_s[k] - c.accel_s[k], b1, b3)
    n_a = np.where(b1 - b0 > 1e-9, np.ceil((b1 - b0) / step_s), 0).astype(np.int64)
    has_c = (b2 - b1 > 1e-9).astype(np.int64)
    n_b = np.where(b3 - b2 > 1e-9, np.ceil((b3 - b2) / step_s), 0).astype(np.int64)
    n_b = np.maximum(n_b, (n_a + has_c + n_b == 0).astype(np.int64))  # at least its end
    cnt = n_a + has_c + n_b
    leg = np.repeat(k, cnt)
    rank = np.arange(leg.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)  # 0 .. cnt - 1
    na, hc = np.repeat(n_a, cnt), np.repeat(has_c, cnt)
    nb = np.repeat(n_b, cnt)
    B0, B1, B2, B3 = (np.repeat(b, cnt) for b in (b0, b1, b2, b3))
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = B0 + (B1 - B0) * (rank + 1) / np.maximum(na, 1)
        tb = B2 + (B3 - B2) * (rank - na - hc + 1) / np.maximum(nb, 1)
    t = np.where(rank < na, ta, np.where(rank < na + hc, B2, tb))
    last = rank == np.repeat(cnt, cnt) - 1
    t = np.where(last, B3, t)
    p, _, _ = state(c, leg, t - leg_start_s[leg])
    enu = nodes_enu_m[leg] + unit[leg] * p[:, None]
    n = c.length_m.size
    prev = np.maximum(leg - 1, 0)
    with_prev = (r[leg] > 0) & (leg > 0)
    pp, _, _ = state(c, prev, t - leg_start_s[prev])
    enu -= np.where(with_prev, c.length_m[prev] - pp, 0.0)[:, None] * unit[prev]
    nxt = np.minimum(leg + 1, n - 1)
    with_next = (r[leg + 1] > 0) & (leg + 1 < n)
    pn, _, _ = state(c, nxt, t - leg_start_s[nxt])
    enu += np.where(with_next, pn, 0.0)[:, None] * unit[nxt]
    stop_end = last & ~with_next
    enu[stop_end] = nodes_enu_m[leg[stop_end] + 1]  # exactly on a waypoint it stops at
    return t, enu, leg
