"""Conflict check that survives timing errors: separation at every relative offset within ±T.

Real vehicles run early or late. A plan is *conflict-free with timing tolerance T* when every
pair (i, j) stays outside the protected cylinder for every relative time offset d in [-T, T],
that is, when track j flown d seconds late (or early) never comes inside the cylinder around
track i. :func:`check_tolerant` decides it:

1. **Offset grid.** Offsets ``d_k`` every ``offset_step_s`` (0.1 s) from -T to T. For each, j is
   shifted by ``d_k`` (only ``i < j``: both signs of d are on the grid) and every pair's exact
   *clearance ratio* over continuous time is computed: ``min_t max(dh/H, dz/V)``, below 1 is a
   conflict (:func:`gcs.deconflict.geometry.cylinder_ratio` on each interval where the relative
   motion is linear; a slab broad phase keeps only pairs that come near).
2. **Between grid points.** Shifting j by ``d`` moves it at most ``v_h |d - d_k|``
   horizontally and ``v_z |d - d_k|`` vertically (its top speeds). So a pair clear of the
   cylinder grown by those amounts (half a step) at ``d_k`` is clear for every offset within
   half a step of it. Pairs that are clear of the cylinder but not of the grown one are
   *ambiguous*: their half-step is cut in three and checked again with a third of the growth,
   up to :data:`REFINE_LEVELS` times (the growth is then below ~7 mm at 12 m/s); what is still
   ambiguous after that is counted as a conflict (it is within millimetres of one).

So the verdict is exact up to those millimetres, never optimistic. The report gives the worst
case: the smallest clearance ratio of any pair at any offset, when and at which offset, and for
conflicts the windows at the worst offset. Pure numpy, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.core.limits import DEFAULT_SEPARATION
from gcs.core.trajectory import Trajectory
from gcs.deconflict.detect import (
    ConflictWindow,
    Packed,
    checked_tracks,
    detect,
    pair_intervals,
    screen,
)
from gcs.deconflict.geometry import cylinder_ratio, cylinder_window
from gcs.deconflict.margins import GroundMargins, stand_end, standing_s

#: Ternary refinements of an ambiguous offset interval before it counts as a conflict.
REFINE_LEVELS = 5
#: Pairs are looked at closely while inside this multiple of the cylinder (for the worst case).
NEAR_RATIO = 2.0


@dataclass(frozen=True)
class TolerantConflict:
    """A pair that conflicts at some offset: the worst one.

    ``offset_s``: track ``j`` flown that many seconds later than planned (negative: earlier);
    ``ratio``: clearance ratio there (< 1); ``windows``: the conflict windows at that offset
    (on i's clock); empty for a pair only found within the refinement's millimetres.
    """

    i: int
    j: int
    offset_s: float
    ratio: float
    t_s: float
    windows: tuple[ConflictWindow, ...]


@dataclass(frozen=True)
class TolerantCheck:
    """Result of :func:`check_tolerant`.

    Attributes
    ----------
    names : tuple of str
    separation_h_m, separation_v_m, tolerance_s, offset_step_s : float
    conflicts : tuple of TolerantConflict
        One per pair that conflicts at any offset within the tolerance.
    min_ratio : float
        Smallest clearance ratio of any pair at any grid offset (``inf`` when no pair comes
        within :data:`NEAR_RATIO` of the cylinder); ``min_ratio_pair``, ``min_ratio_offset_s``,
        ``min_ratio_t_s`` say where.
    offsets : int
        Grid offsets checked; ``refined``: ambiguous (pair, offset) intervals refined.
    """

    names: tuple[str, ...]
    separation_h_m: float
    separation_v_m: float
    tolerance_s: float
    offset_step_s: float
    conflicts: tuple[TolerantConflict, ...]
    min_ratio: float
    min_ratio_pair: tuple[int, int] | None
    min_ratio_offset_s: float
    min_ratio_t_s: float
    offsets: int
    refined: int

    @property
    def conflict_free(self) -> bool:
        return not self.conflicts

    def to_dict(self) -> dict:
        n = self.names
        return {
            "separation_h_m": self.separation_h_m, "separation_v_m": self.separation_v_m,
            "timing_tolerance_s": self.tolerance_s, "offset_step_s": self.offset_step_s,
            "conflict_free": self.conflict_free,
            "worst_ratio": None if math.isinf(self.min_ratio) else round(self.min_ratio, 4),
            "worst_pair": None if self.min_ratio_pair is None else
            [n[self.min_ratio_pair[0]], n[self.min_ratio_pair[1]]],
            "worst_offset_s": round(self.min_ratio_offset_s, 3),
            "worst_t_s": round(self.min_ratio_t_s, 3),
            "conflicts": [
                {"vehicles": [n[c.i], n[c.j]], "offset_s": round(c.offset_s, 3),
                 "ratio": round(c.ratio, 4), "t_s": round(c.t_s, 3),
                 "windows": [{"start_s": round(w.start_s, 3), "end_s": round(w.end_s, 3),
                              "min_distance_m": round(w.min_distance_m, 3)} for w in c.windows]}
                for c in self.conflicts],
        }


def top_speeds(tracks: Sequence[Trajectory]) -> tuple[float, float]:
    """Highest horizontal and vertical segment speed of any track, m/s."""
    vh = vz = 0.0
    for tr in tracks:
        if len(tr) > 1:
            v = tr.segment_velocity_m_s()
            vh = max(vh, float(np.hypot(v[:, 0], v[:, 1]).max()))
            vz = max(vz, float(np.abs(v[:, 2]).max()))
    return vh, vz


def offset_grid(tolerance_s: float, step_s: float) -> np.ndarray:
    """Offsets -T..T, at most ``step_s`` apart (just 0 when T = 0)."""
    if tolerance_s <= 0:
        return np.zeros(1)
    k = max(2, math.ceil(2 * tolerance_s / step_s) + 1)
    return np.linspace(-tolerance_s, tolerance_s, k)


def pair_ratios(packed: Packed, ia: np.ndarray, ja: np.ndarray, h_m: float, v_m: float,
                grow_h_m: float = 0.0, grow_v_m: float = 0.0, near: float = NEAR_RATIO,
                ground: _Ground | None = None):
    """Per pair: clearance ratio (exact cylinder), ratio against the grown one, and when.

    Only where the pair is inside ``near`` times the (grown) cylinder are ratios searched;
    elsewhere they are at least ``near`` (returned as ``inf``). With ``ground`` the radius is
    per interval (:mod:`gcs.deconflict.margins`; ``h_m`` is then the largest one).
    """
    P = ia.size
    ratio = np.full(P, np.inf)
    ratio_g = np.full(P, np.inf)
    t_at = np.full(P, np.nan)
    if P == 0:
        return ratio, ratio_g, t_at
    _, _, _, ipid, ta, tb, dp, dv = pair_intervals(
        packed, ia, ja, packed.off[ia], packed.n[ia], packed.off[ja], packed.n[ja],
        np.full(P, packed.t0), np.full(P, packed.t1))
    hb, vb = near * (h_m + grow_h_m), near * (v_m + grow_v_m)
    t_in, t_out = cylinder_window(dp, dv, hb, vb, 0.0, tb - ta)
    # touching an end point counts too (closed intervals): a window of zero length still has
    # a ratio, so keep t_in <= t_out
    k = np.flatnonzero(t_in <= t_out)
    if k.size == 0:
        return ratio, ratio_g, t_at
    h: float | np.ndarray = h_m
    if ground is not None:
        h = ground.radius_m(ia[ipid[k]], ja[ipid[k]], ta[k], tb[k])
    r, tr = cylinder_ratio(dp[k], dv[k], h, v_m, t_in[k], t_out[k])
    rg, _ = cylinder_ratio(dp[k], dv[k], h + grow_h_m, v_m + grow_v_m, t_in[k], t_out[k])
    g = ipid[k]
    np.minimum.at(ratio, g, r)
    np.minimum.at(ratio_g, g, rg)
    # the time of the minimum per pair (first interval reaching it)
    order = np.lexsort((r, g))
    first = order[np.concatenate([[True], g[order][1:] != g[order][:-1]])]
    t_at[g[first]] = ta[k][first] + tr[first]
    return ratio, ratio_g, t_at


@dataclass(frozen=True)
class _Ground:
    """Per-pair margins for packed tracks: each one's vehicle and standing times."""

    margins: GroundMargins
    vehicle: np.ndarray
    t_dep_s: np.ndarray
    t_arr_s: np.ndarray

    def radius_m(self, a: np.ndarray, b: np.ndarray, t0_s: np.ndarray, t1_s: np.ndarray
                 ) -> np.ndarray:
        """Radius for packed tracks ``a``, ``b`` over the spans ``[t0, t1]``."""
        ea = stand_end(self.t_dep_s[a], self.t_arr_s[a], t0_s, t1_s)
        eb = stand_end(self.t_dep_s[b], self.t_arr_s[b], t0_s, t1_s)
        return self.margins.radius_m(self.vehicle[a], ea, self.vehicle[b], eb)


def _upper_pairs(count: int) -> np.ndarray:
    i, j = np.triu_indices(count, k=1)
    return np.stack([i, j + count], axis=1)


def check_tolerant(
    tracks: Sequence[Trajectory],
    *,
    separation_h_m: float = DEFAULT_SEPARATION.h_m,
    separation_v_m: float = DEFAULT_SEPARATION.v_m,
    tolerance_s: float = 1.0,
    offset_step_s: float = 0.1,
    pairs: np.ndarray | None = None,
    ground: GroundMargins | None = None,
) -> TolerantCheck:
    """Is every pair separated at every relative offset within ±``tolerance_s``? (see above)

    Parameters
    ----------
    tracks : sequence of Trajectory
        One ENU frame, one clock.
    separation_h_m, separation_v_m : float
        The cylinder to keep clear of, metres (the exact one, or one grown by margins).
    tolerance_s : float
        Timing tolerance T, seconds (0: the plain exact check).
    offset_step_s : float
        Grid spacing of the offsets, seconds.
    pairs : array (P, 2) of int, optional
        Only these pairs (``i < j``).
    ground : GroundMargins, optional
        Per-pair margins (:mod:`gcs.deconflict.margins`): the radius is ``ground``'s where a
        vehicle stands by the other's pad or landing spot, ``separation_h_m`` elsewhere. The
        windows reported for a conflict are those of ``separation_h_m``.
    """
    tracks = checked_tracks(tracks)
    names = tuple(tr.name for tr in tracks)
    h, v, tol = float(separation_h_m), float(separation_v_m), float(tolerance_s)
    n = len(tracks)
    offsets = offset_grid(tol, offset_step_s)
    half = 0.5 * (offsets[1] - offsets[0]) if offsets.size > 1 else 0.0
    speeds = top_speeds(tracks)
    if n < 2:
        return TolerantCheck(names, h, v, tol, offset_step_s, (), math.inf, None, 0.0,
                             math.nan, int(offsets.size), 0)
    if pairs is None:
        want = _upper_pairs(n)
    else:
        pr = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        want = np.stack([pr.min(axis=1), pr.max(axis=1) + n], axis=1)
    if ground is not None and ground.keys.size == 0:
        ground = None  # nothing reduced: the one radius
    views = _GroundViews(ground, tracks)
    best, worst, ambiguous = _on_the_grid(tracks, offsets, half, h, v, speeds, want, views)
    refined, ambiguous = _refine(tracks, ambiguous, best, half, tol, h, v, speeds, views)
    for i, j, d in ambiguous:  # still within millimetres of a conflict: count it as one
        if (i, j) not in best:
            best[(i, j)] = (1.0, d, math.nan)
    conflicts = []
    for (i, j), (r, d, t) in sorted(best.items()):
        det = detect([tracks[i], tracks[j].shifted(d)], separation_h_m=h, separation_v_m=v)
        wins = det.pairs[0].windows if det.pairs else ()
        conflicts.append(TolerantConflict(i, j, d, r, t, tuple(wins)))
    return TolerantCheck(names, h, v, tol, float(offset_step_s), tuple(conflicts), worst[0],
                         worst[1], worst[2], worst[3], int(offsets.size), refined)


#: Per pair ``(i, j)`` in conflict at some offset: its lowest (ratio, offset s, time s).
_Best = dict[tuple[int, int], tuple[float, float, float]]
#: The lowest ratio over all pairs and offsets: (ratio, pair, offset s, time s).
_Worst = tuple[float, tuple[int, int] | None, float, float]


class _GroundViews:
    """The per-pair ground margins (None: the one radius) as seen by tracks shifted in time."""

    def __init__(self, ground: GroundMargins | None, tracks: Sequence[Trajectory]):
        self.ground = ground
        n = len(tracks)
        self.stand = (np.array([standing_s(tr.t_s, tr.enu_m) for tr in tracks]).reshape(-1, 2)
                      if ground is not None else np.zeros((n, 2)))

    def of(self, vehicles: np.ndarray, shift_s: np.ndarray) -> _Ground | None:
        """The margins of ``vehicles`` (indices) shifted by ``shift_s`` (s) each."""
        if self.ground is None:
            return None
        return _Ground(self.ground, vehicles, self.stand[vehicles, 0] + shift_s,
                       self.stand[vehicles, 1] + shift_s)


def _on_the_grid(tracks: list[Trajectory], offsets: np.ndarray, half: float, h: float,
                 v: float, speeds: tuple[float, float], want: np.ndarray,
                 views: _GroundViews) -> tuple[_Best, _Worst, list[tuple[int, int, float]]]:
    """Every pair at every offset of the grid (each standing for ``half`` s either side):
    the pairs in conflict, the worst ratio, and the ``(i, j, offset)`` that are near a
    conflict within their interval (to refine)."""
    n = len(tracks)
    vh, vz = speeds
    best: _Best = {}
    worst: _Worst = (math.inf, None, 0.0, math.nan)
    ambiguous: list[tuple[int, int, float]] = []
    for d in offsets:
        aug = [*tracks, *(tr.shifted(float(d)) for tr in tracks)]
        packed = Packed(aug)
        gview = views.of(np.arange(2 * n) % n, np.repeat([0.0, float(d)], n))
        gh, gv = vh * half, vz * half
        cand, _ = screen(packed, 2 * n, NEAR_RATIO * (h + gh), NEAR_RATIO * (v + gv), 0.0,
                         want)
        if len(cand) == 0:
            continue
        ia, ja = cand[:, 0], cand[:, 1]
        r, rg, t_at = pair_ratios(packed, ia, ja, h, v, gh, gv, ground=gview)
        q = int(np.argmin(r))
        if r[q] < worst[0]:
            worst = (float(r[q]), (int(ia[q]), int(ja[q]) - n), float(d), float(t_at[q]))
        for k in np.flatnonzero(r < 1.0):
            key = (int(ia[k]), int(ja[k]) - n)
            if key not in best or r[k] < best[key][0]:
                best[key] = (float(r[k]), float(d), float(t_at[k]))
        for k in np.flatnonzero((rg < 1.0) & (r >= 1.0)):
            ambiguous.append((int(ia[k]), int(ja[k]) - n, float(d)))
    return best, worst, ambiguous


def _refine(tracks: list[Trajectory], ambiguous: list[tuple[int, int, float]], best: _Best,
            half: float, tol: float, h: float, v: float, speeds: tuple[float, float],
            views: _GroundViews) -> tuple[int, list[tuple[int, int, float]]]:
    """Split each ambiguous offset interval in thirds, :data:`REFINE_LEVELS` times, adding the
    conflicts found to ``best`` (in place). Returns the offsets checked and what is still
    ambiguous."""
    vh, vz = speeds
    refined = 0
    width = half
    for _ in range(REFINE_LEVELS):
        ambiguous = [a for a in ambiguous if (a[0], a[1]) not in best]
        if not ambiguous or width <= 0:
            break
        width /= 3.0
        # thirds of each ambiguous interval, none beyond ±T (the grid's end intervals reach
        # half a step past it, where a conflict is no conflict)
        items = [(i, j, d + s * 2 * width) for i, j, d in ambiguous for s in (-1, 0, 1)
                 if abs(d + s * 2 * width) <= tol + 1e-9]
        refined += len(items)
        aug = [x for i, j, d in items for x in (tracks[i], tracks[j].shifted(d))]
        packed = Packed(aug)
        m = len(items)
        even = np.arange(0, 2 * m, 2)
        veh = np.array([x for i, j, _ in items for x in (i, j)], dtype=np.int64)
        sh = np.array([x for _, _, d in items for x in (0.0, d)])
        r, rg, t_at = pair_ratios(packed, even, even + 1, h, v, vh * width, vz * width,
                                  ground=views.of(veh, sh))
        ambiguous = []
        for e, (i, j, d) in enumerate(items):
            if r[e] < 1.0:
                if (i, j) not in best or r[e] < best[(i, j)][0]:
                    best[(i, j)] = (float(r[e]), d, float(t_at[e]))
            elif rg[e] < 1.0:
                ambiguous.append((i, j, d))
    return refined, ambiguous
