"""Conflict queries of the prioritised planner: is a candidate clear, and the first clear delay.

A candidate flight of vehicle ``g`` is *clear* when, flown ``d`` seconds early or late for every
``d`` within ±T (the timing tolerance), it stays outside the cylinder of every fixed (already
planned) flight. With :mod:`gcs.deconflict.shift` the set of shifts ``d`` at which it conflicts
with the fixed flights is computed exactly, as a union of intervals, over the pairs of pieces the
index (:mod:`gcs.deconflict.index`) cannot rule out. Then:

- :meth:`ShiftSearch.clear`: clear iff no interval meets ``[-T, T]``;
- :meth:`ShiftSearch.first_delay`: the smallest departure delay ``D`` on the
  :data:`DELAY_STEP_S` grid such that ``[D - T, D + T]`` meets no interval — flying ``D`` later
  is exactly the track shifted by ``D`` (it waits on its pad, which the pieces' end holds model).

With :class:`~gcs.deconflict.margins.GroundMargins` the radius is per pair of pieces: smaller
where one of the two vehicles stands by a pad or landing spot the ground leaves no full margin
at. The cylinder is grown by :data:`SAFETY_M` so that a clear answer is clear by a margin the final
check (:func:`gcs.deconflict.tolerance.check_tolerant`, which counts anything within millimetres
as a conflict) cannot dispute. Pure numpy, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from gcs.core.trajectory import Trajectory
from gcs.deconflict.detect import detect
from gcs.deconflict.index import FixedIndex
from gcs.deconflict.margins import GroundMargins
from gcs.deconflict.shift import (
    Pieces,
    first_free,
    nearest_inside,
    pair_intervals,
    pieces_of,
    touches,
)

#: Departure delays are chosen on this grid (s).
DELAY_STEP_S = 0.5
#: The cylinder queries keep clear of is this much bigger (m) than asked, for the final check.
SAFETY_M = 0.01
#: Delay searches look this far (s) at first, doubling up to SWEEP_CHUNK_S per step.
SWEEP_FIRST_S = 16.0
SWEEP_CHUNK_S = 64.0
#: Pieces of this many flights asked about last are kept.
RECENT = 24


@dataclass(frozen=True)
class Query:
    """What :meth:`ShiftSearch.clear` found.

    ``conflict``: some shift within ±T conflicts; ``partners``: the fixed vehicles it conflicts
    with; ``window``: the first conflict window with ``partner0`` at the shift nearest 0, on the
    candidate's own clock (start, end, time of closest approach), or None.
    """

    conflict: bool
    partners: tuple[int, ...] = ()
    window: tuple[float, float, float] | None = None
    partner0: int | None = None


class ShiftSearch:
    """Queries against the fixed flights in ``index`` for cylinder ``h_m`` x ``v_m``."""

    def __init__(self, index: FixedIndex, tracks: dict[int, Trajectory], h_m: float, v_m: float,
                 tol_s: float, ignore: Collection[tuple[int, int]] = (),
                 ground: GroundMargins | None = None):
        self.index = index
        self.ground = ground  # smaller radii where one stands by the other's pad or spot
        self.tracks = tracks
        self.h, self.v = h_m + SAFETY_M, v_m + SAFETY_M
        self.h_exact, self.v_exact = h_m, v_m
        self.tol = float(tol_s)
        self.ignore = set(ignore)
        self.checks = 0
        self._recent: list[tuple[Trajectory, Pieces]] = []

    def intervals(self, g: int, tr: Trajectory, d_lo_s: float, d_hi_s: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closed intervals ``(lo, hi)`` of shifts of ``tr`` that conflict, with the fixed
        vehicle of each; complete for shifts in ``[d_lo_s, d_hi_s]``."""
        self.checks += 1
        lo, hi, own, _ = self._intervals(g, self._pieces_of(tr), d_lo_s, d_hi_s)
        return lo, hi, own

    def _intervals(self, g: int, q: Pieces, d_lo_s: float, d_hi_s: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`intervals` of the pieces ``q``, with the query piece of each interval."""
        ia, ib = self.index.pairs(q, d_lo_s, d_hi_s, self.h, self.v)
        fp, owner = self.index.pieces()
        own = owner[ib]
        if self.ignore and own.size:
            keep = np.array([(min(g, int(o)), max(g, int(o))) not in self.ignore
                             for o in own.tolist()], dtype=bool)
            ia, ib, own = ia[keep], ib[keep], own[keep]
        h: float | np.ndarray = self.h
        if self.ground is not None and self.ground.near(g) and ia.size:
            h = self.ground.radius_m(g, q.stand[ia], own, fp.stand[ib]) + SAFETY_M
        lo, hi, hit = pair_intervals(q, ia, fp, ib, h, self.v)
        return lo[hit], hi[hit], own[hit], ia[hit]

    def _pieces_of(self, tr: Trajectory) -> Pieces:
        """:func:`pieces_of` ``tr``, kept for the flights asked about last (a vehicle's own
        flight and its layer changes are checked, then swept for delays)."""
        for kept, p in self._recent:
            if kept is tr:
                return p
        p = pieces_of(tr)
        self._recent = [(tr, p), *self._recent[:RECENT - 1]]
        return p

    def _pieces(self, trs: Sequence[Trajectory]) -> tuple[Pieces, np.ndarray]:
        """The pieces of several flights as one :class:`Pieces`, and the flight of each."""
        parts = [self._pieces_of(tr) for tr in trs]
        q = Pieces.concat(parts)
        return q, np.repeat(np.arange(len(parts)), [len(p) for p in parts])

    def conflicts(self, g: int, trs: Sequence[Trajectory]) -> np.ndarray:
        """For each of ``trs`` (candidate flights of ``g``): is it in conflict at some shift
        within ±T? The verdict of :meth:`clear` for each, from one index query and one pass
        of :func:`~gcs.deconflict.shift.pair_intervals` over all their pieces."""
        self.checks += len(trs)
        if not trs:
            return np.zeros(0, dtype=bool)
        q, whose = self._pieces(trs)
        tol = self.tol
        lo, hi, _, ia = self._intervals(g, q, -tol, tol)
        bad = touches(lo, hi, -tol, tol)
        return np.bincount(whose[ia[bad]], minlength=len(trs)) > 0

    def clear(self, g: int, tr: Trajectory, *, window: bool = False) -> Query:
        """Is ``tr`` clear at every shift within ±T? With the partners, and with ``window``
        the first conflict window (an exact check of one pair)."""
        tol = self.tol
        lo, hi, own = self.intervals(g, tr, -tol, tol)
        bad = touches(lo, hi, -tol, tol)
        if not bad.any():
            return Query(False)
        lo, hi, own = lo[bad], hi[bad], own[bad]
        partners = tuple(sorted({int(o) for o in own.tolist()}))
        if not window:
            return Query(True, partners)
        # the partner whose conflict needs the smallest shift, and its first window there
        best: tuple[float, int] | None = None
        for p in partners:
            k = own == p
            d = nearest_inside(lo[k], hi[k], -tol, tol)
            if best is None or abs(d) < abs(best[0]):
                best = (d, p)
        assert best is not None
        d, p = best
        # one pair: evaluated directly (no broad phase)
        det = detect([self.tracks[p], tr.shifted(d)], separation_h_m=self.h,
                     separation_v_m=self.v)
        first = None
        if det.pairs and det.pairs[0].windows:
            w = det.pairs[0].windows[0]
            first = (w.start_s - d, w.end_s - d, w.t_min_s - d)
        return Query(True, partners, first, p)

    def first_delay(self, g: int, tr: Trajectory, max_delay_s: float) -> float | None:
        """Smallest delay ``D`` on the :data:`DELAY_STEP_S` grid in ``[0, max_delay_s]`` with
        ``tr`` shifted by ``D`` clear at every shift within ±T; None when there is none."""
        tol = self.tol
        start, chunk = 0.0, SWEEP_FIRST_S
        while start <= max_delay_s + 1e-9:
            stop = min(start + chunk, max_delay_s)
            chunk = min(2 * chunk, SWEEP_CHUNK_S)
            lo, hi, _ = self.intervals(g, tr, start - tol, stop + tol)
            keep = touches(lo, hi, start - tol, stop + tol)
            found = first_free(lo[keep], hi[keep], tol, DELAY_STEP_S, stop, start_s=start)
            if found is not None:
                return found
            start = DELAY_STEP_S * math.floor(stop / DELAY_STEP_S + 1.0)
        return None

    def first_delays(self, g: int, trs: Sequence[Trajectory], max_delay_s: Sequence[float]
                     ) -> list[float | None]:
        """:meth:`first_delay` of each of ``trs`` with its own limit, the sweeps of all of
        them in step: one query per step for all (each flight keeps only the intervals that
        meet its own range, so each answer is the one :meth:`first_delay` gives)."""
        if len(trs) <= 1:
            return [self.first_delay(g, tr, lim) for tr, lim in zip(trs, max_delay_s,
                                                                      strict=True)]
        tol = self.tol
        out: list[float | None] = [None] * len(trs)
        start = [0.0] * len(trs)
        live = [i for i, lim in enumerate(max_delay_s) if lim >= -1e-9]
        self.checks += len(live)
        q_all, whose_all = self._pieces(trs)
        chunk = SWEEP_FIRST_S
        while live:
            stop = {i: min(start[i] + chunk, max_delay_s[i]) for i in live}
            chunk = min(2 * chunk, SWEEP_CHUNK_S)
            sel = np.isin(whose_all, live)
            q = q_all.take(sel)
            whose = whose_all[sel]
            lo, hi, _, ia = self._intervals(g, q, min(start[i] for i in live) - tol,
                                            max(stop.values()) + tol)
            owner = whose[ia]
            nxt = []
            for i in live:
                k = (owner == i) & touches(lo, hi, start[i] - tol, stop[i] + tol)
                found = first_free(lo[k], hi[k], tol, DELAY_STEP_S, stop[i], start_s=start[i])
                if found is not None:
                    out[i] = found
                    continue
                start[i] = DELAY_STEP_S * math.floor(stop[i] / DELAY_STEP_S + 1.0)
                if start[i] <= max_delay_s[i] + 1e-9:
                    nxt.append(i)
            live = nxt
        return out
