"""Zero-phase smoothing of a recorded track: less GPS noise, no shift in time.

A causal filter (a moving average over the past, a one-sided low-pass) delays the path, so a
vehicle would reach every waypoint late. A Savitzky-Golay filter fits a low-order polynomial over
a window centred on each sample: it is symmetric, hence zero-phase, and a cubic keeps turns and
accelerations much better than a moving average of the same length. :func:`savgol` is
``scipy.signal.savgol_filter(..., mode="interp")`` in a few lines of numpy (the same
coefficients, the same polynomial fits at the ends; a test holds the two together): importing
``scipy.signal`` costs seconds, more than smoothing every track of a fleet.

Savitzky-Golay needs evenly spaced samples. Logs are nearly so, except for dropped samples and the
outliers taken out before; when the spacing is uneven the track is interpolated onto an even grid
at the median step, smoothed there and read back at the recorded times.
"""

from __future__ import annotations

import numpy as np

#: Spacing counted as even when every step is within this fraction of the median step.
EVEN_TOLERANCE = 0.05
#: The even grid never gets more than this many points per recorded sample.
MAX_GRID_FACTOR = 4


def smooth(
    t_s: np.ndarray,
    enu_m: np.ndarray,
    *,
    window_s: float = 3.0,
    polyorder: int = 3,
    drop: np.ndarray | None = None,
) -> np.ndarray:
    """Savitzky-Golay smoothed positions at the same times.

    Parameters
    ----------
    t_s : numpy.ndarray, shape (N,)
        Strictly increasing times, s.
    enu_m : numpy.ndarray, shape (N, 3)
        Positions, m.
    window_s : float
        Length of the centred fitting window, s; 0 turns smoothing off. Longer removes more noise
        and rounds turns more.
    polyorder : int
        Degree of the local polynomial.
    drop : numpy.ndarray of bool, shape (N,), optional
        Samples to leave out (outliers): the track is smoothed as if they had never been
        recorded, and only the others are returned.

    Returns
    -------
    numpy.ndarray, shape (M, 3)
        A new array (the input is not modified), M = N minus the dropped samples. Tracks too
        short for the window come back as a copy.
    """
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(enu_m, dtype=float)
    keep = None if drop is None or not np.any(drop) else ~np.asarray(drop, dtype=bool)
    n = len(t) if keep is None else int(keep.sum())
    if window_s <= 0 or n < polyorder + 2:
        return p.copy() if keep is None else p[keep]
    step, even = _spacing(t)
    if even and keep is not None:
        # evenly recorded, a few samples dropped: bridge them by straight lines between their
        # kept neighbours, at their own times; smooth on the original even grid; keep the rest
        # (dropped samples before the first or after the last kept one are cut off, not held)
        kept = np.flatnonzero(keep)
        lo, hi = kept[0], kept[-1] + 1
        rows = np.array(p[lo:hi].T)
        gone = np.flatnonzero(~keep[lo:hi]) + lo
        at = np.searchsorted(kept, gone)
        left, right = kept[at - 1], kept[at]
        w = (t[gone] - t[left]) / (t[right] - t[left])
        rows[:, gone - lo] = rows[:, left - lo] + (rows[:, right - lo] - rows[:, left - lo]) * w
        return _savgol(rows, window_s / step, polyorder).T[keep[lo:hi]]
    tk, pk = (t, p) if keep is None else (t[keep], p[keep])
    if keep is not None:
        step, even = _spacing(tk)
    if even:
        return _savgol(pk.T, window_s / step, polyorder).T.copy()
    span = tk[-1] - tk[0]
    m = min(int(np.ceil(span / step)) + 1, MAX_GRID_FACTOR * n)
    grid = np.linspace(tk[0], tk[-1], m)
    on_grid = np.stack([np.interp(grid, tk, pk[:, k]) for k in range(3)])
    smoothed = _savgol(on_grid, window_s / (span / (m - 1)), polyorder)
    return np.column_stack([np.interp(tk, grid, smoothed[k]) for k in range(3)])


def _spacing(t: np.ndarray) -> tuple[float, bool]:
    """Median step (s) and whether every step is within EVEN_TOLERANCE of it."""
    if len(t) < 2:
        return 1.0, True
    dt = np.diff(t)
    step = float(np.median(dt))
    return step, bool(np.all(np.abs(dt - step) <= EVEN_TOLERANCE * step))


def _savgol(rows: np.ndarray, window_samples: float, polyorder: int) -> np.ndarray:
    """Savitzky-Golay along the last axis of ``rows`` (one row per axis, contiguous)."""
    rows = np.ascontiguousarray(rows)
    n = rows.shape[-1]
    w = round(window_samples) | 1  # odd, centred
    w = min(w, n if n % 2 else n - 1)
    if w <= polyorder:
        return rows.copy()
    return savgol(rows, w, polyorder)


def savgol_coeffs(window: int, polyorder: int) -> np.ndarray:
    """The smoothing weights of a centred, odd ``window`` (samples) fitting a ``polyorder``
    polynomial: least squares of the Vandermonde system, as ``scipy.signal.savgol_coeffs``."""
    half = window // 2
    x = np.arange(half, -half - 1, -1, dtype=float)  # reversed: weights for a convolution
    a = x ** np.arange(polyorder + 1).reshape(-1, 1)
    y = np.zeros(polyorder + 1)
    y[0] = 1.0
    return np.linalg.lstsq(a, y, rcond=None)[0]


def savgol(rows: np.ndarray, window: int, polyorder: int) -> np.ndarray:
    """Savitzky-Golay smoothing of each row of ``rows`` (..., n) with an odd ``window`` <= n
    (samples) and ``polyorder`` < window: the centred fit inside, and at each end the
    polynomial fitted to the first (last) ``window`` samples (scipy's ``mode="interp"``)."""
    x = np.asarray(rows, dtype=float)
    flat = x.reshape(-1, x.shape[-1])
    n, half = flat.shape[-1], window // 2
    c = savgol_coeffs(window, polyorder)
    out = np.empty_like(flat)
    # out[i] = sum_k c[k] x[i + half - k], summed as scipy.ndimage sums it (the same bits):
    # weights symmetric (or antisymmetric) within machine epsilon go pairwise from the
    # outermost in with the weight of the earlier side, others one by one
    wt = c[::-1]
    mid = slice(half, n - half)
    eps = np.finfo(float).eps

    def at(j: int) -> np.ndarray:
        return flat[:, half + j:n - half + j]

    acc = at(0) * wt[half]
    if np.all(np.abs(wt - wt[::-1]) <= eps):
        for j in range(half, 0, -1):
            acc += (at(-j) + at(j)) * wt[half - j]
    elif np.all(np.abs(wt[half + 1:] + wt[half - 1::-1]) <= eps):
        for j in range(half, 0, -1):
            acc += (at(-j) - at(j)) * wt[half - j]
    else:
        acc = at(half) * wt[-1]
        for j in range(-half, half):
            acc += at(j) * wt[half + j]
    out[:, mid] = acc
    pos = np.arange(window, dtype=float)
    for lo, idx in ((0, pos[:half]), (n - window, pos[window - half:])):
        fit = np.polyfit(pos, flat[:, lo:lo + window].T, polyorder)
        vals = np.polyval(fit, idx.reshape(-1, 1))  # (half, rows)
        out[:, lo + idx.astype(int)] = vals.T
    return out.reshape(x.shape)
