"""Jerk-limited (S-curve) speed changes along a path: their time, distance and reach.

A change of speed by ``dv`` with acceleration limit ``a`` and jerk limit ``j`` ramps the
acceleration up at ``j``, holds it at ``a``, ramps it down: it takes ``dv/a + a/j`` seconds
(``2 sqrt(dv/j)`` when it never reaches ``a``) and, by symmetry, covers that time times the
mean of the two speeds. The array functions serve many legs at once; the scalar ones
(:func:`tchange_s`, :func:`dchange_m`, :func:`dchange_slope`, :func:`peak_m_s`) are the
inner loop of :func:`gcs.core.motion.solve`, which runs on a few legs at a time. Pure maths,
SI units.
"""

from __future__ import annotations

import math

import numpy as np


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


def change_distance_at_m(u_s, v1, dv, a, j):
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


def tchange_s(dv: float, a: float, j: float) -> float:
    """Scalar :func:`change_time_s` (the solver's inner loop runs on a few legs at a time)."""
    dv = abs(dv)
    if dv <= 0:
        return 0.0
    if math.isinf(a) or math.isinf(j):
        return 0.0
    return dv / a + a / j if dv >= a * a / j else 2.0 * math.sqrt(dv / j)


def dchange_m(v1: float, v2: float, a: float, j: float) -> float:
    return 0.5 * (v1 + v2) * tchange_s(v2 - v1, a, j)


def dchange_slope(w: float, v: float, a: float, j: float) -> float:
    """Derivative of :func:`dchange_m` ``(w, v)`` in ``v`` for ``v >= w`` (m/s per m/s)."""
    x = v - w
    if x <= 0:
        return math.inf  # a short change starts with an infinite slope
    if x >= a * a / j:
        return 0.5 * (x / a + a / j) + 0.5 * (w + v) / a
    return math.sqrt(x / j) + 0.5 * (w + v) / math.sqrt(x * j)


def peak_m_s(w0: float, w1: float, cruise: float, length: float, a: float, j: float) -> float:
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
            if dchange_m(w0, v, a, j) + dchange_m(v, w1, a, j) <= length or v <= w0:
                return max(v, w0)
            v -= 1e-12 * (1.0 + v)
    # Newton in x = sqrt(v - max(w0, w1)), where the distance is smooth (in v its slope is
    # infinite at the start of a short change)
    wm = max(w0, w1)
    lo, hi = 0.0, math.sqrt(top - wm)
    x = hi
    for _ in range(100):
        v = wm + x * x
        f = dchange_m(w0, v, a, j) + dchange_m(v, w1, a, j) - length
        if f <= 0:
            lo = x
        else:
            hi = x
        eps = 2e-14 * (1.0 + hi)
        if hi - lo <= 10 * eps:
            break
        slope = 2 * x * (dchange_slope(w0, v, a, j) + dchange_slope(w1, v, a, j)) if x > 0 \
            else math.inf
        nxt = x - f / slope - math.copysign(eps, f) if math.isfinite(slope) and slope > 0 \
            else 0.5 * (lo + hi)
        x = nxt if lo < nxt < hi else 0.5 * (lo + hi)
    return wm + lo * lo
