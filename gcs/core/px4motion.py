"""PX4's mission motion along the legs (:func:`solve_px4`) and its slow-down envelope.

PX4 (v1.15 multicopter, FlightTaskAuto / PositionSmoothing / TrajMath) flies a mission leg
differently from the symmetric S-curves of :mod:`gcs.core.motion`:
- it looks one waypoint ahead and plans to stop at the one after (computeXYSpeedFromWaypoints
  over [position, target, next]): it passes a waypoint no faster than it can stop on the leg
  leaving it (leg_limits folds that into the corner speeds);
- it slows down on computeMaxSpeedFromDistance's conservative envelope
  v^2 + 2 a D v = 2 a d + v_end^2 with D = 2 a / j ("a delay of 2 a / j"): the
  speed it may have at distance d from the waypoint. Flown along it, slowing from v1 to v2
  takes (v1 - v2) / a + D ln(v1 / v2) over (v1^2 - v2^2) / (2 a) + D (v1 - v2); it reaches
  the corner speed D v_end before the waypoint and holds it until the acceptance radius
  switches it to the next leg (the tail); a stop ends when it enters the acceptance radius
  R (its hold time counts from there), at the envelope's speed there;
- on real PX4 SIH it sped up at ~0.6 of MPC_ACC_HOR (1.7-1.8 m/s² of 3, jerk 4: the
  trajectory slows when the vehicle lags it by a share of MPC_XY_ERR_MAX).
Vertical legs keep the S-curves.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.core.leglimits import PX4_XY_TRAJ_P, LegLimits, Px4Legs
from gcs.core.speedchange import (
    dchange_m,
    dchange_slope,
    peak_m_s,
    reach_m_s,
    tchange_s,
)


def stop_m_s(a: float, d: float, r: float) -> float:
    """Speed (m/s) on PX4's envelope when entering the acceptance radius ``r`` of a stop."""
    return -a * d + math.sqrt(a * a * d * d + 2.0 * a * r)


def brake(vp: float, w1: float, a: float, d: float, r: float) -> tuple[float, float]:
    """(time s, distance m) of PX4's slow-down from ``vp`` into a waypoint passed at ``w1``
    (0: a stop, which ends at the envelope's speed there) along its envelope (module notes)."""
    if w1 > 0:
        if vp <= w1:
            return 0.0, 0.0
        tail = max(d - r / (PX4_XY_TRAJ_P * w1), 0.0)
        return ((vp - w1) / a + d * math.log(vp / w1) + tail,
                (vp * vp - w1 * w1) / (2 * a) + d * (vp - w1) + w1 * tail)
    vr = stop_m_s(a, d, r)
    if vp <= vr:
        return 0.0, 0.0
    return (vp - vr) / a + d * math.log(vp / vr), (vp * vp - vr * vr) / (2 * a) + d * (vp - vr)


def back_m_s(w1: float, length: float, a: float, d: float, r: float) -> float:
    """Fastest speed (m/s) from which :func:`brake` into ``w1`` fits in ``length`` m."""
    if w1 > 0:
        tail = max(d - r / (PX4_XY_TRAJ_P * w1), 0.0)
        room = length - w1 * tail
        if room <= 0:
            return w1
        return -a * d + math.sqrt((a * d + w1) ** 2 + 2 * a * room)
    vr = stop_m_s(a, d, r)
    return -a * d + math.sqrt((a * d + vr) ** 2 + 2 * a * length)


def solve_px4(lim: LegLimits, cruise: np.ndarray, cap: np.ndarray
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
        back = (back_m_s(w[k + 1], room, A[k], D[k], r) if D[k] > 0
                else reach_m_s(w[k + 1], room, A[k], J[k]))
        w[k] = min(w[k], back)
    peak, dur = [0.0] * n, [0.0] * n
    for k in range(n):
        lock = K[k] * w[k]
        if lock > 0:
            vp, t1, t2, d12 = _leg(w[k], w[k + 1], C[k], max(L[k] - lock * w[k], 0.0),
                                       U[k], J[k], A[k], D[k], r)
            peak[k] = vp
            rest = max(L[k] - lock * w[k] - d12, 0.0)
            dur[k] = lock + t1 + t2 + (rest / vp if vp > 0 else 0.0)
            continue
        if D[k] <= 0:  # an S-curve leg, as solve() flies it
            a, j, w0, w1 = A[k], J[k], w[k], w[k + 1]
            vp = max(C[k], w0, w1)
            if dchange_m(w0, vp, a, j) + dchange_m(vp, w1, a, j) > L[k]:
                vp = peak_m_s(w0, w1, C[k], L[k], a, j)
            t1, t2 = tchange_s(vp - w0, a, j), tchange_s(vp - w1, a, j)
            d12 = 0.5 * (w0 + vp) * t1 + 0.5 * (vp + w1) * t2
        else:
            vp, t1, t2, d12 = _leg(w[k], w[k + 1], C[k], L[k], U[k], J[k], A[k], D[k], r)
        peak[k] = vp
        dur[k] = t1 + t2 + (max(L[k] - d12, 0.0) / vp if vp > 0 else 0.0)
    return np.array(w), np.array(peak), cruise, np.array(dur)


def _leg(w0: float, w1: float, cruise: float, length: float, up: float, j: float,
             a: float, d: float, r: float) -> tuple[float, float, float, float]:
    """(peak m/s, speed-up s, slow-down s, their distance m) of one PX4 leg: its cruise
    speed, or the highest speed the leg has room for: the bisection of :func:`_bisect`
    (both parts grow with the speed), whose steps :func:`_root` lets it take without
    flying each one."""
    def parts(v: float) -> tuple[float, float, float]:
        t1 = tchange_s(v - w0, up, j)
        t2, d2 = brake(v, w1, a, d, r)
        return t1, t2, 0.5 * (w0 + v) * t1 + d2

    vp = max(cruise, w0, w1)
    t1, t2, dist = parts(vp)
    if dist > length:
        lo, hi = max(w0, w1), vp
        root = _root(w0, w1, lo, hi, length, up, j, a, d, r)
        vp, top = _bisect(lo, hi, lambda v: v > root)
        # the replay is the bisection when its last bracket holds (the distance grows with
        # the speed, so every earlier step went the same way); else bisect for real
        if not ((vp == lo or parts(vp)[2] <= length) and (top == hi or parts(top)[2] > length)):
            vp, _ = _bisect(lo, hi, lambda v: parts(v)[2] > length)
        t1, t2, dist = parts(vp)
    return vp, t1, t2, dist


def _bisect(lo: float, hi: float, too_fast) -> tuple[float, float]:
    """The last bracket (lo, hi) of bisecting [lo, hi] on ``too_fast(v)`` (48 steps at most,
    until it is 1e-9 relative wide): lo is the answer."""
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        if too_fast(mid):
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-9 * (1.0 + hi):
            break
    return lo, hi


def _root(w0: float, w1: float, lo: float, hi: float, length: float, up: float, j: float,
              a: float, d: float, r: float) -> float:
    """The speed (m/s, within [lo, hi]) whose speed-up from ``w0`` and PX4 slow-down into
    ``w1`` cover ``length`` m: Newton in ``x = sqrt(v - lo)`` (smooth where a short speed-up
    starts), kept inside its bracket, to ~1e-14 m/s."""
    v_end = w1 if w1 > 0 else stop_m_s(a, d, r)

    def dist(v: float) -> float:
        return dchange_m(w0, v, up, j) + brake(v, w1, a, d, r)[1]

    def slope(v: float) -> float:
        s = dchange_slope(w0, v, up, j) if v > w0 else 0.0
        return s + (v / a + d if v > v_end else 0.0)

    if dist(lo) >= length:  # too short even at the slower end speed
        return lo
    x_lo, x_hi = 0.0, math.sqrt(hi - lo)
    x = x_hi
    for _ in range(60):
        v = lo + x * x
        f = dist(v) - length
        if f <= 0:
            x_lo = x
        else:
            x_hi = x
        g = 2 * x * slope(v)
        nxt = x - f / g if math.isfinite(g) and g > 0 else 0.5 * (x_lo + x_hi)
        if not x_lo <= nxt <= x_hi:
            nxt = 0.5 * (x_lo + x_hi)
        if abs(nxt - x) <= 1e-15 * (1.0 + x) or x_hi - x_lo <= 1e-15 * (1.0 + x_hi):
            return lo + nxt * nxt
        x = nxt
    return lo + x * x


def envelope(peak: np.ndarray, w1: np.ndarray, a: np.ndarray, px4: Px4Legs
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per leg: (slows on PX4's envelope, its time s, the tail s, its end speed m/s), as
    :func:`brake` has them."""
    d, r = px4.brake_delay_s, px4.radius_m
    stop = w1 <= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        vend = np.where(stop, -a * d + np.sqrt(a * a * d * d + 2.0 * a * r), w1)
        on = (d > 0) & (peak > vend)
        t_env = np.where(on, (peak - vend) / a + d * np.log(peak / vend), 0.0)
        tail = np.where(on & ~stop, np.maximum(d - r / (PX4_XY_TRAJ_P * w1), 0.0), 0.0)
    return on, np.nan_to_num(t_env), np.nan_to_num(tail), vend


def envelope_at(frac: np.ndarray, peak: np.ndarray, vend: np.ndarray, a: np.ndarray,
                     d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(time s, distance m) into PX4's envelope where its speed has gone ``frac`` of the way
    from ``peak`` to ``vend`` (m/s): samples by speed, each in closed form."""
    v = peak + frac * (vend - peak)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (peak - v) / a + d * np.log(peak / v)
    return np.nan_to_num(t), (peak * peak - v * v) / (2 * a) + d * (peak - v)
