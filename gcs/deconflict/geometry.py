"""Closest-point-of-approach and protected-cylinder geometry for relative linear motion.

Everything here is about one or many *pairs* moving linearly relative to each other: relative
position ``dp_m`` (m) at time 0 and relative velocity ``dv_m_s`` (m/s), so that the separation at
time ``t`` (s) is ``dp_m + dv_m_s * t``. Arrays broadcast over leading dimensions (N x N pairs in
one call, as BlueSky's state-based detection does); the last axis is the spatial one (3 for ENU,
2 for horizontal, 1 for vertical). Used both by the planner on trajectory segments and by the
live monitor on telemetry velocities. Pure numpy: no I/O.
"""

from __future__ import annotations

import numpy as np


def cpa(dp_m, dv_m_s):
    """Time of closest approach and miss vector, unconstrained in time.

    Parameters
    ----------
    dp_m : array_like, shape (..., D)
        Relative position at time 0, metres.
    dv_m_s : array_like, shape (..., D)
        Relative velocity, m/s.

    Returns
    -------
    t_cpa_s : numpy.ndarray, shape (...)
        ``-(dp . dv) / |dv|^2`` seconds; 0 where the relative velocity is zero (the distance is
        constant, so "now" is as close as it gets).
    miss_m : numpy.ndarray, shape (..., D)
        Relative position at ``t_cpa_s`` (the miss-distance vector), metres.
    """
    dp = np.asarray(dp_m, dtype=float)
    dv = np.asarray(dv_m_s, dtype=float)
    vv = np.einsum("...i,...i->...", dv, dv)
    pv = np.einsum("...i,...i->...", dp, dv)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(vv > 0, -pv / vv, 0.0)
    return t, dp + dv * t[..., None]


def closest_approach(dp_m, dv_m_s, t0_s, t1_s):
    """Minimum distance of ``|dp + dv t|`` over ``t`` in ``[t0_s, t1_s]``, and when.

    Parameters
    ----------
    dp_m, dv_m_s : array_like, shape (..., D)
        Relative position at time 0 (m) and relative velocity (m/s).
    t0_s, t1_s : float or array_like, shape (...)
        Interval bounds, seconds, ``t0_s <= t1_s``.

    Returns
    -------
    d_min_m : numpy.ndarray, shape (...)
        Minimum distance, metres.
    t_min_s : numpy.ndarray, shape (...)
        A time in the interval where it is reached, seconds.
    """
    dp = np.asarray(dp_m, dtype=float)
    dv = np.asarray(dv_m_s, dtype=float)
    t_free, _ = cpa(dp, dv)
    t = np.clip(t_free, t0_s, t1_s)
    return np.linalg.norm(dp + dv * t[..., None], axis=-1), t


def _slab(a, b, limit):
    """Interval of t where ``|a + b t| < limit`` (1-D): (lo, hi), empty when lo >= hi."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = (-limit - a) / b
        r2 = (limit - a) / b
    moving = b != 0
    inside = np.abs(a) < limit
    lo = np.where(moving, np.minimum(r1, r2), np.where(inside, -np.inf, np.inf))
    hi = np.where(moving, np.maximum(r1, r2), np.where(inside, np.inf, -np.inf))
    return lo, hi


def _disc(a, b, radius):
    """Interval of t where ``|a + b t| < radius`` (2-D, last axis): (lo, hi)."""
    bb = np.einsum("...i,...i->...", b, b)
    ab = np.einsum("...i,...i->...", a, b)
    aa = np.einsum("...i,...i->...", a, a)
    c = aa - radius**2
    disc = ab**2 - bb * c
    moving = bb > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.where(disc > 0, disc, 0.0))
        lo_m = (-ab - root) / bb
        hi_m = (-ab + root) / bb
    hit = moving & (disc > 0)
    inside = c < 0
    lo = np.where(moving, np.where(hit, lo_m, np.inf), np.where(inside, -np.inf, np.inf))
    hi = np.where(moving, np.where(hit, hi_m, -np.inf), np.where(inside, np.inf, -np.inf))
    return lo, hi


def cylinder_window(dp_m, dv_m_s, radius_h_m, half_height_v_m, t0_s=-np.inf, t1_s=np.inf):
    """When relative linear motion is inside the protected cylinder, within ``[t0_s, t1_s]``.

    The protected volume is a vertical cylinder of horizontal radius ``radius_h_m`` and
    half-height ``half_height_v_m`` (both metres) around one vehicle; the pair is in conflict
    while the horizontal separation is below the radius *and* the vertical one below the
    half-height (strictly).

    Parameters
    ----------
    dp_m, dv_m_s : array_like, shape (..., 3)
        Relative ENU position at time 0 (m) and relative velocity (m/s).
    radius_h_m, half_height_v_m : float or array_like
        Protected volume, metres.
    t0_s, t1_s : float or array_like, shape (...)
        Interval to look in, seconds.

    Returns
    -------
    t_in_s, t_out_s : numpy.ndarray, shape (...)
        Entry and exit times, seconds. The window is empty where ``t_in_s >= t_out_s``; use
        :func:`in_conflict` for the mask. Either bound may be ``±inf`` for an open interval.
    """
    dp = np.asarray(dp_m, dtype=float)
    dv = np.asarray(dv_m_s, dtype=float)
    h_lo, h_hi = _disc(dp[..., :2], dv[..., :2], radius_h_m)
    v_lo, v_hi = _slab(dp[..., 2], dv[..., 2], half_height_v_m)
    t_in = np.maximum(np.maximum(h_lo, v_lo), t0_s)
    t_out = np.minimum(np.minimum(h_hi, v_hi), t1_s)
    return t_in, t_out


def in_conflict(t_in_s, t_out_s):
    """Mask of non-empty windows from :func:`cylinder_window`."""
    return np.asarray(t_in_s) < np.asarray(t_out_s)


def cylinder_ratio(dp_m, dv_m_s, radius_h_m, half_height_v_m, t0_s, t1_s, *, iterations=48):
    """Smallest scale of the cylinder the relative motion violates within ``[t0_s, t1_s]``.

    ``min_t max(|dp_h + dv_h t| / radius_h, |dp_z + dv_z t| / half_height)``: below 1 means a
    conflict, 0.68 means the pair came within 68 % of the protected cylinder. Both terms are
    convex in ``t``, so their maximum is too: a ternary search, vectorised over pairs.

    Returns
    -------
    ratio : numpy.ndarray, shape (...)
    t_s : numpy.ndarray, shape (...)
        When it is reached, seconds.
    """
    dp = np.asarray(dp_m, dtype=float)
    dv = np.asarray(dv_m_s, dtype=float)
    lo = np.broadcast_to(np.asarray(t0_s, dtype=float), dp.shape[:-1]).copy()
    hi = np.broadcast_to(np.asarray(t1_s, dtype=float), dp.shape[:-1]).copy()

    def f(t):
        r = dp + dv * t[..., None]
        return np.maximum(np.hypot(r[..., 0], r[..., 1]) / radius_h_m,
                          np.abs(r[..., 2]) / half_height_v_m)

    for _ in range(iterations):
        m1 = lo + (hi - lo) / 3
        m2 = hi - (hi - lo) / 3
        left = f(m1) <= f(m2)
        hi = np.where(left, m2, hi)
        lo = np.where(left, lo, m1)
    t = 0.5 * (lo + hi)
    cands = np.stack([np.asarray(t0_s + 0 * t), t, np.asarray(t1_s + 0 * t)], axis=-1)
    vals = np.stack([f(cands[..., k]) for k in range(3)], axis=-1)
    k = np.argmin(vals, axis=-1)
    return np.take_along_axis(vals, k[..., None], -1)[..., 0], np.take_along_axis(
        cands, k[..., None], -1)[..., 0]
