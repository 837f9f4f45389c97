"""3D Douglas-Peucker over numpy arrays, with the time-synchronised distance (SED) by default.

Douglas-Peucker keeps the first and last point and splits every chord at its farthest point while
that point is farther than the tolerance. What "farther" means decides what the result is good for:

``"sed"``
    The time-synchronised Euclidean distance: from the point recorded at time t to where the
    chord's uniform motion puts the vehicle at that same t. The simplified track then stays
    within the tolerance of the recorded one *at every recorded time*, which is what a 4D plan
    needs: a hover keeps its start and end, a slow leg and a fast leg do not merge.
``"spatial"``
    The plain 3D point-to-segment distance: a faithful path, but timing along it can be lost.

With a separate vertical tolerance, ``"sed"`` checks horizontal and vertical gaps separately (a
cylinder, like a protected volume); ``"spatial"`` stretches the vertical axis by
``tolerance_m / tolerance_v_m`` and then measures 3D (an ellipsoid).

The work list is processed a whole level at a time: every open chord is checked in the same numpy
pass over the points it covers, each is split at its own farthest point, and chords whose points
are all within tolerance drop out with their points. That gives exactly the classical result
(each chord's decision depends only on its own points) with a few dozen array passes instead of a
Python step per chord, and no recursion.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

Mode = Literal["sed", "spatial"]
MODES = ("sed", "spatial")


def _offsets(
    t: np.ndarray, p: np.ndarray, idx: np.ndarray, a: np.ndarray, b: np.ndarray, mode: str
) -> np.ndarray:
    """Offset vectors (m), shape (len(idx), 3), of points ``idx`` from their chords ``a``-``b``."""
    pa = p[a]
    u = p[b] - pa
    if mode == "sed":
        with np.errstate(invalid="ignore", divide="ignore"):
            f = (t[idx] - t[a]) / (t[b] - t[a])
    else:
        v = p[idx] - pa
        uu = np.einsum("ij,ij->i", u, u)
        with np.errstate(invalid="ignore", divide="ignore"):
            f = np.einsum("ij,ij->i", v, u) / uu
        f = np.clip(np.nan_to_num(f, nan=0.0), 0.0, 1.0)  # zero-length chord: distance to a point
    return p[idx] - (pa + u * f[:, None])


def _score(d: np.ndarray, mode: str, tol_h: float, tol_v: float | None) -> np.ndarray:
    """Squared distance in units of the tolerance: > 1 means out of tolerance."""
    if tol_v is None or mode == "spatial":  # spatial: the vertical axis is already stretched
        return np.einsum("ij,ij->i", d, d) / (tol_h * tol_h)
    dh = (d[:, 0] ** 2 + d[:, 1] ** 2) / (tol_h * tol_h)
    dv = d[:, 2] ** 2 / (tol_v * tol_v)
    return np.maximum(dh, dv)


def check_parameters(tolerance_m: float, tolerance_v_m: float | None, mode: str) -> None:
    """Raise ValueError for a tolerance that is not a positive number of metres or a bad mode."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    for name, tol in (("tolerance_m", tolerance_m), ("tolerance_v_m", tolerance_v_m)):
        if tol is not None and not (np.isfinite(tol) and tol > 0):
            raise ValueError(f"{name} must be a positive number of metres, got {tol!r}")


def douglas_peucker(
    t_s: np.ndarray,
    enu_m: np.ndarray,
    *,
    tolerance_m: float = 1.0,
    tolerance_v_m: float | None = None,
    mode: Mode = "sed",
) -> np.ndarray:
    """Indices of the points Douglas-Peucker keeps.

    Parameters
    ----------
    t_s : numpy.ndarray, shape (N,)
        Strictly increasing times, s (used by ``"sed"``).
    enu_m : numpy.ndarray, shape (N, 3)
        Positions, m.
    tolerance_m : float
        Largest allowed distance, m (horizontal only when ``tolerance_v_m`` is given).
    tolerance_v_m : float, optional
        Largest allowed vertical distance, m; default: one 3D tolerance.
    mode : {"sed", "spatial"}
        Time-synchronised or plain spatial distance (see the module docstring).

    Returns
    -------
    numpy.ndarray of int, shape (K,)
        Sorted indices, always including 0 and N - 1 (K = N when N <= 2).
    """
    check_parameters(tolerance_m, tolerance_v_m, mode)
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(enu_m, dtype=float)
    n = len(t)
    if n <= 2:
        return np.arange(n)
    if mode == "spatial" and tolerance_v_m is not None:
        p = p * np.array([1.0, 1.0, tolerance_m / tolerance_v_m])
    keep = np.zeros(n, dtype=bool)
    keep[[0, -1]] = True
    # open points and, for each, the chord (a, b) that covers it; sorted by index throughout
    idx = np.arange(1, n - 1)
    a = np.zeros(n - 2, dtype=np.intp)
    b = np.full(n - 2, n - 1, dtype=np.intp)
    pos = np.arange(n - 2)
    while idx.size:
        score = _score(_offsets(t, p, idx, a, b, mode), mode, tolerance_m, tolerance_v_m)
        starts = np.flatnonzero(np.r_[True, a[1:] != a[:-1]])
        counts = np.diff(np.r_[starts, idx.size])
        worst = np.maximum.reduceat(score, starts)
        worst_each = np.repeat(worst, counts)
        # first position of the maximum within each chord
        at = np.minimum.reduceat(np.where(score == worst_each, pos[: idx.size], idx.size), starts)
        split = worst > 1.0
        if not split.any():
            break
        mid = idx[at[split]]
        keep[mid] = True
        split_each = np.repeat(split, counts)
        mid_each = np.repeat(np.where(split, idx[np.minimum(at, idx.size - 1)], -1), counts)
        live = split_each & (idx != mid_each)
        idx, a, b, mid_each = idx[live], a[live], b[live], mid_each[live]
        left = idx < mid_each
        b = np.where(left, mid_each, b)
        a = np.where(left, a, mid_each)
    return np.flatnonzero(keep)


def deviations_m(
    t_s: np.ndarray,
    enu_m: np.ndarray,
    kept: np.ndarray,
    *,
    mode: Mode = "sed",
) -> np.ndarray:
    """Distance (m, 3D) of every point from the simplified track ``enu_m[kept]``.

    In ``"sed"`` mode this is the distance to where the simplified track is at the point's own
    time; in ``"spatial"`` mode the distance to the segment that replaced it.

    Returns
    -------
    numpy.ndarray, shape (N,)
        Zero at the kept points.
    """
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(enu_m, dtype=float)
    kept = np.asarray(kept, dtype=np.intp)
    if len(kept) < 2:
        return np.zeros(len(t))
    i = np.arange(len(t))
    seg = np.clip(np.searchsorted(kept, i, side="right") - 1, 0, len(kept) - 2)
    d = _offsets(t, p, i, kept[seg], kept[seg + 1], mode)
    return np.linalg.norm(d, axis=1)
