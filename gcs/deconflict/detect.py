"""Exact conflict detection between piecewise-linear 4D trajectories, over continuous time.

Two vehicles are in conflict while their horizontal separation is below ``separation_h_m`` *and*
their vertical separation below ``separation_v_m`` (a vertical cylinder around each). Each vehicle
holds its first point before it starts and its last point after it ends (on the ground, usually).

How it scales (instead of all pairs x all segments):

1. **Time sweep / broad phase.** The common time span is cut into slabs. For every vehicle and
   slab an axis-aligned box holds its motion in that slab (positions at the slab edges and at its
   breakpoints inside it: piecewise-linear motion stays in their hull). The boxes, grown by the
   protected size, go through one vectorised sort-and-sweep over all slabs at once (keyed by slab,
   then east); only pairs whose boxes overlap in some slab are candidates.
2. **Narrow phase.** For each candidate pair the breakpoints of both vehicles are merged; on every
   interval between merged breakpoints the relative motion is linear, so
   :func:`~gcs.deconflict.geometry.cylinder_window` and
   :func:`~gcs.deconflict.geometry.closest_approach` give the exact conflict window and the
   minimum horizontal, vertical and 3D distances in closed form, for all intervals of all
   candidate pairs in one numpy call each.

Pure numpy, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.core.arrays import ranks
from gcs.core.limits import DEFAULT_SEPARATION
from gcs.core.trajectory import Trajectory
from gcs.deconflict.geometry import closest_approach, cylinder_window
from gcs.errors import PlanError

#: Conflict windows of one pair closer than this (s) are one window (they touch at a breakpoint).
_JOIN_S = 1e-9


@dataclass(frozen=True)
class ConflictWindow:
    """One continuous time window in which a pair violates the protected cylinder.

    Attributes
    ----------
    start_s, end_s : float
        Window, seconds on the plan's clock, within the span of all tracks checked together
        (before and after it nothing moves: a window touching an end goes on beyond it).
    min_distance_m : float
        Smallest 3D distance inside the window, metres, reached at ``t_min_s``.
    t_min_s : float
        Seconds.
    min_horizontal_m : float
        Smallest horizontal distance inside the window, metres.
    """

    start_s: float
    end_s: float
    min_distance_m: float
    t_min_s: float
    min_horizontal_m: float

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class PairSeparation:
    """Exact minimum separations of vehicles ``i < j`` over all time, and their conflict windows.

    Distances in metres, times in seconds on the plan's clock.
    """

    i: int
    j: int
    min_horizontal_m: float
    t_min_horizontal_s: float
    min_vertical_m: float
    t_min_vertical_s: float
    min_distance_m: float
    t_min_distance_s: float
    windows: tuple[ConflictWindow, ...]

    @property
    def in_conflict(self) -> bool:
        return bool(self.windows)

    @property
    def conflict_duration_s(self) -> float:
        return float(sum(w.duration_s for w in self.windows))


@dataclass(frozen=True)
class Detection:
    """Result of :func:`detect`.

    Attributes
    ----------
    names : tuple of str
        Vehicle names, in input order (indices ``i``, ``j`` refer to it).
    separation_h_m, separation_v_m : float
        Protected cylinder: horizontal radius and half-height, metres.
    near_m : float
        Pairs are listed in ``pairs`` when they conflict or come closer than this (3D, m); every
        pair left out stays at least ``near_m`` apart at all times. ``inf``: all pairs listed.
    pairs : tuple of PairSeparation
        Sorted by ``(i, j)``; always includes every pair in conflict.
    candidate_pairs : int
        Pairs the broad phase passed on to the slab-wise narrow phase (all pairs for
        ``near_m = inf``).
    span_s : (float, float)
        First and last time of all tracks, seconds: a window that starts at the first is a
        conflict on the ground before departure (pads closer than H), one that ends at the last
        goes on after everyone has landed.
    """

    names: tuple[str, ...]
    separation_h_m: float
    separation_v_m: float
    near_m: float
    pairs: tuple[PairSeparation, ...]
    candidate_pairs: int
    span_s: tuple[float, float] = (math.nan, math.nan)

    @property
    def conflicts(self) -> tuple[PairSeparation, ...]:
        """The pairs that have at least one conflict window."""
        return tuple(p for p in self.pairs if p.windows)

    @property
    def conflict_free(self) -> bool:
        return not any(p.windows for p in self.pairs)

    def pair(self, i: int, j: int) -> PairSeparation | None:
        """The entry for vehicles ``i`` and ``j`` (either order), or None when not listed."""
        a, b = min(i, j), max(i, j)
        for p in self.pairs:
            if p.i == a and p.j == b:
                return p
        return None


# ---- packed tracks -----------------------------------------------------------------------------


class Packed:
    """All tracks' breakpoints in flat arrays, for vectorised evaluation across tracks."""

    def __init__(self, tracks: Sequence[Trajectory]):
        self.n = np.array([len(tr) for tr in tracks], dtype=np.int64)
        self.off = np.concatenate([[0], np.cumsum(self.n)[:-1]]).astype(np.int64)
        self.t = np.concatenate([tr.t_s for tr in tracks])
        self.p = np.concatenate([tr.enu_m for tr in tracks], axis=0)
        self.t0 = float(self.t.min())
        self.t1 = float(self.t.max())
        # Each track's times in its own band of a single sorted key axis: one searchsorted
        # serves queries on every track.
        self.band = (self.t1 - self.t0) + 1.0
        self.key = (self.t - self.t0) + np.repeat(np.arange(len(tracks)), self.n) * self.band

    def position(self, k: np.ndarray, t_s: np.ndarray) -> np.ndarray:
        """Positions (M, 3) of tracks ``k`` (M,) at times ``t_s`` (M,), holding the ends."""
        k = np.asarray(k, dtype=np.int64)
        t = np.asarray(t_s, dtype=float)
        first = self.off[k]
        last = first + self.n[k] - 1
        tq = np.clip(t, self.t[first], self.t[last])
        idx = np.searchsorted(self.key, (tq - self.t0) + k * self.band, side="right") - 1
        idx = np.clip(idx, first, np.maximum(last - 1, first))
        nxt = np.minimum(idx + 1, last)
        ta, tb = self.t[idx], self.t[nxt]
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(tb > ta, (tq - ta) / (tb - ta), 0.0)
        f = np.clip(f, 0.0, 1.0)
        return self.p[idx] + (self.p[nxt] - self.p[idx]) * f[:, None]


# ---- broad phase -------------------------------------------------------------------------------


#: Aim for slabs about this long (s) ...
_SLAB_S = 10.0
#: ... but no more slabs than this in all (tracks x slabs boxes).
_MAX_BOXES = 2_000_000


def _slab_edges(packed: Packed, count: int) -> np.ndarray:
    span = packed.t1 - packed.t0
    if span <= 0:
        return np.array([packed.t0, packed.t0 + 1.0])
    # Short slabs keep boxes tight (a vehicle moves ~100 m in 10 s); the cap bounds the work.
    slabs = int(np.clip(math.ceil(span / _SLAB_S), 1, max(1, _MAX_BOXES // max(count, 1))))
    return np.linspace(packed.t0, packed.t1, slabs + 1)


def _boxes(packed: Packed, count: int, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per track and slab boxes: ``lo``, ``hi`` of shape (count, S, 3)."""
    s = edges.size - 1
    kk = np.repeat(np.arange(count), s + 1)
    tt = np.tile(edges, count)
    at_edges = packed.position(kk, tt).reshape(count, s + 1, 3)
    lo = np.minimum(at_edges[:, :-1], at_edges[:, 1:])
    hi = np.maximum(at_edges[:, :-1], at_edges[:, 1:])
    # breakpoints inside a slab widen its box
    k_of = np.repeat(np.arange(count), packed.n)
    slab_of = np.clip(np.searchsorted(edges, packed.t, side="right") - 1, 0, s - 1)
    flat = k_of * s + slab_of
    lo = lo.reshape(-1, 3)
    hi = hi.reshape(-1, 3)
    for axis in range(3):
        np.minimum.at(lo[:, axis], flat, packed.p[:, axis])
        np.maximum.at(hi[:, axis], flat, packed.p[:, axis])
    return lo.reshape(count, s, 3), hi.reshape(count, s, 3)


def _broad_phase(packed: Packed, count: int, edges: np.ndarray, grow_m: np.ndarray):
    """Candidate ``(i, j, slab)`` triples, ``i < j``, whose grown boxes overlap in that slab."""
    lo, hi = _boxes(packed, count, edges)
    s = edges.size - 1
    lo = (lo - grow_m / 2).reshape(-1, 3)
    hi = (hi + grow_m / 2).reshape(-1, 3)
    track = np.repeat(np.arange(count), s)
    slab = np.tile(np.arange(s), count)
    # One sweep over all slabs: slab number dominates the key, east position orders within.
    width = float(hi[:, 0].max() - lo[:, 0].min()) + 1.0
    base = lo[:, 0].min()
    klo = (lo[:, 0] - base) + slab * width
    khi = (hi[:, 0] - base) + slab * width
    order = np.argsort(klo, kind="stable")
    klo_s = klo[order]
    stop = np.searchsorted(klo_s, khi[order], side="right")
    start = np.arange(order.size) + 1
    cnt = np.maximum(stop - start, 0)
    a = np.repeat(np.arange(order.size), cnt)
    # b runs over start[a] .. stop[a]-1
    b = ranks(cnt) + np.repeat(start, cnt)
    ia, ib = order[a], order[b]
    ok = (lo[ia, 1] <= hi[ib, 1]) & (lo[ib, 1] <= hi[ia, 1])
    ok &= (lo[ia, 2] <= hi[ib, 2]) & (lo[ib, 2] <= hi[ia, 2])
    ta, tb, sl = track[ia[ok]], track[ib[ok]], slab[ia[ok]]
    i, j = np.minimum(ta, tb), np.maximum(ta, tb)
    return i, j, sl


def _all_pairs(count: int) -> np.ndarray:
    i, j = np.triu_indices(count, k=1)
    return np.stack([i, j], axis=1)


# ---- narrow phase ------------------------------------------------------------------------------


def pair_intervals(packed: Packed, ia, ja, first_i, cnt_i, first_j, cnt_j, t_lo, t_hi):
    """Merged breakpoints per group and the linear relative motion on every interval between.

    Group ``g`` looks at tracks ``ia[g]``, ``ja[g]`` between ``t_lo[g]`` and ``t_hi[g]``, using
    the breakpoints ``first_i[g] .. first_i[g] + cnt_i[g]`` of one (global indices into the
    packed arrays) and likewise of the other.

    Returns
    -------
    pid, t, rel : merged breakpoints (group id, time, relative position j - i)
    ipid, ta, tb, dp, dv : per interval (group id, start, end, relative position at start,
        relative velocity)
    """
    groups = ia.size
    cnt = cnt_i + cnt_j
    pid = np.repeat(np.arange(groups), cnt)
    local = ranks(cnt)
    from_i = local < cnt_i[pid]
    src = np.where(from_i, first_i[pid] + local, first_j[pid] + local - cnt_i[pid])
    pid = np.concatenate([pid, np.repeat(np.arange(groups), 2)])
    t = np.concatenate([packed.t[src], np.column_stack([t_lo, t_hi]).ravel()])
    order = np.lexsort((t, pid))
    pid, t = pid[order], t[order]
    keep = np.ones(t.size, dtype=bool)
    keep[1:] = (pid[1:] != pid[:-1]) | (t[1:] > t[:-1])
    pid, t = pid[keep], t[keep]
    rel = packed.position(ja[pid], t) - packed.position(ia[pid], t)
    a = np.flatnonzero(pid[1:] == pid[:-1])
    ta, tb = t[a], t[a + 1]
    dp = rel[a]
    dv = (rel[a + 1] - rel[a]) / (tb - ta)[:, None]
    return pid, t, rel, pid[a], ta, tb, dp, dv


def _group_min(groups: int, gid: np.ndarray, value: np.ndarray, when: np.ndarray):
    """Per group minimum of ``value`` (``gid`` sorted) and the ``when`` at its first minimum."""
    best = np.full(groups, np.inf)
    t_best = np.full(groups, np.nan)
    if value.size == 0:
        return best, t_best
    starts = np.flatnonzero(np.concatenate([[True], gid[1:] != gid[:-1]]))
    mins = np.minimum.reduceat(value, starts)
    g = gid[starts]
    best[g] = mins
    at = np.flatnonzero(value == np.repeat(mins, np.diff(np.append(starts, value.size))))
    first = at[np.concatenate([[True], gid[at][1:] != gid[at][:-1]])]
    t_best[gid[first]] = when[first]
    return best, t_best


def _evaluate(packed: Packed, pairs: np.ndarray, h_m: float, v_m: float):
    """Exact separations and windows of ``pairs`` over the whole span."""
    P = len(pairs)
    ia, ja = pairs[:, 0], pairs[:, 1]
    pid, t, rel, ipid, ta, tb, dp, dv = pair_intervals(
        packed, ia, ja, packed.off[ia], packed.n[ia], packed.off[ja], packed.n[ja],
        np.full(P, packed.t0), np.full(P, packed.t1))
    # minima over the intervals (end points included); pairs without any interval (everything
    # at one instant) use their single breakpoint
    dh, th = closest_approach(dp[:, :2], dv[:, :2], 0.0, tb - ta)
    dz, tz = closest_approach(dp[:, 2:], dv[:, 2:], 0.0, tb - ta)
    d3, t3 = closest_approach(dp, dv, 0.0, tb - ta)
    min_h, t_min_h = _group_min(P, ipid, dh, ta + th)
    min_z, t_min_z = _group_min(P, ipid, dz, ta + tz)
    min_3, t_min_3 = _group_min(P, ipid, d3, ta + t3)
    lone = ~np.isfinite(min_3)
    if lone.any():
        q = np.flatnonzero(lone)
        at = np.searchsorted(pid, q)
        min_h[q] = np.hypot(rel[at, 0], rel[at, 1])
        min_z[q] = np.abs(rel[at, 2])
        min_3[q] = np.linalg.norm(rel[at], axis=1)
        t_min_h[q] = t_min_z[q] = t_min_3[q] = t[at]

    # conflict windows: per interval, then joined where they touch
    t_in, t_out = cylinder_window(dp, dv, h_m, v_m, 0.0, tb - ta)
    hit = t_in < t_out
    wp = ipid[hit]
    w_in = ta[hit] + t_in[hit]
    w_out = ta[hit] + t_out[hit]
    windows: dict[int, list[ConflictWindow]] = {}
    if wp.size:
        wd, wt = closest_approach(dp[hit], dv[hit], t_in[hit], t_out[hit])
        wh, _ = closest_approach(dp[hit][:, :2], dv[hit][:, :2], t_in[hit], t_out[hit])
        wt = ta[hit] + wt
        new = np.ones(wp.size, dtype=bool)
        new[1:] = (wp[1:] != wp[:-1]) | (w_in[1:] > w_out[:-1] + _JOIN_S)
        starts = np.flatnonzero(new)
        ends = np.append(starts[1:], wp.size)
        for s0, s1 in zip(starts, ends, strict=True):
            k = s0 + int(np.argmin(wd[s0:s1]))
            windows.setdefault(int(wp[s0]), []).append(
                ConflictWindow(
                    start_s=float(w_in[s0]),
                    end_s=float(w_out[s1 - 1]),
                    min_distance_m=float(wd[k]),
                    t_min_s=float(wt[k]),
                    min_horizontal_m=float(wh[s0:s1].min()),
                )
            )
    for q in np.flatnonzero(lone):  # type: ignore[assignment]
        if min_h[q] < h_m and min_z[q] < v_m:
            windows[int(q)] = [ConflictWindow(packed.t0, packed.t1, float(min_3[q]),
                                              float(t_min_3[q]), float(min_h[q]))]
    return [
        PairSeparation(
            i=int(pairs[q, 0]), j=int(pairs[q, 1]),
            min_horizontal_m=float(min_h[q]), t_min_horizontal_s=float(t_min_h[q]),
            min_vertical_m=float(min_z[q]), t_min_vertical_s=float(t_min_z[q]),
            min_distance_m=float(min_3[q]), t_min_distance_s=float(t_min_3[q]),
            windows=tuple(windows.get(q, ())),
        )
        for q in range(P)
    ]


def screen(packed: Packed, count: int, h_m: float, v_m: float, near_m: float,
           want: np.ndarray | None) -> tuple[np.ndarray, int]:
    """Pairs that conflict or come within ``near_m``, found slab by slab; and the candidates."""
    edges = _slab_edges(packed, count)
    grow = np.array([max(h_m, near_m), max(h_m, near_m), max(v_m, near_m)])
    # boxes grown by grow/2 each overlap iff the boxes are within grow of each other per axis
    i, j, sl = _broad_phase(packed, count, edges, grow)
    code = (i * count + j) * (edges.size - 1) + sl
    code = np.unique(code)
    if want is not None:
        wcode = np.minimum(want[:, 0], want[:, 1]) * count + np.maximum(want[:, 0], want[:, 1])
        code = code[np.isin(code // (edges.size - 1), wcode)]
    sl = code % (edges.size - 1)
    pair = code // (edges.size - 1)
    i, j = pair // count, pair % count
    candidates = int(np.unique(pair).size)
    if code.size == 0:
        return np.zeros((0, 2), dtype=np.int64), candidates
    # each track's breakpoints strictly inside each candidate slab
    t0, t1 = edges[sl], edges[sl + 1]

    def inside(k):
        a = np.searchsorted(packed.key, (t0 - packed.t0) + k * packed.band, side="right")
        b = np.searchsorted(packed.key, (t1 - packed.t0) + k * packed.band, side="left")
        a = np.clip(a, packed.off[k], packed.off[k] + packed.n[k])
        b = np.clip(b, a, packed.off[k] + packed.n[k])
        return a, b - a

    fi, ci = inside(i)
    fj, cj = inside(j)
    _, _, _, ipid, ta, tb, dp, dv = pair_intervals(packed, i, j, fi, ci, fj, cj, t0, t1)
    t_in, t_out = cylinder_window(dp, dv, h_m, v_m, 0.0, tb - ta)
    hit = ipid[t_in < t_out]
    if np.isfinite(near_m) and near_m > 0:
        d3, _ = closest_approach(dp, dv, 0.0, tb - ta)
        hit = np.concatenate([hit, ipid[d3 < near_m]])
    found = np.unique(pair[np.unique(hit)])
    return np.stack([found // count, found % count], axis=1), candidates


def checked_tracks(tracks: Sequence[Trajectory]) -> list[Trajectory]:
    """The tracks as a list; :class:`PlanError` unless they share one origin."""
    tracks = list(tracks)
    if not tracks:
        return tracks
    origin = tracks[0].origin
    if any(tr.origin != origin for tr in tracks):
        raise PlanError(
            "tracks are in different ENU frames: put them in one (gcs.core.common_origin) first"
        )
    return tracks


def detect(
    tracks: Sequence[Trajectory],
    *,
    separation_h_m: float = DEFAULT_SEPARATION.h_m,
    separation_v_m: float = DEFAULT_SEPARATION.v_m,
    near_m: float = math.inf,
    pairs: np.ndarray | None = None,
) -> Detection:
    """Exact conflict check of every pair of ``tracks`` over continuous time.

    Parameters
    ----------
    tracks : sequence of Trajectory
        All in one ENU frame (same origin), times on one clock (seconds).
    separation_h_m : float
        Horizontal radius of the protected cylinder, metres.
    separation_v_m : float
        Half-height of the protected cylinder, metres.
    near_m : float
        Besides the conflicts, list the exact minimum distances of every pair that comes
        within this 3D distance (metres). ``inf`` (default) lists all pairs; for large fleets a
        finite value (e.g. ``2 * separation_h_m``) keeps the work proportional to the encounters.
    pairs : array (P, 2) of int, optional
        Only look at these pairs (``i != j``); the broad phase still prunes them.

    Returns
    -------
    Detection
    """
    tracks = checked_tracks(tracks)
    names = tuple(tr.name for tr in tracks)
    h_m, v_m = float(separation_h_m), float(separation_v_m)
    if not h_m > 0 or not v_m > 0:
        raise PlanError("separation_h_m and separation_v_m must be positive")
    count = len(tracks)
    empty = Detection(names, h_m, v_m, float(near_m), (), 0)
    if count < 2:
        return empty
    packed = Packed(tracks)
    span = (packed.t0, packed.t1)
    want = None if pairs is None else np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if math.isinf(near_m):
        cand = _all_pairs(count)
        if want is not None:
            wcode = np.minimum(want[:, 0], want[:, 1]) * count + np.maximum(want[:, 0],
                                                                            want[:, 1])
            cand = cand[np.isin(cand[:, 0] * count + cand[:, 1], wcode)]
        screened = len(cand)
    else:
        cand, screened = screen(packed, count, h_m, v_m, float(near_m), want)
    if len(cand) == 0:
        return Detection(names, h_m, v_m, float(near_m), (), screened, span)
    result = _evaluate(packed, cand, h_m, v_m)
    return Detection(names, h_m, v_m, float(near_m), tuple(result), screened, span)
