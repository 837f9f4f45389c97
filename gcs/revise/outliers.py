"""Single-sample spike removal before smoothing and Douglas-Peucker.

Douglas-Peucker keeps a spike (it is the point farthest from any chord) and a smoother smears it
over its window, so spikes go first. The gate looks at each sample against the straight line
through its two neighbours at the same time: the gap ``d`` it leaves there would need an
acceleration of ``2 d / (h1 h2)`` (``h1``, ``h2`` the time steps to the neighbours; the end
samples are compared with the line through the next two). A sample is an outlier when that gap
is larger than ``min_spike_m`` *and* the acceleration is more than ``max_accel_m_s2`` -- the
first condition spares GPS noise at high rates, the second spares real manoeuvres at low rates.
Only the worst sample of a neighbourhood goes in one round (its neighbours look bad only because
of it), and rounds repeat until nothing more is found. Every round is vectorised.
"""

from __future__ import annotations

import numpy as np

#: The end samples are checked against an extrapolation, which carries about twice the noise.
END_FACTOR = 1.6


def _gaps(t: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gap (m), implied acceleration (m/s^2) and threshold scale for each of ``len(t) >= 3``."""
    n = len(t)
    pred = np.empty_like(p)
    h1 = np.empty(n)
    h2 = np.empty(n)
    # interior: interpolate the neighbours at the sample's own time
    ta, tb = t[:-2], t[2:]
    w = ((t[1:-1] - ta) / (tb - ta))[:, None]
    pred[1:-1] = p[:-2] + (p[2:] - p[:-2]) * w
    h1[1:-1] = t[1:-1] - ta
    h2[1:-1] = tb - t[1:-1]
    # ends: extrapolate the line through the next two samples
    for i, j, k in ((0, 1, 2), (n - 1, n - 2, n - 3)):
        pred[i] = p[j] + (p[j] - p[k]) * ((t[i] - t[j]) / (t[j] - t[k]))
        h1[i] = abs(t[i] - t[j])
        h2[i] = abs(t[i] - t[k])
    gap = np.linalg.norm(p - pred, axis=1)
    accel = 2.0 * gap / (h1 * h2)
    scale = np.ones(n)
    scale[[0, -1]] = END_FACTOR
    return gap, accel, scale


def find_outliers(
    t_s: np.ndarray,
    enu_m: np.ndarray,
    *,
    min_spike_m: float = 5.0,
    max_accel_m_s2: float = 20.0,
    max_rounds: int = 20,
) -> np.ndarray:
    """Mask of the samples that are single-sample spikes.

    Parameters
    ----------
    t_s : numpy.ndarray, shape (N,)
        Strictly increasing times, s.
    enu_m : numpy.ndarray, shape (N, 3)
        Positions, m.
    min_spike_m : float
        Smallest gap from the neighbours' line that can be a spike, m (5 m is about 7 standard
        deviations of 0.6 m GPS noise).
    max_accel_m_s2 : float
        Largest acceleration the vehicle really makes, m/s^2.
    max_rounds : int
        Upper bound on removal rounds.

    Returns
    -------
    numpy.ndarray of bool, shape (N,)
        True for samples to drop. The first and last sample can be outliers too; at least three
        samples always remain.
    """
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(enu_m, dtype=float)
    out = np.zeros(len(t), dtype=bool)
    for _ in range(max_rounds):
        idx = np.flatnonzero(~out)
        if len(idx) < 4:  # dropping one more would leave too little to judge the rest by
            break
        gap, accel, scale = _gaps(t[idx], p[idx])
        bad = (gap > min_spike_m * scale) & (accel > max_accel_m_s2)
        if not bad.any():
            break
        # keep only local maxima of the gap: a spike also spoils its neighbours' lines
        left = np.r_[-np.inf, gap[:-1]]
        right = np.r_[gap[1:], -np.inf]
        worst = bad & (gap >= left) & (gap > right)
        if not worst.any():  # a plateau of equal gaps: take its first sample
            worst[np.flatnonzero(bad)[0]] = True
        out[idx[worst]] = True
    return out
