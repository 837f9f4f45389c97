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

No recursion: the work list of open chords is processed a whole level at a time. A chord over
``BIG_CHORD`` points is checked on contiguous slices of the coordinate arrays (in cache-sized
blocks); the many short chords of the deeper levels are checked together in batches, with
segment-wise maxima. Each chord is split at its own farthest point or, when every point is within
tolerance, dropped with its points. Each chord's decision depends only on its own points, so the
result is exactly the textbook recursion's (the first farthest point wins ties), for a few dozen
array passes per level instead of a Python step per point.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

#: A chord end: one sample index or an array of them.
Index = int | np.integer | np.ndarray

Mode = Literal["sed", "spatial"]
MODES = ("sed", "spatial")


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
        p = p * np.array([1.0, 1.0, tolerance_m / tolerance_v_m])  # the ellipsoid metric
    keep = np.zeros(n, dtype=bool)
    keep[[0, -1]] = True
    metric = _Metric(t, p, tolerance_m, tolerance_v_m if mode == "sed" else None, mode)
    # open chords; every point strictly between a chord's ends is still undecided
    ga = np.array([0])
    gb = np.array([n - 1])
    while ga.size:
        counts = gb - ga - 1
        big = counts >= BIG_CHORD
        new_a: list[np.ndarray] = []
        new_b: list[np.ndarray] = []
        # long chords one at a time, on contiguous slices (no gathers)
        for a, b in zip(ga[big].tolist(), gb[big].tolist(), strict=True):
            worst, m = metric.chord(a, b)
            if worst > 1.0:
                keep[m] = True
                new_a.append(np.array([a, m]))
                new_b.append(np.array([m, b]))
        # short chords together, in batches of about BLOCK points (cache-sized)
        small = np.flatnonzero(~big)
        if small.size:
            ends = np.cumsum(counts[small])
            cuts = np.searchsorted(ends, np.arange(BLOCK, ends[-1], BLOCK), side="right")
            for part in np.split(small, np.unique(cuts)):
                if part.size:
                    sa, sb = metric.batch(ga[part], gb[part], counts[part])
                    keep[sb[::2]] = True
                    new_a.append(sa)
                    new_b.append(sb)
        if not new_a:
            break
        ga = np.concatenate(new_a)
        gb = np.concatenate(new_b)
        interior = gb - ga > 1
        ga, gb = ga[interior], gb[interior]
    return np.flatnonzero(keep)


#: Chords over this many points are checked one by one on array slices; shorter ones in batches.
BIG_CHORD = 1000
#: Points per block of array arithmetic: small enough for the arrays to stay in cache.
BLOCK = 1 << 15


class _Metric:
    """Squared distance in units of the tolerance (> 1: out of tolerance) of chord points.

    For SED the chord is uniform motion ``c + v t``; subtracting it needs no interpolation
    fraction per point. Times are taken relative to the first so ``c`` stays well conditioned.
    """

    def __init__(self, t: np.ndarray, p: np.ndarray, tol_h: float, tol_v: float | None,
                 mode: str):
        self.t = t - t[0]
        self.x, self.y, self.z = (np.ascontiguousarray(p[:, k]) for k in range(3))
        self.sed = mode == "sed"
        self.inv_h2 = 1.0 / (tol_h * tol_h)
        self.inv_v2 = None if tol_v is None else 1.0 / (tol_v * tol_v)
        size = min(len(t), BLOCK + BIG_CHORD)
        self._buf = np.empty((6, size))  # arithmetic
        self._gather = np.empty((11, size))  # batched chords: 4 point arrays, up to 7 line arrays

    def _lines(self, a: Index, b: Index) -> tuple[Any, ...]:
        """Per chord: (cx, cy, cz, vx, vy, vz) for SED, (ax, ay, az, ux, uy, uz, 1/|u|^2) else."""
        x, y, z, t = self.x, self.y, self.z, self.t
        ux, uy, uz = x[b] - x[a], y[b] - y[a], z[b] - z[a]
        if self.sed:
            inv_dt = 1.0 / (t[b] - t[a])
            vx, vy, vz = ux * inv_dt, uy * inv_dt, uz * inv_dt
            return (x[a] - vx * t[a], y[a] - vy * t[a], z[a] - vz * t[a], vx, vy, vz)
        uu = ux * ux + uy * uy + uz * uz
        with np.errstate(divide="ignore"):
            inv_uu = np.where(uu > 0, 1.0 / np.where(uu > 0, uu, 1.0), 0.0)
        return (x[a], y[a], z[a], ux, uy, uz, inv_uu)

    def _line(self, a: int, b: int) -> tuple[float, ...]:
        """:meth:`_lines` for one chord, in Python floats (numpy scalars are slow one by one)."""
        x, y, z, t = self.x, self.y, self.z, self.t
        xa, ya, za = x.item(a), y.item(a), z.item(a)
        ux, uy, uz = x.item(b) - xa, y.item(b) - ya, z.item(b) - za
        if self.sed:
            ta = t.item(a)
            inv_dt = 1.0 / (t.item(b) - ta)
            vx, vy, vz = ux * inv_dt, uy * inv_dt, uz * inv_dt
            return (xa - vx * ta, ya - vy * ta, za - vz * ta, vx, vy, vz)
        uu = ux * ux + uy * uy + uz * uz
        return (xa, ya, za, ux, uy, uz, 1.0 / uu if uu > 0 else 0.0)

    def _score(self, pt: Any, px: Any, py: Any, pz: Any, line: Sequence[Any]) -> np.ndarray:
        """Scores of points against their lines (scalars, or arrays like the points).

        Works in preallocated buffers (a fresh large temporary per operation costs more than
        the arithmetic); the result is a view of one, valid until the next call.
        """
        m = len(pt)
        buf = self._buf if m <= self._buf.shape[1] else np.empty((6, m))
        d, e = buf[0, :m], buf[1, :m]
        if self.sed:
            cx, cy, cz, vx, vy, vz = line
            np.multiply(pt, vx, out=d)
            d += cx
            np.subtract(px, d, out=d)
            np.square(d, out=d)
            np.multiply(pt, vy, out=e)
            e += cy
            np.subtract(py, e, out=e)
            np.square(e, out=e)
            d += e
            np.multiply(pt, vz, out=e)
            e += cz
            np.subtract(pz, e, out=e)
            np.square(e, out=e)
        else:
            ax, ay, az, ux, uy, uz, inv_uu = line
            wx, wy, wz, f = buf[2, :m], buf[3, :m], buf[4, :m], buf[5, :m]
            np.subtract(px, ax, out=wx)
            np.subtract(py, ay, out=wy)
            np.subtract(pz, az, out=wz)
            np.multiply(wx, ux, out=f)
            np.multiply(wy, uy, out=e)
            f += e
            np.multiply(wz, uz, out=e)
            f += e
            f *= inv_uu
            np.clip(f, 0.0, 1.0, out=f)
            for w, u in ((wx, ux), (wy, uy), (wz, uz)):
                np.multiply(u, f, out=e)
                w -= e
                np.square(w, out=w)
            np.add(wx, wy, out=d)
            e[:] = wz
        # d: horizontal squared distance, e: vertical squared distance
        if self.inv_v2 is None:
            d += e
            d *= self.inv_h2
            return d
        d *= self.inv_h2
        e *= self.inv_v2
        return np.maximum(d, e, out=d)

    def chord(self, a: int, b: int) -> tuple[float, int]:
        """Worst score of points ``a+1 .. b-1`` against chord ``a``-``b``, and its point.

        Long chords go in blocks of BLOCK points so each block's arithmetic stays in cache.
        """
        line = self._line(a, b)
        worst, at = -1.0, a + 1
        for lo in range(a + 1, b, BLOCK):
            sl = slice(lo, min(lo + BLOCK, b))
            score = self._score(self.t[sl], self.x[sl], self.y[sl], self.z[sl], line)
            k = int(np.argmax(score))
            if score[k] > worst:  # strictly: the first maximum wins, as in one pass
                worst, at = float(score[k]), lo + k
        return worst, at

    def batch(self, ga: np.ndarray, gb: np.ndarray,
              counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Split every chord whose worst point is out of tolerance at that point.

        Returns the new chords' ends ``(a, b)``, two per split chord (left, right), the split
        points being ``b[::2]``.
        """
        total = int(counts.sum())
        starts = np.cumsum(counts) - counts
        g = np.repeat(np.arange(ga.size), counts)  # chord of each point
        idx = np.arange(total) + np.repeat(ga + 1 - starts, counts)
        gather = self._gather if total <= self._gather.shape[1] else np.empty((11, total))
        lines = self._lines(ga, gb)  # 6 (SED) or 7 (spatial) arrays
        line = [np.take(v, g, out=row[:total])
                for v, row in zip(lines, gather[4 : 4 + len(lines)], strict=True)]
        pts = [np.take(v, idx, out=row[:total])
               for v, row in zip((self.t, self.x, self.y, self.z), gather[:4], strict=True)]
        pt, px, py, pz = pts
        score = self._score(pt, px, py, pz, line)
        worst = np.maximum.reduceat(score, starts)
        split = worst > 1.0
        if not split.any():
            return np.empty(0, np.intp), np.empty(0, np.intp)
        hits = np.flatnonzero(score == worst[g])
        hit_g = g[hits]
        first = np.r_[True, hit_g[1:] != hit_g[:-1]]  # the first maximum of each chord
        hits, hit_g = hits[first], hit_g[first]
        sel = split[hit_g]
        mid = idx[hits[sel]]
        a, b = ga[hit_g[sel]], gb[hit_g[sel]]
        return np.column_stack([a, mid]).ravel(), np.column_stack([mid, b]).ravel()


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
    metric = _Metric(t, p, 1.0, None, mode)  # unit tolerance: the score is the squared distance
    seg = np.repeat(np.arange(len(kept) - 1), np.diff(kept))  # segment of points kept[0]..[-1]-1
    i = slice(kept[0], kept[-1])
    line = [v[seg] for v in metric._lines(kept[:-1], kept[1:])]
    d = np.zeros(len(t))
    d[i] = metric._score(metric.t[i], metric.x[i], metric.y[i], metric.z[i], line)
    np.sqrt(d, out=d)
    d[kept] = 0.0
    return d
