"""Zero-phase smoothing of a recorded track: less GPS noise, no shift in time.

A causal filter (a moving average over the past, a one-sided low-pass) delays the path, so a
vehicle would reach every waypoint late. A Savitzky-Golay filter (scipy.signal.savgol_filter) fits
a low-order polynomial over a window centred on each sample: it is symmetric, hence zero-phase, and
a cubic keeps turns and accelerations much better than a moving average of the same length.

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
    from scipy.signal import savgol_filter  # heavy (0.7 s): loaded on first use, not by the CLI

    return savgol_filter(rows, w, polyorder, axis=-1, mode="interp")
