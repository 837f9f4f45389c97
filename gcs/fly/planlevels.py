"""Alert levels from the plans: pairs with a vehicle that conforms, judged on where the plans
take them instead of on straight lines.

Each conforming vehicle's look-ahead follows its own plan from where it really is along it
(:meth:`gcs.fly.monitor.Intent.path`), a non-conforming one's its live velocity; the level comes
from the time to loss of separation against the plain cylinder alone: the proximity margins of
the straight-line levels stay only for pairs where neither vehicle's intent is known. Inside the
cylinder now is loss of separation (the paths start where the vehicles are, so that is their
time 0).

Pure numpy, no I/O.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from gcs.fly.separation import Assessment, Level, Thresholds


def judge_on_plans(a: Assessment, conforms: np.ndarray, pos_enu_m: np.ndarray,
                   vel_enu_m_s: np.ndarray, plan_paths: Callable[[np.ndarray], np.ndarray],
                   th: Thresholds, *, all_pairs_up_to: int) -> np.ndarray:
    """Re-level (in place: ``a.level``, ``a.ttlos_s``) the pairs with a conforming vehicle.

    Parameters
    ----------
    a : Assessment
        The straight-line assessment of this tick.
    conforms : (N,) bool array
        Vehicles that conform to their plans (and are not stale).
    pos_enu_m, vel_enu_m_s : (N, 3) arrays
        Latest positions (m) and velocities (m/s), ENU.
    plan_paths : callable
        ``plan_paths(taus_s)`` -> (N, T, 3): where each plan takes its vehicle ``taus_s``
        seconds from now (:meth:`gcs.fly.monitor.Intent.paths`).
    th : Thresholds
    all_pairs_up_to : int
        Fleets up to this size have every such pair judged (plans can meet on a turn the
        straight line misses); larger ones the pairs the straight-line assessment flags.

    Returns
    -------
    (P,) int8 array
        Per pair: 2 judged on both plans, 1 on one plan, 0 on straight lines.
    """
    judged = (conforms[a.i].astype(np.int8) + conforms[a.j]) * np.isfinite(a.distance_m)
    out = np.zeros_like(judged)
    cand = (judged > 0) & ~(a.stale[a.i] | a.stale[a.j])
    if a.n > all_pairs_up_to:
        cand &= a.level >= Level.ADVISORY
    if not cand.any():
        return out
    taus = np.arange(0.0, th.advisory_ttlos_s + 1e-9, 0.25)
    # Straight lines for everyone, then the plans of those who conform.
    paths = pos_enu_m[:, None, :] + vel_enu_m_s[:, None, :] * taus[None, :, None]
    planned = plan_paths(taus)
    paths[conforms] = planned[conforms]
    ks = np.flatnonzero(cand)
    d = paths[a.j[ks]] - paths[a.i[ks]]  # (K, T, 3)
    known = np.isfinite(d).all(axis=(1, 2))
    h_m, v_m = th.separation.h_m, th.separation.v_m
    inside = (np.hypot(d[..., 0], d[..., 1]) < h_m) & (np.abs(d[..., 2]) < v_m)
    t = np.where(inside.any(axis=1), taus[np.argmax(inside, axis=1)], np.inf)
    lv = (t <= th.advisory_ttlos_s).astype(np.int8) + (t <= th.warning_ttlos_s) + \
        (t <= th.critical_ttlos_s)
    ks, t, lv = ks[known], t[known], lv[known]
    # Inside the cylinder now stays critical whatever the plans say.
    lost = (a.distance_h_m[ks] < h_m) & (a.distance_v_m[ks] < v_m)
    a.level[ks] = np.where(lost, int(Level.CRITICAL), lv)
    a.ttlos_s[ks] = np.where(lost, 0.0, t)
    out[ks] = judged[ks]
    return out
