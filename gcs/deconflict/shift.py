"""Departure shifts that conflict: for two tracks, the set of time shifts that bring them together.

The prioritised planner asks, again and again, "if this vehicle flew ``d`` seconds later, would it
come inside the protected cylinder of an already planned one?" — once for every ``d`` within the
timing tolerance, and for every departure delay it considers. Instead of checking shifted copies,
this module computes the whole set of conflicting shifts at once, in closed form.

**Pieces.** A track is cut into *pieces*: linear motion ``p0 + v (t - t0)`` for ``t`` in
``[t0, t1]`` (long segments are cut so that each piece is at most :data:`PIECE_M` long, which keeps
the spatial index tight; the geometry is unchanged). Each track also holds its first point for
:data:`HOLD_S` before it and its last point for as long after it (a vehicle waits on its pad and
stays where it landed).

**One piece pair.** Take a piece ``a`` of the moving track (its own clock ``u``) and a piece ``b``
of a fixed one (clock ``t``). Shifted by ``d``, the moving track is at ``a(u)`` at time
``t = u + d``. With ``tau = t - b.t0`` in ``[0, b.t1 - b.t0]`` and ``sigma = u - a.t0`` in
``[0, a.t1 - a.t0]``, the relative position is affine in ``(tau, sigma)``::

    r = (b.p0 - a.p0) + b.v tau - a.v sigma,      d = (b.t0 - a.t0) + tau - sigma

The pair is in conflict where ``|r_h| < H`` (the preimage of a disc under an affine map: an
ellipse, or a strip when the velocities are parallel) and ``|r_z| < V`` (a strip), inside the
rectangle. That region is convex, so the shifts it covers form one interval: the range of
``tau - sigma`` over it. A linear function's extremes over such a region lie at a vertex of the
linear constraints, where a linear constraint meets the ellipse, or where the ellipse's boundary is
tangent to the function's level lines; :func:`pair_intervals` enumerates those points (29 per pair)
for all pairs in one numpy pass and keeps the feasible ones.

The radius ``H`` may differ from one piece pair to the next (the margins are per pair and per
moment: smaller while one vehicle stands by a pad or landing spot the other is near,
:mod:`gcs.deconflict.margins`; each piece says whether its vehicle stands, ``Pieces.stand``).

**All pairs.** The conflicting shifts of two tracks are the union of their pieces' intervals
(projection commutes with union): exact, no offset grid. Feasibility is tested with a small
tolerance, so intervals come out a hair wide, never narrow. Pure numpy, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from gcs.core.arrays import ranks
from gcs.core.trajectory import Trajectory
from gcs.deconflict.margins import stand_end, standing_s

#: Longest piece (m): long legs are cut into pieces this long for the spatial index.
PIECE_M = 12.0
#: Tracks hold their end points this long (s) before their start and after their end.
HOLD_S = 1.0e5
#: Relative tolerance of the feasibility tests (intervals may come out this much wide).
_TOL = 1e-9


@dataclass(frozen=True)
class Pieces:
    """Linear pieces of one or more tracks.

    Attributes
    ----------
    t0_s, t1_s : numpy.ndarray (N,)
        Start and end of each piece, seconds (``t1 > t0``).
    p0_m : numpy.ndarray (N, 3)
        Position at ``t0_s``, metres ENU.
    v_m_s : numpy.ndarray (N, 3)
        Velocity, m/s.
    lo_m, hi_m : numpy.ndarray (N, 3)
        Each piece's bounding box, metres.
    hold : numpy.ndarray (N,) of bool
        The piece is one of the end holds (it does not move).
    stand : numpy.ndarray (N,) of int8
        The vehicle stands on its first point (0) or its last (1) all through the piece, or
        not (-1): see :mod:`gcs.deconflict.margins`.
    """

    t0_s: np.ndarray
    t1_s: np.ndarray
    p0_m: np.ndarray
    v_m_s: np.ndarray
    lo_m: np.ndarray
    hi_m: np.ndarray
    hold: np.ndarray
    stand: np.ndarray

    def __len__(self) -> int:
        return int(self.t0_s.size)

    @classmethod
    def concat(cls, parts: Sequence[Pieces]) -> Pieces:
        """The pieces of ``parts`` one after the other."""
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in PIECE_FIELDS))

    def take(self, sel: np.ndarray) -> Pieces:
        """The pieces ``sel`` picks (a mask or indices)."""
        return Pieces(*(getattr(self, f)[sel] for f in PIECE_FIELDS))


#: The names of :class:`Pieces`' arrays, in order.
PIECE_FIELDS = tuple(f.name for f in fields(Pieces))


def pieces_of(tr: Trajectory, *, piece_m: float = PIECE_M, hold_s: float = HOLD_S) -> Pieces:
    """The pieces of ``tr``: its segments cut to at most ``piece_m`` metres, plus the two holds."""
    t, p = tr.t_s, tr.enu_m
    if len(tr) > 1:
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        cuts = np.maximum(np.ceil(seg / piece_m).astype(np.int64), 1)
        k = np.repeat(np.arange(seg.size), cuts)
        frac = ranks(cuts) / cuts[k]
        dt = t[1:] - t[:-1]
        ta = t[k] + frac * dt[k]
        tb = np.where(frac + 1.0 / cuts[k] >= 1.0 - 1e-12, t[k + 1], ta + dt[k] / cuts[k])
        v = (p[1:] - p[:-1]) / dt[:, None]
        pa = p[k] + v[k] * (ta - t[k])[:, None]
        pb = p[k] + v[k] * (tb - t[k])[:, None]
        vel = v[k]
    else:
        ta = tb = np.zeros(0)
        pa = pb = vel = np.zeros((0, 3))
    t0 = np.concatenate([[t[0] - hold_s], ta, [t[-1]]])
    t1 = np.concatenate([[t[0]], tb, [t[-1] + hold_s]])
    p0 = np.concatenate([p[:1], pa, p[-1:]])
    p1 = np.concatenate([p[:1], pb, p[-1:]])
    v = np.concatenate([np.zeros((1, 3)), vel, np.zeros((1, 3))])
    hold = np.zeros(t0.size, dtype=bool)
    hold[[0, -1]] = True
    t_dep, t_arr = standing_s(t, p)
    return Pieces(t0, t1, p0, v, np.minimum(p0, p1), np.maximum(p0, p1), hold,
                  stand_end(t_dep, t_arr, t0, t1))


def _lines(dur_b, dur_a, wz, cz, v_m):
    """The six linear constraints ``n . x <= c`` of every pair: the rectangle and the V strip."""
    K = dur_b.size
    n = np.zeros((K, 6, 2))
    c = np.zeros((K, 6))
    n[:, 0, 0], c[:, 0] = -1.0, 0.0
    n[:, 1, 0], c[:, 1] = 1.0, dur_b
    n[:, 2, 1], c[:, 2] = -1.0, 0.0
    n[:, 3, 1], c[:, 3] = 1.0, dur_a
    n[:, 4], c[:, 4] = wz, v_m - cz
    n[:, 5], c[:, 5] = -wz, v_m + cz
    return n, c


_I, _J = np.triu_indices(6, k=1)


def _apply(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``M[k] @ x[k, p]`` for 2 x 2 matrices ``M`` (K, 2, 2) and points ``x`` (K, P, 2)."""
    x0, x1 = x[..., 0], x[..., 1]
    return np.stack([M[:, None, 0, 0] * x0 + M[:, None, 0, 1] * x1,
                     M[:, None, 1, 0] * x0 + M[:, None, 1, 1] * x1], axis=-1)


def _candidates(n, c, M, ch, h_m):
    """Points (K, 29, 2) where the extremes of ``tau - sigma`` may lie; NaN where none."""
    K = n.shape[0]
    # vertices: every two lines
    ni, nj = n[:, _I], n[:, _J]
    det = ni[..., 0] * nj[..., 1] - ni[..., 1] * nj[..., 0]
    ci, cj = c[:, _I], c[:, _J]
    with np.errstate(divide="ignore", invalid="ignore"):
        vx = (ci * nj[..., 1] - cj * ni[..., 1]) / det
        vy = (ni[..., 0] * cj - nj[..., 0] * ci) / det
    bad = np.abs(det) < 1e-12
    vert = np.stack([np.where(bad, np.nan, vx), np.where(bad, np.nan, vy)], axis=-1)
    # each line against the ellipse |ch + M x| = H
    nn = n[..., 0] ** 2 + n[..., 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = n * (c / nn)[..., None]
    e = np.stack([-n[..., 1], n[..., 0]], axis=-1)
    me = _apply(M, e)
    y0 = ch[:, None, :] + _apply(M, x0)
    qa = me[..., 0] ** 2 + me[..., 1] ** 2
    qb = y0[..., 0] * me[..., 0] + y0[..., 1] * me[..., 1]
    qc = y0[..., 0] ** 2 + y0[..., 1] ** 2 - (h_m * h_m)[:, None]
    disc = qb * qb - qa * qc
    ok = (nn > 1e-18) & (qa > 1e-18) & (disc >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.where(ok, disc, 0.0))
        s = np.stack([(-qb - root) / qa, (-qb + root) / qa], axis=-1)  # (K, 6, 2)
    s = np.where(ok[..., None], s, np.nan)
    cross = (x0[:, :, None, :] + s[..., None] * e[:, :, None, :]).reshape(K, 12, 2)
    # tangent points of the ellipse with the level lines of tau - sigma
    detm = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    scale = (M ** 2).sum(axis=(1, 2))
    reg = np.abs(detm) > 1e-9 * np.maximum(scale, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.stack([np.stack([M[:, 1, 1], -M[:, 0, 1]], -1),
                        np.stack([-M[:, 1, 0], M[:, 0, 0]], -1)], 1) / detm[:, None, None]
        hvec = inv[:, 0, :] - inv[:, 1, :]  # M^-T g for g = (1, -1)
        lam = h_m / np.hypot(hvec[:, 0], hvec[:, 1])
        rhs = np.stack([lam[:, None] * hvec - ch, -lam[:, None] * hvec - ch], axis=1)
        tang = _apply(inv, rhs)
    tang = np.where(reg[:, None, None], tang, np.nan)
    return np.concatenate([vert, cross, tang], axis=1)


def pair_intervals(a: Pieces, ia: np.ndarray, b: Pieces, ib: np.ndarray, h_m,
                   v_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shifts of piece ``a[ia]`` (the moving track) that bring it inside the cylinder of
    ``b[ib]``, per pair: ``(lo_s, hi_s, hit)``.

    The moving track flown ``d`` seconds late conflicts with the fixed one on these pieces
    exactly for ``d`` in the open interval ``(lo_s, hi_s)`` where ``hit``; the closed interval
    returned may be a hair wider (feasibility tolerance), never narrower.

    Parameters
    ----------
    a, b : Pieces
        Moving and fixed pieces.
    ia, ib : numpy.ndarray (K,) of int
        The pairs.
    h_m : float or numpy.ndarray (K,)
        Cylinder radius, metres: one for all pairs or one per pair (per-pair margins).
    v_m : float
        Cylinder half-height, metres.
    """
    ia = np.asarray(ia, dtype=np.int64)
    ib = np.asarray(ib, dtype=np.int64)
    K = ia.size
    if K == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)
    h_m = np.broadcast_to(np.asarray(h_m, dtype=float), (K,))
    dur_a = a.t1_s[ia] - a.t0_s[ia]
    dur_b = b.t1_s[ib] - b.t0_s[ib]
    va, vb = a.v_m_s[ia], b.v_m_s[ib]
    cpos = b.p0_m[ib] - a.p0_m[ia]
    ch, cz = cpos[:, :2], cpos[:, 2]
    M = np.stack([vb[:, :2], -va[:, :2]], axis=2)  # r_h = ch + M (tau, sigma)
    wz = np.stack([vb[:, 2], -va[:, 2]], axis=1)   # r_z = cz + wz . (tau, sigma)
    n, c = _lines(dur_b, dur_a, wz, cz, v_m)
    pts = _candidates(n, c, M, ch, h_m)  # (K, P, 2)
    # feasibility, with a tolerance scaled to the sizes involved (wide, never narrow)
    px, py = pts[..., 0][:, :, None], pts[..., 1][:, :, None]
    nx, ny = n[..., 0][:, None, :], n[..., 1][:, None, :]
    lin = nx * px + ny * py - c[:, None, :]
    mag = np.abs(c)[:, None, :] + np.abs(nx * px) + np.abs(ny * py) + 1.0
    feas = (lin <= _TOL * mag).all(axis=2)
    y = ch[:, None, :] + _apply(M, pts)
    yy = y[..., 0] ** 2 + y[..., 1] ** 2
    ymag = ((np.abs(ch)[:, None, :] + _apply(np.abs(M), np.abs(pts))) ** 2).sum(axis=2)
    hh = (h_m * h_m)[:, None]
    feas &= yy - hh <= _TOL * (ymag + hh + 1.0)
    feas &= np.isfinite(pts).all(axis=2)
    delta = pts[..., 0] - pts[..., 1]
    base = b.t0_s[ib] - a.t0_s[ia]
    lo = base + np.where(feas, delta, np.inf).min(axis=1)
    hi = base + np.where(feas, delta, -np.inf).max(axis=1)
    # the tolerance in time: a little slack on each end
    slack = _TOL * (np.abs(base) + dur_a + dur_b + 1.0)
    return lo - slack, hi + slack, feas.any(axis=1)


def merge(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The union of closed intervals ``[lo, hi]`` as sorted, disjoint intervals."""
    if lo.size == 0:
        return lo, hi
    order = np.argsort(lo, kind="stable")
    lo, hi = lo[order], hi[order]
    reach = np.maximum.accumulate(hi)
    new = np.concatenate([[True], lo[1:] > reach[:-1]])
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], lo.size) - 1
    return lo[starts], reach[ends]


def first_free(lo: np.ndarray, hi: np.ndarray, grow_s: float, step_s: float, limit_s: float,
               *, start_s: float = 0.0) -> float | None:
    """Smallest ``d = k step_s`` in ``[start_s, limit_s]`` with ``[d - grow_s, d + grow_s]``
    outside every closed interval ``[lo, hi]``; None when there is none."""
    mlo, mhi = merge(lo - grow_s, hi + grow_s)
    first = step_s * math.ceil(start_s / step_s - 1e-9)
    if mlo.size == 0:
        return first if first <= limit_s + 1e-9 else None
    # candidates: the first grid point, and the first grid point after each merged block
    cand = np.concatenate([[first], step_s * np.floor(mhi / step_s + 1.0)])
    cand = cand[(cand >= first) & (cand <= limit_s + 1e-9)]
    if cand.size == 0:
        return None
    cand = np.unique(cand)
    # a candidate is free when no block contains it (blocks are disjoint and sorted)
    k = np.searchsorted(mlo, cand, side="right") - 1
    inside = (k >= 0) & (cand <= mhi[np.maximum(k, 0)])
    free = cand[~inside]
    return float(free[0]) if free.size else None


def touches(lo: np.ndarray, hi: np.ndarray, d_lo_s: float, d_hi_s: float) -> np.ndarray:
    """Mask of closed intervals ``[lo, hi]`` that meet ``[d_lo_s, d_hi_s]``."""
    return (lo <= d_hi_s) & (hi >= d_lo_s)


def nearest_inside(lo: np.ndarray, hi: np.ndarray, d_lo_s: float, d_hi_s: float) -> float:
    """A shift inside the union of the intervals and ``[d_lo_s, d_hi_s]``, as near 0 as can be
    while staying off the intervals' ends (where the conflict vanishes)."""
    a = np.maximum(lo, d_lo_s)
    b = np.minimum(hi, d_hi_s)
    ok = a <= b
    a, b = a[ok], b[ok]
    at = np.clip(0.0, a, b)
    # one hundredth of the way in from the end, for a shift strictly inside
    inward = np.where(at <= a, a + 0.01 * (b - a), np.where(at >= b, b - 0.01 * (b - a), at))
    k = int(np.argmin(np.abs(inward)))
    return float(inward[k]) if math.isfinite(float(inward[k])) else 0.0
