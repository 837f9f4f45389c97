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
from scipy.signal import savgol_filter

#: Spacing counted as even when every step is within this fraction of the median step.
EVEN_TOLERANCE = 0.05
#: The even grid never gets more than this many points per recorded sample.
MAX_GRID_FACTOR = 4


def smooth(
    t_s: np.ndarray, enu_m: np.ndarray, *, window_s: float = 3.0, polyorder: int = 3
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

    Returns
    -------
    numpy.ndarray, shape (N, 3)
        A new array (the input is not modified). Tracks too short for the window come back as a
        copy.
    """
    t = np.asarray(t_s, dtype=float)
    p = np.array(enu_m, dtype=float)
    n = len(t)
    if window_s <= 0 or n < polyorder + 2:
        return p
    dt = np.diff(t)
    step = float(np.median(dt))
    even = bool(np.all(np.abs(dt - step) <= EVEN_TOLERANCE * step))
    if even:
        return _savgol(p.T, window_s / step, polyorder).T.copy()
    span = t[-1] - t[0]
    m = int(np.ceil(span / step)) + 1
    if m > MAX_GRID_FACTOR * n:
        m = MAX_GRID_FACTOR * n
    grid = np.linspace(t[0], t[-1], m)
    step = span / (m - 1)
    on_grid = np.stack([np.interp(grid, t, p[:, k]) for k in range(3)])
    smoothed = _savgol(on_grid, window_s / step, polyorder)
    return np.column_stack([np.interp(t, grid, smoothed[k]) for k in range(3)])


def _savgol(rows: np.ndarray, window_samples: float, polyorder: int) -> np.ndarray:
    """Savitzky-Golay along the last axis of ``rows`` (one row per axis, contiguous)."""
    rows = np.ascontiguousarray(rows)
    n = rows.shape[-1]
    w = round(window_samples) | 1  # odd, centred
    w = min(w, n if n % 2 else n - 1)
    if w <= polyorder:
        return rows.copy()
    return savgol_filter(rows, w, polyorder, axis=-1, mode="interp")
