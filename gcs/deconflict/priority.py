"""Prioritised planning for dense traffic: each vehicle against the fixed plans of those before it.

Vehicles are planned one at a time in priority order. Each one is checked against the fixed 4D
trajectories (as flown: retimed with their profiles) of every vehicle already planned, against
the cylinder grown by the margins and for every relative time offset within the timing
tolerance (``tolerance.py``'s offset grid, with the grid's gaps covered by growing the cylinder
by the vehicle's top speed times half a step, so a pass here is a pass of the final check).
If it conflicts, candidate manoeuvres are built, retimed and scored by the time they add at the
end of the flight plus the distance they add (at cruise speed); the cheapest one that is clear
wins:

- ``paper``: the paper's pairwise CPA avoidance (``planner.plan`` on the pair), tried first when
  the conflict is a two-vehicle encounter;
- ``layer``: the airborne part of the flight moved up or down by whole altitude layers
  (``V + margin_v`` plus a buffer each);
- ``lateral``: the conflict window displaced sideways by ``H + margin_h`` plus a buffer;
- ``speed``: the flight slowed down by a factor after departure;
- ``hover``: a hold at the last waypoint before the conflict;
- ``delay``: a later departure, searched over all delays on the grid up to ``max_delay_s`` in one
  sweep of offsets (a delay ``d`` is clear when every offset in ``[d - T, d + T]`` is); alone
  and combined with the first layers.

A departure delay is always possible, so when pads and landing spots are apart the planner ends
with every vehicle clear of all the ones before it: a verified plan. Pads closer than ``H`` (or
landing spots) are refused up front (:func:`unresolvable`), since no manoeuvre separates them.

Everything is vectorised in numpy: one conflict query is a single exact check of all offsets
against the fixed trajectories that a space bounding box cannot rule out.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.core.limits import DEFAULT_SEPARATION, TAKEOFF_ALT_M
from gcs.core.profile import VehicleProfile
from gcs.core.trajectory import Trajectory
from gcs.deconflict.detect import _intervals, _Packed
from gcs.deconflict.geometry import closest_approach, cylinder_window
from gcs.deconflict.retime import Retimed, retime
from gcs.deconflict.tolerance import offset_grid, top_speeds
from gcs.errors import InputError

#: Clearance an avoidance aims for beyond the (margin-grown) cylinder, metres.
BUFFER_M = 0.5
#: Offsets inside one conflict query are this far apart (s).
OFFSET_STEP_S = 0.1
#: Delays are searched on this grid (s); coarse queries use it as their offset step.
DELAY_STEP_S = 0.5
COARSE_STEP_S = 0.25
#: A delay found on coarse offsets is looked for again this far below it on the fine grid (s).
REFINE_S = 2.0
#: Delay sweeps look this far (s) in their first exact check, doubling up to SWEEP_CHUNK_S.
SWEEP_FIRST_S = 4.0
SWEEP_CHUNK_S = 32.0


@dataclass(frozen=True)
class Choice:
    """The manoeuvre one vehicle got.

    Attributes
    ----------
    vehicle : int
    kind : str
        ``none`` (was clear), ``paper``, ``layer``, ``lateral``, ``speed``, ``hover``,
        ``delay``, ``layer+delay``, or ``unresolved`` (nothing clear within the limits).
    against : tuple of int
        Vehicles it was in conflict with before (at offset 0 or within the tolerance).
    delay_s, dz_m, lateral_m, speed_factor, hover_s : float
        The manoeuvre's parameters (0 / 1 where unused).
    added_time_s, added_distance_m, cost : float
        What it costs: later landing (s), longer path (m), and the score.
    tried : int
        Candidates checked.
    """

    vehicle: int
    kind: str
    against: tuple[int, ...] = ()
    delay_s: float = 0.0
    dz_m: float = 0.0
    lateral_m: float = 0.0
    speed_factor: float = 1.0
    hover_s: float = 0.0
    added_time_s: float = 0.0
    added_distance_m: float = 0.0
    cost: float = 0.0
    tried: int = 0
    margin_dropped: bool = False

    def to_dict(self, names: Sequence[str]) -> dict:
        return {"kind": self.kind, "avoids": [names[k] for k in self.against],
                "delay_s": round(self.delay_s, 3), "dz_m": round(self.dz_m, 3),
                "lateral_m": round(self.lateral_m, 3), "speed_factor": round(self.speed_factor, 3),
                "hover_s": round(self.hover_s, 3), "added_time_s": round(self.added_time_s, 3),
                "added_distance_m": round(self.added_distance_m, 3),
                "candidates_tried": self.tried, "margin_dropped": self.margin_dropped}


def path_length_m(tr: Trajectory) -> float:
    return float(np.linalg.norm(np.diff(tr.enu_m, axis=0), axis=1).sum()) if len(tr) > 1 else 0.0


def unresolvable(tracks: Sequence[Trajectory], separation_h_m: float,
                 separation_v_m: float) -> list[tuple[int, int, str]]:
    """Pairs no manoeuvre can separate: pads, or landing spots, closer than the cylinder.

    Returns ``(i, j, reason)`` for each, ``reason`` naming the distance.
    """
    out: list[tuple[int, int, str]] = []
    n = len(tracks)
    if n < 2:
        return out
    for which, label in ((0, "pads"), (-1, "landing spots")):
        p = np.array([tr.enu_m[which] for tr in tracks])
        dh = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
        dz = np.abs(p[:, None, 2] - p[None, :, 2])
        bad = (dh < separation_h_m) & (dz < separation_v_m)
        for i, j in zip(*np.nonzero(np.triu(bad, 1)), strict=True):
            out.append((int(i), int(j), f"{label} {dh[i, j]:.1f} m apart, closer than the "
                        f"protected radius H = {separation_h_m:g} m"))
    return out


def refuse_unresolvable(tracks: Sequence[Trajectory], separation_h_m: float,
                        separation_v_m: float) -> None:
    """Raise one :class:`InputError` naming both vehicles of the first unresolvable pair."""
    bad = unresolvable(tracks, separation_h_m, separation_v_m)
    if bad:
        i, j, why = bad[0]
        more = f" (and {len(bad) - 1} more pair(s))" if len(bad) > 1 else ""
        raise InputError(f"vehicles {tracks[i].name} and {tracks[j].name}: {why}; no manoeuvre "
                         f"separates them{more} (plan anyway to plan the rest)")


#: Width of the time slabs of the fixed trajectories' boxes (s).
SLAB_S = 2.0


def _slab_boxes(tr: Trajectory, s0: int, s1: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (lo, hi), shape (s1 - s0, 3), of ``tr`` over slabs ``s0 .. s1 - 1`` of SLAB_S."""
    edges = SLAB_S * np.arange(s0, s1 + 1)
    at = tr.position_at(edges)
    lo = np.minimum(at[:-1], at[1:])
    hi = np.maximum(at[:-1], at[1:])
    k = np.floor(tr.t_s / SLAB_S).astype(np.int64) - s0
    inside = (k >= 0) & (k < s1 - s0)
    for axis in range(3):
        np.minimum.at(lo[:, axis], k[inside], tr.enu_m[inside, axis])
        np.maximum.at(hi[:, axis], k[inside], tr.enu_m[inside, axis])
    return lo, hi


class _Fixed:
    """The trajectories planned so far, with per-slab boxes over one time range for pruning.

    Outside the range a track holds its end points, so the first and last slab stand for all
    time before and after it.
    """

    def __init__(self, grow_h_m: float, grow_v_m: float, t0_s: float, t1_s: float,
                 capacity: int):
        self.tracks: list[Trajectory] = []
        self.index: list[int] = []
        self.s0 = math.floor(t0_s / SLAB_S) - 1
        self.s1 = math.ceil(t1_s / SLAB_S) + 1
        m = self.s1 - self.s0
        self.lo = np.full((capacity, m, 3), np.inf)
        self.hi = np.full((capacity, m, 3), -np.inf)
        # each track's box over the whole range: a cheap first cut before the slab boxes
        self.all_lo = np.full((capacity, 3), np.inf)
        self.all_hi = np.full((capacity, 3), -np.inf)
        self.grow = np.array([grow_h_m, grow_h_m, grow_v_m])

    def add(self, k: int, tr: Trajectory) -> None:
        n = len(self.tracks)
        self.lo[n], self.hi[n] = _slab_boxes(tr, self.s0, self.s1)
        self.all_lo[n], self.all_hi[n] = self.lo[n].min(axis=0), self.hi[n].max(axis=0)
        self.tracks.append(tr)
        self.index.append(k)

    def near(self, tr: Trajectory, o_min_s: float, o_max_s: float):
        """Fixed tracks (positions) that may come within the cylinder of ``tr`` shifted by
        any offset in ``[o_min_s, o_max_s]``, and the time range where they may."""
        n = len(self.tracks)
        if n == 0:
            return (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool),
                    (np.zeros(0), np.zeros(0)))
        # the query over each slab, for every offset: its boxes over the slabs it can be in
        span = o_max_s - o_min_s
        a = max(math.floor((tr.start_s + o_min_s) / SLAB_S) - 1, self.s0)
        b = min(math.ceil((tr.end_s + o_max_s) / SLAB_S) + 1, self.s1)
        lo, hi = _slab_boxes(tr.shifted(o_min_s), a, b)
        if span > 0:  # later offsets: the boxes of the following slabs join in
            k = math.ceil(span / SLAB_S)
            lo2, hi2 = lo.copy(), hi.copy()
            for d in range(1, k + 1):
                lo2[d:] = np.minimum(lo2[d:], lo[:-d] if d < len(lo) else lo2[d:])
                hi2[d:] = np.maximum(hi2[d:], hi[:-d] if d < len(hi) else hi2[d:])
            lo, hi = lo2, hi2
        alo, ahi = self.all_lo[:n], self.all_hi[:n]
        # only tracks whose whole-range box meets the query's can meet it in some slab
        pre = np.flatnonzero(((alo <= hi.max(axis=0) + self.grow)
                              & (ahi >= lo.min(axis=0) - self.grow)).all(axis=1))
        flo = self.lo[pre, a - self.s0:b - self.s0]
        fhi = self.hi[pre, a - self.s0:b - self.s0]
        hit = np.zeros((n, b - a), dtype=bool)
        hit[pre] = ((flo <= hi[None] + self.grow) & (fhi >= lo[None] - self.grow)).all(axis=2)
        ok = hit.any(axis=1)
        # before and after that range the query sits on its first / last point: a fixed track
        # near those is checked over all time
        whole = np.zeros(n, dtype=bool)
        for p, sl in ((tr.enu_m[0], slice(0, a - self.s0)), (tr.enu_m[-1],
                                                             slice(b - self.s0, None))):
            at = np.flatnonzero(((alo <= p + self.grow) & (ahi >= p - self.grow)).all(axis=1))
            flo, fhi = self.lo[at, sl], self.hi[at, sl]
            if flo.shape[1] and at.size:
                whole[at] |= ((flo <= p + self.grow)
                              & (fhi >= p - self.grow)).all(axis=2).any(axis=1)
        sel = np.flatnonzero(ok | whole)
        # per candidate, the slabs where the boxes meet (one slab more either side)
        h = hit[sel]
        first = np.where(h.any(axis=1), np.argmax(h, axis=1), 0)
        last = np.where(h.any(axis=1), h.shape[1] - 1 - np.argmax(h[:, ::-1], axis=1),
                        h.shape[1] - 1)
        t_lo = SLAB_S * (a + first - 1)
        t_hi = SLAB_S * (a + last + 2)
        return sel, whole[sel], (t_lo, t_hi)

    def shifts(self, tr: Trajectory, cand: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """Mask (offsets, candidates): may ``tr`` shifted by that offset come near that fixed
        track while it flies? Slab boxes of ``tr`` on its own clock against the fixed ones
        shifted by whole slabs (a fractional shift touches the two whole ones around it; one
        more either side for safety)."""
        q0 = math.floor(tr.start_s / SLAB_S) - 1
        q1 = math.ceil(tr.end_s / SLAB_S) + 1
        qlo, qhi = _slab_boxes(tr, q0, q1)
        f = offsets / SLAB_S
        m_lo = math.floor(float(f.min())) - 2
        m_hi = math.ceil(float(f.max())) + 2
        # every whole-slab shift at once: (candidates, shifts, slabs) box overlaps
        idx = np.arange(q0, q1)[None, :] + np.arange(m_lo, m_hi + 1)[:, None] - self.s0
        inside = (idx >= 0) & (idx < self.lo.shape[1])
        sl = (cand[:, None, None], np.clip(idx, 0, self.lo.shape[1] - 1)[None])
        flo, fhi = self.lo[sl], self.hi[sl]
        ov = ((flo <= qhi + self.grow) & (fhi >= qlo - self.grow)).all(axis=3) & inside[None]
        near = ov.any(axis=2)
        # a shift that leaves the kept range in part: assume it may (none inside: it cannot)
        part = np.logical_and(inside.any(axis=1), ~inside.all(axis=1))
        near |= part[None, :]
        cs = np.concatenate([np.zeros((cand.size, 1), dtype=np.int64),
                             np.cumsum(near, axis=1)], axis=1)
        a = np.floor(f).astype(np.int64) - 1 - m_lo
        b = np.ceil(f).astype(np.int64) + 1 - m_lo
        return (cs[:, b + 1] - cs[:, a]).T > 0


@dataclass(frozen=True)
class _Raw:
    """Times and points of a shifted copy: what the packed arrays need, without validation."""

    t_s: np.ndarray
    enu_m: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.size)


@dataclass
class _Query:
    """What one conflict query found: per offset a conflict flag, and the first conflict."""

    bad: np.ndarray
    sure: np.ndarray
    partners: tuple[int, ...]
    window: tuple[float, float, float] | None  # start, end, time of closest approach (offset 0)
    partner0: int | None


def _pair_windows(packed: _Packed, whole: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Each pair's time window clipped to the packed span; the whole span where it is asked
    for or where the clipped window is empty (all tracks hold their ends outside the span)."""
    lo = np.clip(t_lo, packed.t0, packed.t1)
    hi = np.clip(t_hi, packed.t0, packed.t1)
    full = whole | (hi <= lo)
    return np.where(full, packed.t0, lo), np.where(full, packed.t1, hi)


def _inside(packed: _Packed, k: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """First index and count of the breakpoints of tracks ``k`` within ``[t_lo, t_hi]``
    (the windows lie inside the packed span, so each search stays in its track's band)."""
    base = k * packed.band - packed.t0
    first = np.searchsorted(packed.key, t_lo + base, side="left")
    stop = np.searchsorted(packed.key, t_hi + base, side="right")
    return first, stop - first


class _Search:
    def __init__(self, fixed: _Fixed, h_m: float, v_m: float, tol_s: float, ignore: set):
        self.fixed = fixed
        self.h, self.v, self.tol = h_m, v_m, tol_s
        self.ignore = ignore
        self.checks = 0

    def query(self, g: int, tr: Trajectory, offsets: np.ndarray, half_s: float) -> _Query:
        """Conflicts of ``tr`` (vehicle ``g``) shifted by each offset with the fixed ones.

        ``bad``: a conflict with the cylinder grown by the top speed times ``half_s`` (so a
        clear offset clears every offset within ``half_s`` of it); ``sure``: a conflict with
        the cylinder itself (that offset is bad for certain).
        """
        self.checks += 1
        cand, whole, (t_lo, t_hi) = self.fixed.near(tr, float(offsets.min()) - half_s,
                                                    float(offsets.max()) + half_s)
        if cand.size and self.ignore:
            keep = np.array([(min(g, self.fixed.index[c]), max(g, self.fixed.index[c]))
                             not in self.ignore for c in cand], dtype=bool)
            cand, whole, t_lo, t_hi = cand[keep], whole[keep], t_lo[keep], t_hi[keep]
        bad = np.zeros(offsets.size, dtype=bool)
        sure = np.zeros(offsets.size, dtype=bool)
        if cand.size == 0:
            return _Query(bad, sure, (), None, None)
        vh, vz = top_speeds([tr])
        gh, gv = vh * half_s, vz * half_s
        k_n = offsets.size
        # every (offset, fixed) pair directly: the copies of one track overlap each other, so
        # a broad phase over them would only find pairs to throw away
        aug = [_Raw(tr.t_s + float(d), tr.enu_m) for d in offsets] + [
            self.fixed.tracks[c] for c in cand]
        packed = _Packed(aug)
        kk, cc = np.meshgrid(np.arange(k_n), np.arange(cand.size), indexing="ij")
        # only the (offset, fixed) pairs whose slab boxes can meet at that offset
        keep_pair = (self.fixed.shifts(tr, cand, offsets) | whole[None, :]).ravel()
        ia, ja, ca = kk.ravel()[keep_pair], k_n + cc.ravel()[keep_pair], cc.ravel()[keep_pair]
        if ia.size == 0:
            return _Query(bad, sure, (), None, None)
        w_lo, w_hi = _pair_windows(packed, whole[ca], t_lo[ca], t_hi[ca])
        # only the breakpoints inside each pair's window (its ends are added as breakpoints):
        # outside it the boxes keep the pair apart
        fi, ci = _inside(packed, ia, w_lo, w_hi)
        fj, cj = _inside(packed, ja, w_lo, w_hi)
        _, _, _, ipid, ta, tb, dp, dv = _intervals(packed, ia, ja, fi, ci, fj, cj, w_lo, w_hi)
        t_in, t_out = cylinder_window(dp, dv, self.h + gh, self.v + gv, 0.0, tb - ta)
        hit = t_in < t_out
        if not hit.any():
            return _Query(bad, sure, (), None, None)
        s_in, s_out = cylinder_window(dp[hit], dv[hit], self.h, self.v, 0.0, (tb - ta)[hit])
        np.logical_or.at(sure, ia[ipid[hit][s_in < s_out]], True)
        hp = ipid[hit]
        starts = ta[hit] + t_in[hit]
        ends = ta[hit] + t_out[hit]
        t3 = closest_approach(dp[hit], dv[hit], t_in[hit], t_out[hit])[1]
        order = np.lexsort((starts, hp))
        first = order[np.concatenate([[True], hp[order][1:] != hp[order][:-1]])]
        partners: set[int] = set()
        window, partner0, nearest = None, None, math.inf
        for q in first:
            i, j = int(ia[hp[q]]), int(ja[hp[q]])
            bad[i] = True
            c = self.fixed.index[int(cand[j - k_n])]
            partners.add(c)
            d = float(offsets[i])
            w_start = float(starts[q])
            if (abs(d), w_start) < (nearest, math.inf if window is None else window[0] + d):
                nearest = abs(d)
                # on tr's own clock
                window = (w_start - d, float(ends[q]) - d, float(ta[hit][q] + t3[q]) - d)
                partner0 = c
        return _Query(bad, sure, tuple(sorted(partners)), window, partner0)

    def clear(self, g: int, tr: Trajectory) -> _Query:
        """Is ``tr`` clear at every offset within the tolerance? Coarse offsets first (a clear
        answer there, or a sure conflict, settles it), the fine grid only when in doubt."""
        coarse = offset_grid(self.tol, COARSE_STEP_S)
        half = 0.5 * float(coarse[1] - coarse[0]) if coarse.size > 1 else 0.0
        q = self.query(g, tr, coarse, half)
        if not q.bad.any() or q.sure.any():
            return q
        fine = offset_grid(self.tol, OFFSET_STEP_S)
        return self.query(g, tr, fine, 0.5 * float(fine[1] - fine[0]) if fine.size > 1 else 0.0)

    def _first_clear(self, g: int, tr: Trajectory, d0: float, d1: float, step: float
                     ) -> float | None:
        """First delay ``d0 + k DELAY_STEP_S`` in ``[d0, d1]`` clear on offsets ``step`` apart."""
        tol = self.tol
        n_tol = math.ceil(2 * tol / step - 1e-9) if tol > 0 else 0
        per = max(1, round(DELAY_STEP_S / step))
        count = math.floor((d1 - d0) / step + 1e-9) + 1
        offs = d0 - tol + step * np.arange(count + n_tol)
        ok = ~self.query(g, tr, offs, step / 2).bad
        run = np.convolve(ok.astype(int), np.ones(n_tol + 1, dtype=int), "valid")
        hits = np.flatnonzero((run == n_tol + 1) & (np.arange(run.size) % per == 0))
        return float(d0 + hits[0] * step) if hits.size else None

    def first_delay(self, g: int, tr: Trajectory, max_delay_s: float) -> float | None:
        """Smallest delay on the DELAY_STEP_S grid (up to ``max_delay_s``) that clears ``tr``.

        A delay ``d`` is clear when every offset in ``[d - T, d + T]`` is. Growing chunks of
        delays are swept on coarse offsets (each clear offset covers half a coarse step: a
        delay found is clear for certain); then the two seconds below it are swept again on
        the fine grid, which may find an earlier one the coarse growth hid.
        """
        start, chunk = 0.0, SWEEP_FIRST_S
        found = None
        while start <= max_delay_s + 1e-9:
            stop = min(start + chunk, max_delay_s)
            chunk = min(2 * chunk, SWEEP_CHUNK_S)
            found = self._first_clear(g, tr, start, stop, COARSE_STEP_S)
            if found is not None or stop >= max_delay_s:
                break
            start = start + DELAY_STEP_S * math.ceil((stop - start) / DELAY_STEP_S + 1e-9)
            if start <= stop:
                start += DELAY_STEP_S
        if found is None or found <= 0:
            return found
        lo = max(0.0, found - REFINE_S)
        better = self._first_clear(g, tr, lo, found - DELAY_STEP_S, OFFSET_STEP_S) \
            if found - DELAY_STEP_S >= lo else None
        return found if better is None else better


def _shift_airborne(wp: Trajectory, dz: float, min_alt_m: float) -> Trajectory | None:
    """Waypoints with every point but the ground runs at both ends moved by ``dz`` metres."""
    p = wp.enu_m.copy()
    first, last = p[0], p[-1]
    n = len(p)
    a = 0
    while a < n and np.allclose(p[a], first):
        a += 1
    b = n - 1
    while b >= 0 and np.allclose(p[b], last):
        b -= 1
    if a > b:
        return None
    seg = p[a:b + 1, 2] + dz
    if dz < 0 and (seg < np.minimum(p[a:b + 1, 2], min_alt_m) - 1e-9).any():
        return None
    p[a:b + 1, 2] = seg
    return wp.replace(enu_m=p)


def _slower(wp: Trajectory, factor: float) -> Trajectory:
    """Waypoints flown ``factor`` times slower after the departure (the pad wait stays)."""
    t = wp.t_s.copy()
    k = 0
    while k + 1 < len(t) and np.allclose(wp.enu_m[k + 1], wp.enu_m[0]):
        k += 1
    t[k:] = t[k] + (t[k:] - t[k]) * factor
    return wp.replace(t_s=t)


def _lateral(wp: Trajectory, flown: Trajectory, window: tuple[float, float, float],
             offset_m: float, ramp_s: float) -> Trajectory | None:
    """Waypoints displaced sideways by ``offset_m`` over the conflict window (with ramps)."""
    from gcs.deconflict.planner import _detour

    t_in, t_out, t_c = window
    v = flown.position_at([t_c + 0.5])[0] - flown.position_at([t_c - 0.5])[0]
    nh = math.hypot(v[0], v[1])
    if nh < 1e-3:
        return None
    side = np.array([v[1], -v[0], 0.0]) / nh * offset_m
    got = _detour(wp, side, t_in, t_out, t_c, ramp_s)
    return None if got is None else got[0]


def _hover_before(wp: Trajectory, t_s: float, hold_s: float) -> Trajectory | None:
    """A hold of ``hold_s`` at the last airborne waypoint before ``t_s``."""
    t = wp.t_s
    z0 = wp.enu_m[0, 2]
    before = np.flatnonzero((t < t_s) & (wp.enu_m[:, 2] > z0 + 1.0))
    if before.size == 0:
        return None
    k = int(before[-1])
    new_t = np.concatenate([t[: k + 1], [t[k] + hold_s], t[k + 1:] + hold_s])
    new_p = np.concatenate([wp.enu_m[: k + 1], wp.enu_m[k: k + 1], wp.enu_m[k + 1:]])
    return wp.replace(t_s=new_t, enu_m=new_p)


@dataclass(frozen=True)
class Prioritised:
    """Result of :func:`plan_prioritised` (before the final verification)."""

    retimed: tuple[Retimed, ...]
    base: tuple[Retimed, ...]
    choices: tuple[Choice, ...]
    order: tuple[int, ...]
    checks: int

    def choices_by_vehicle(self) -> tuple[Choice, ...]:
        return self.choices


def plan_prioritised(
    waypoints: Sequence[Trajectory],
    profiles: Sequence[VehicleProfile],
    *,
    separation_h_m: float,
    separation_v_m: float,
    tolerance_s: float,
    order: Sequence[int],
    method: str = "full",
    max_delay_s: float = 900.0,
    ignore: set | None = None,
    base: Sequence[Retimed] | None = None,
    fallback: tuple[float, float] | None = None,
) -> Prioritised:
    """Plan every vehicle against the fixed trajectories of those before it in ``order``.

    Parameters
    ----------
    waypoints : sequence of Trajectory
        Revised tracks (one ENU frame, one clock), as waypoints with their timing.
    profiles : sequence of VehicleProfile
        One per vehicle.
    separation_h_m, separation_v_m : float
        The cylinder to keep clear of: H and V *plus* the margins, metres.
    tolerance_s : float
        Timing tolerance, seconds.
    order : sequence of int
        Planning order (highest priority first).
    method : str
        ``"full"`` (all manoeuvres) or ``"delay"`` (departure delays only: the baseline).
    max_delay_s : float
        Longest departure delay tried, seconds.
    ignore : set of (int, int), optional
        Pairs (``i < j``) not to deconflict (unresolvable ones planned anyway).
    base : sequence of Retimed, optional
        The retimed inputs, if already computed.
    fallback : (float, float), optional
        The exact cylinder (H, V): a vehicle for which nothing clears the margins is planned
        against it instead (``Choice.margin_dropped``).
    """
    if method not in ("full", "delay"):
        raise ValueError(f"method must be 'full' or 'delay', got {method!r}")
    n = len(waypoints)
    base = list(base) if base is not None else [retime(w, p) for w, p in
                                                zip(waypoints, profiles, strict=True)]
    t_lo = min(r.flown.start_s for r in base) - 10.0
    t_hi = max(r.flown.end_s for r in base) + max_delay_s + 60.0
    fixed = _Fixed(separation_h_m + 1.0, separation_v_m + 1.0, t_lo, t_hi, n)
    search = _Search(fixed, separation_h_m, separation_v_m, tolerance_s, ignore or set())
    searches = [search]
    if fallback is not None:
        searches.append(_Search(fixed, fallback[0], fallback[1], tolerance_s,
                                ignore or set()))
    out: list[Retimed | None] = [None] * n
    choices: list[Choice | None] = [None] * n
    layer_m = separation_v_m + BUFFER_M
    for g in order:
        b = base[g]
        prof = profiles[g]
        v_ref = prof.speed_h_m_s
        end0, len0 = b.flown.end_s, path_length_m(b.flown)
        q0 = search.clear(g, b.flown)
        if not q0.bad.any():
            out[g], choices[g] = b, Choice(g, "none", tried=1)
            fixed.add(g, b.flown)
            continue
        against = q0.partners
        tried = 1
        best: tuple[float, Retimed, Choice] | None = None
        # the margins first; when nothing keeps them, the exact cylinder (a warning says so)
        for srch in searches:
            if srch is not search:
                q0 = srch.clear(g, b.flown)
                tried += 1
                if not q0.bad.any():
                    best = (0.0, b, Choice(g, "none", against, margin_dropped=True))
                    break

            def cost_of(r: Retimed, delay: float = 0.0, e0=end0, l0=len0, vr=v_ref):
                added_t = r.flown.end_s + delay - e0
                added_d = max(path_length_m(r.flown) - l0, 0.0)
                return added_t + added_d / vr, added_t, added_d

            layers: dict[float, Retimed | None] = {}

            def layer(dz: float, wp=b.waypoints, prof=prof, layers=layers) -> Retimed | None:
                if dz not in layers:
                    s = _shift_airborne(wp, dz, float(wp.enu_m[0, 2]) + TAKEOFF_ALT_M)
                    layers[dz] = None if s is None else retime(s, prof)
                return layers[dz]

            if method == "full":
                wp = b.waypoints
                # families of candidates, each in increasing cost: a family's next member is only
                # built (and retimed) once the one before it failed
                fams: list[list[tuple[dict, object]]] = []
                if len(q0.partners) == 1 and q0.window is not None:
                    fams.append([({"kind": "paper"},
                                  lambda g=g, k=q0.partners[0], wp=wp, prof=prof: _paper(
                                      g, k, wp, fixed, prof, separation_h_m, separation_v_m))])
                for sgn in (1, -1):
                    fams.append([({"kind": "layer", "dz_m": sgn * k * layer_m},
                                  lambda dz=sgn * k * layer_m: layer(dz)) for k in (1, 2, 3)])
                if q0.window is not None:
                    w = (q0.window[0] - tolerance_s, q0.window[1] + tolerance_s, q0.window[2])
                    for sgn in (1, -1):
                        off = sgn * (separation_h_m + BUFFER_M + prof.speed_h_m_s * tolerance_s)
                        ramp = max(abs(off) / (0.5 * prof.speed_h_m_s), 2.0)
                        fams.append([({"kind": "lateral", "lateral_m": off},
                                      lambda off=off, ramp=ramp, w=w, wp=wp, prof=prof, f=b.flown:
                                      _retimed(_lateral(wp, f, w, off, ramp), prof))])
                    fams.append([({"kind": "hover", "hover_s": hold},
                                  lambda hold=hold, w=w, wp=wp, prof=prof:
                                  _retimed(_hover_before(wp, w[0], hold), prof))
                                 for hold in (2.0, 4.0, 8.0)])
                fams.append([({"kind": "speed", "speed_factor": f},
                              lambda f=f, wp=wp, prof=prof: retime(_slower(wp, f), prof))
                             for f in (1.25, 1.6)])
                heap: list = []

                def push(fi: int, mi: int, heap=heap, fams=fams, cost_of=cost_of) -> None:
                    while mi < len(fams[fi]):
                        info, build = fams[fi][mi]
                        r = build()
                        if r is not None:
                            heapq.heappush(heap, (cost_of(r)[0], fi, mi, r, info))
                            return
                        mi += 1

                for fi in range(len(fams)):
                    push(fi, 0)
                while heap:
                    cost, fi, mi, r, info = heapq.heappop(heap)
                    if best is not None and cost >= best[0]:
                        break
                    tried += 1
                    if not srch.clear(g, r.flown).bad.any():
                        _, at, ad = cost_of(r)
                        best = (cost, r, Choice(g, against=against, added_time_s=at,
                                                added_distance_m=ad, cost=cost, **info))
                        break
                    push(fi, mi + 1)
            limit = max_delay_s if best is None else min(max_delay_s, best[0] - 1e-6)
            # (no delay on the grid is cheaper than a manoeuvre costing less than one step)
            d = srch.first_delay(g, b.flown, limit) if limit >= DELAY_STEP_S else None
            tried += 1
            if d is not None and (best is None or d < best[0]):
                r = _delayed(b, d)
                best = (d, r, Choice(g, "delay", against, delay_s=d, added_time_s=d, cost=d))
            if method == "full":
                for k in (1, -1, 2, -2):
                    r0 = layer(k * layer_m)
                    if r0 is None:
                        continue
                    c0 = cost_of(r0)[0]
                    if best is not None and c0 >= best[0]:
                        continue
                    limit = max_delay_s if best is None else min(max_delay_s,
                                                                 best[0] - c0 - 1e-6)
                    if limit < DELAY_STEP_S:
                        continue
                    d = srch.first_delay(g, r0.flown, limit)
                    tried += 1
                    if d is not None and (best is None or c0 + d < best[0]):
                        r = _delayed(r0, d)
                        cost, at, ad = cost_of(r0, d)
                        best = (cost, r, Choice(g, "layer+delay", against, delay_s=d,
                                                dz_m=k * layer_m, added_time_s=at,
                                                added_distance_m=ad, cost=cost))
            if best is not None:
                if srch is not search:
                    best = (best[0], best[1], dataclasses.replace(best[2], margin_dropped=True))
                break
        if best is None:
            out[g], choices[g] = b, Choice(g, "unresolved", against, tried=tried)
            fixed.add(g, b.flown)
            continue
        _, r, ch = best
        out[g] = r
        choices[g] = Choice(**{**ch.__dict__, "tried": tried})
        fixed.add(g, r.flown)
    return Prioritised(tuple(r for r in out if r is not None),
                       tuple(base), tuple(c for c in choices if c is not None), tuple(order),
                       search.checks)


def _retimed(wp: Trajectory | None, prof: VehicleProfile) -> Retimed | None:
    return None if wp is None else retime(wp, prof)


def _delayed(r: Retimed, delay_s: float) -> Retimed:
    """The same flight departing ``delay_s`` later (it waits on its first point)."""
    if delay_s <= 0:
        return r
    wp = r.waypoints
    t = np.concatenate([[wp.t_s[0]], wp.t_s + delay_s])
    p = np.concatenate([wp.enu_m[:1], wp.enu_m])
    ft = np.concatenate([[r.flown.t_s[0]], r.flown.t_s + delay_s])
    fp = np.concatenate([r.flown.enu_m[:1], r.flown.enu_m])
    hold = r.hold_s.copy()
    hold[0] += delay_s
    f = r.flight
    arrive = np.concatenate([f.arrive_s[:1], f.arrive_s[1:] + delay_s])
    flight = dataclasses.replace(f, arrive_s=arrive, depart_s=f.depart_s + delay_s, t_s=ft,
                                 enu_m=fp)
    return dataclasses.replace(
        r, waypoints=wp.replace(t_s=t, enu_m=p), flown=r.flown.replace(t_s=ft, enu_m=fp),
        hold_s=hold, flight=flight, stretch_s=r.stretch_s + delay_s)


def _paper(g: int, k: int, wp: Trajectory, fixed: _Fixed, prof: VehicleProfile, h_m: float,
           v_m: float) -> Retimed | None:
    """The paper's pairwise CPA avoidance of ``g`` against the fixed vehicle ``k``, retimed."""
    from gcs.deconflict.planner import plan

    other = fixed.tracks[fixed.index.index(k)]
    if other.name == wp.name:
        other = other.replace(name=other.name + "~")
    res = plan([other, wp], separation_h_m=h_m, separation_v_m=v_m, priority=[0],
               max_speed_h_m_s=prof.speed_h_m_s, max_speed_v_m_s=min(prof.climb_m_s,
                                                                     prof.descent_m_s),
               near_m=0.0, max_sweeps=3)
    if not res.manoeuvres:
        return None
    return retime(res.tracks[1], prof)


def effective_margin_h(tracks: Sequence[Trajectory], separation_h_m: float, separation_v_m: float,
                       margin_h_m: float) -> tuple[float, list[str]]:
    """The horizontal margin the ground allows: pads (or landing spots) closer than
    ``H + margin`` cannot keep it, so it shrinks to what they leave (with a warning)."""
    warnings = []
    margin = margin_h_m
    n = len(tracks)
    for which, label in ((0, "pads"), (-1, "landing spots")):
        if n < 2:
            break
        p = np.array([tr.enu_m[which] for tr in tracks])
        dh = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
        dz = np.abs(p[:, None, 2] - p[None, :, 2])
        near = np.triu((dh < separation_h_m + margin_h_m) & (dh >= separation_h_m)
                       & (dz < separation_v_m), 1)
        for i, j in zip(*np.nonzero(near), strict=True):
            keep = max(float(dh[i, j]) - separation_h_m - 0.01, 0.0)
            if keep < margin:
                margin = keep
            warnings.append(f"{tracks[i].name} and {tracks[j].name}: {label} {dh[i, j]:.2f} m "
                            f"apart leave less than the horizontal margin: margin "
                            f"reduced to {keep:.2f} m")
    return margin, warnings


#: Default margins over the protected cylinder (m), from measured flight errors: see
#: docs/planning.md ("Margins"). Flown without margins, resolutions lost up to 32 % of H = 5 m
#: (1.6 m) and turns inside a 2 m acceptance radius cut corners by up to 0.8 m.
MARGIN_H_M = 2.0
MARGIN_V_M = 1.0
#: Default timing tolerance (s): vehicles may run this much early or late against each other.
TIMING_TOLERANCE_S = 1.0


def plan_dense(
    tracks: Sequence[Trajectory],
    *,
    profiles: VehicleProfile | Sequence[VehicleProfile] | None = None,
    separation_h_m: float = DEFAULT_SEPARATION.h_m,
    separation_v_m: float = DEFAULT_SEPARATION.v_m,
    margin_h_m: float = MARGIN_H_M,
    margin_v_m: float = MARGIN_V_M,
    timing_tolerance_s: float = TIMING_TOLERANCE_S,
    priority: Sequence[str | int] | None = None,
    method: str = "full",
    plan_anyway: bool = False,
    max_delay_s: float = 900.0,
    near_m: float | None = None,
):
    """Plan ``tracks`` so that vehicles with their profiles can really fly them, with margins.

    1. Retime every track with its profile (``retime.py``): that is what it really flies.
    2. Refuse pairs no manoeuvre can separate (pads or landing spots closer than H), unless
       ``plan_anyway`` (they are then left as they are and stay in the verdict).
    3. Prioritised planning (:func:`plan_prioritised`) against H + margin and V + margin for
       every relative offset within ±``timing_tolerance_s``.
    4. Verify: the exact check (:func:`detect`) and the tolerant one (``tolerance.py``) against
       the exact cylinder decide ``conflict_free``; the tolerant one against the margins is
       reported too.

    Parameters
    ----------
    tracks : sequence of Trajectory
        Revised tracks, one ENU frame and clock; the first point of each is its pad.
    profiles : VehicleProfile or sequence of VehicleProfile, optional
        One for all or one per vehicle (default: PX4 multicopter).
    separation_h_m, separation_v_m : float
        Protected cylinder, metres.
    margin_h_m, margin_v_m : float
        Margins the planner keeps on top of it, metres.
    timing_tolerance_s : float
        Relative timing error the plan must survive, seconds.
    priority : sequence of str or int, optional
        Highest first; default input order.
    method : str
        ``"full"`` or ``"delay"`` (departure delays only, the baseline).
    plan_anyway : bool
        Plan even when some pairs cannot be separated.
    max_delay_s : float
        Longest departure delay, seconds.

    Returns
    -------
    gcs.deconflict.planner.PlanResult
        With ``waypoints``, ``retimed``, ``choices``, ``tolerant`` and ``margin_check``.
    """
    from gcs.core.profile import PX4
    from gcs.deconflict.detect import detect
    from gcs.deconflict.planner import Manoeuvre, PlanResult, _ranks
    from gcs.deconflict.tolerance import check_tolerant
    from gcs.errors import PlanError

    tracks = list(tracks)
    names = [tr.name for tr in tracks]
    if len(set(names)) != len(names):
        raise InputError(f"vehicle names must be unique, got {', '.join(names)}")
    n = len(tracks)
    if profiles is None:
        profs = [PX4] * n
    elif isinstance(profiles, VehicleProfile):
        profs = [profiles] * n
    else:
        profs = list(profiles)
        if len(profs) != n:
            raise PlanError(f"{len(profs)} profiles for {n} vehicles")
    for what, value in (("separation_h_m", separation_h_m), ("separation_v_m", separation_v_m)):
        if not value > 0:
            raise PlanError(f"{what} must be positive, got {value!r}")
    for what, value in (("margin_h_m", margin_h_m), ("margin_v_m", margin_v_m),
                        ("timing_tolerance_s", timing_tolerance_s)):
        if not (math.isfinite(value) and value >= 0):
            raise PlanError(f"{what} must be a finite number >= 0, got {value!r}")
    rank = _ranks(names, priority)
    order = sorted(range(n), key=lambda k: rank[k])
    h, v = float(separation_h_m), float(separation_v_m)
    bad = unresolvable(tracks, h, v)
    warnings: list[str] = []
    if bad and not plan_anyway:
        refuse_unresolvable(tracks, h, v)
    ignore = {(min(i, j), max(i, j)) for i, j, _ in bad}
    for i, j, why in bad:
        warnings.append(f"{names[i]} and {names[j]}: {why}: planned anyway, they stay in "
                        "conflict")
    mh, more = effective_margin_h(tracks, h, v, margin_h_m)
    warnings.extend(more)
    base = [retime(tr, p) for tr, p in zip(tracks, profs, strict=True)]
    for r in base:
        if r.stretch_s > 0.5:
            warnings.append(f"{r.flown.name}: the profile ({r.profile.source}) cannot fly "
                            f"{r.legs_retimed} leg(s) as recorded: the flight takes "
                            f"{r.stretch_s:.1f} s longer")
    res = plan_prioritised(tracks, profs, separation_h_m=h + mh, separation_v_m=v + margin_v_m,
                           tolerance_s=float(timing_tolerance_s), order=order, method=method,
                           max_delay_s=max_delay_s, ignore=ignore, base=base, fallback=(h, v))
    for c in res.choices:
        if c.margin_dropped:
            warnings.append(f"{names[c.vehicle]}: no manoeuvre keeps the margins against "
                            f"{', '.join(names[k] for k in c.against)}: planned against the "
                            "protected cylinder itself")
    flown0 = [r.flown for r in base]
    flown = [r.flown for r in res.retimed]
    if near_m is None:
        near_m = math.inf if n <= 100 else 10.0 * h
    before = detect(flown0, separation_h_m=h, separation_v_m=v, near_m=near_m)
    after = detect(flown, separation_h_m=h, separation_v_m=v, near_m=near_m)
    tol = float(timing_tolerance_s)
    tolerant = check_tolerant(flown, separation_h_m=h, separation_v_m=v, tolerance_s=tol)
    margins = check_tolerant(flown, separation_h_m=h + mh, separation_v_m=v + margin_v_m,
                             tolerance_s=tol)
    manoeuvres = []
    for c in res.choices:
        against = c.against[0] if c.against else -1
        if c.delay_s > 0:
            t0 = base[c.vehicle].flown.start_s
            manoeuvres.append(Manoeuvre(c.vehicle, against, "delay", "priority", t0, t0, 0.0,
                                        (t0, t0 + c.delay_s), (0.0, 0.0, 0.0), c.delay_s))
        if c.kind in ("layer", "lateral", "layer+delay"):
            r = res.retimed[c.vehicle]
            manoeuvres.append(Manoeuvre(c.vehicle, against, "detour", "priority",
                                        r.flown.start_s, r.flown.start_s, 0.0,
                                        (r.flown.start_s, r.flown.end_s),
                                        (0.0, 0.0, c.dz_m) if c.dz_m else (c.lateral_m, 0.0, 0.0),
                                        0.0))
    params = {
        "planner": "prioritised" if method == "full" else "prioritised, delays only",
        "separation_h_m": h, "separation_v_m": v, "margin_h_m": float(mh),
        "margin_h_m_asked": float(margin_h_m), "margin_v_m": float(margin_v_m),
        "timing_tolerance_s": tol, "max_delay_s": float(max_delay_s),
        "priority": [names[k] for k in order], "plan_anyway": bool(plan_anyway),
        "max_speed_h_m_s": [p.speed_h_m_s for p in profs],
        "max_speed_v_m_s": [max(p.climb_m_s, p.descent_m_s) for p in profs],
        "conflict_checks": res.checks,
    }
    return PlanResult(
        original=tuple(flown0), tracks=tuple(flown), rank=tuple(rank), before=before,
        after=after, manoeuvres=tuple(manoeuvres), inserted=(), sweeps=1, hit_cap=False,
        parameters=params, waypoints=tuple(r.waypoints for r in res.retimed),
        retimed=tuple(res.retimed), choices=res.choices_by_vehicle(), tolerant=tolerant,
        margin_check=margins, warnings=tuple(warnings))
