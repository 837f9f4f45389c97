"""Single-sample spike removal before smoothing and Douglas-Peucker.

Douglas-Peucker keeps a spike (it is the point farthest from any chord) and a smoother smears it
over its window, so spikes go first. The gate looks at each sample against the straight line
through its two neighbours at the same time: the gap ``d`` it leaves there would need an
acceleration of ``2 d / (h1 h2)`` (``h1``, ``h2`` the time steps to the neighbours; the end
samples are compared with the line through the next two). A sample is an outlier when that gap
is larger than ``min_spike_m`` *and* the acceleration is more than ``max_accel_m_s2`` -- the
first condition spares GPS noise at high rates, the second spares real manoeuvres at low rates.
Only the worst sample of a neighbourhood goes in one round (its neighbours look bad only because
of it), and rounds repeat until nothing more is found; after the first, a round only looks at
the few samples around those just dropped (nothing else changed). Every round is vectorised.
"""

from __future__ import annotations

import numpy as np

#: The end samples are checked against an extrapolation, which carries about twice the noise.
END_FACTOR = 1.6
#: Samples per block of array arithmetic (cache-sized).
BLOCK = 1 << 15


def _gaps_at(t: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray, idx: np.ndarray,
             pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Squared gap (m^2), ``h1 h2`` (s^2) and threshold scale at open positions ``pos``.

    ``idx`` lists the samples still in (sorted); ``pos`` indexes it. Sample ``idx[pos]`` is
    compared with the line through its neighbours in ``idx`` (the next two at the ends) at its
    own time.
    """
    m = len(idx)
    lo, hi = pos == 0, pos == m - 1
    j = np.where(lo, 1, np.where(hi, m - 2, pos - 1))
    k = np.where(lo, 2, np.where(hi, m - 3, pos + 1))
    i, j, k = idx[pos], idx[j], idx[k]
    ti, tj, tk = t[i], t[j], t[k]
    w = (ti - tj) / (tk - tj)
    gap2 = np.zeros(len(pos))
    for c in (x, y, z):
        cj = c[j]
        d = c[i] - cj - (c[k] - cj) * w
        gap2 += d * d
    h = np.abs(ti - tj) * np.abs(tk - ti)
    scale = np.where(lo | hi, END_FACTOR, 1.0)
    return gap2, h, scale


def _gaps_all(t: np.ndarray, x: np.ndarray, y: np.ndarray,
              z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_gaps_at` for every sample of a track nothing was dropped from yet.

    The neighbours are then plain shifted slices: no gathers, in cache-sized blocks.
    """
    n = len(t)
    gap2 = np.empty(n)
    h = np.empty(n)
    for lo in range(1, n - 1, BLOCK):
        hi = min(lo + BLOCK, n - 1)
        i, j, k = slice(lo, hi), slice(lo - 1, hi - 1), slice(lo + 1, hi + 1)
        h1 = t[i] - t[j]
        h2 = t[k] - t[i]
        w = h1 / (h1 + h2)
        acc = gap2[i]
        acc[:] = 0.0
        for c in (x, y, z):
            d = c[k] - c[j]
            d *= w
            d += c[j]
            np.subtract(c[i], d, out=d)
            d *= d
            acc += d
        np.multiply(h1, h2, out=h[i])
    ends = np.array([0, n - 1])
    g_end, h_end, _ = _gaps_at(t, x, y, z, np.arange(n), ends)
    gap2[ends], h[ends] = g_end, h_end
    scale = np.ones(n)
    scale[ends] = END_FACTOR
    return gap2, h, scale


def _around(q: np.ndarray, lo: int, hi: int, m: int) -> np.ndarray:
    """Sorted unique positions ``q + lo .. q + hi - 1``, clipped to ``0 .. m - 1``."""
    return np.unique(np.clip((q[:, None] + np.arange(lo, hi)).ravel(), 0, m - 1))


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
    x, y, z = (np.ascontiguousarray(p[:, c]) for c in range(3))
    out = np.zeros(len(t), dtype=bool)
    removed = None
    for _ in range(max_rounds):
        idx = np.flatnonzero(~out)
        m = len(idx)
        if m < 4:  # dropping one more would leave too little to judge the rest by
            break
        if removed is None:  # first round: every sample
            look = np.arange(m)
            judge = np.ones(m, dtype=bool)
        else:
            # later rounds: dropping the sample between open positions q-1 and q changed the
            # gaps at q-1 and q, so only q-2 .. q+1 can turn into local maxima (q-3 .. q+2 are
            # needed to tell); the ends are extrapolated from two neighbours, so look there too
            q = np.r_[np.searchsorted(idx, removed), 1, m - 1]
            look = _around(q, -3, 3, m)
            judge = np.isin(look, _around(q, -2, 2, m))
        if removed is None:
            gap2, h, scale = _gaps_all(t, x, y, z)
        else:
            gap2, h, scale = _gaps_at(t, x, y, z, idx, look)
        bad = (gap2 > (min_spike_m * scale) ** 2) & (gap2 > (0.5 * max_accel_m_s2 * h) ** 2)
        bad &= judge
        if not bad.any():
            break
        # keep only local maxima of the gap: a spike also spoils its neighbours' lines
        full = np.full(m + 2, -np.inf)  # padded: full[pos + 1] is the gap at pos
        full[look + 1] = gap2
        cand = look[bad]
        g = full[cand + 1]
        worst = (g >= full[cand]) & (g > full[cand + 2])
        if not worst.any():  # a plateau of equal gaps: take its first sample
            worst[0] = True
        chosen = cand[worst]
        if m - chosen.size < 3:  # never judge the rest by fewer than three samples
            chosen = chosen[np.argsort(-g[worst], kind="stable")[: m - 3]]
        removed = np.sort(idx[chosen])
        out[removed] = True
    return out
