"""The prioritised planner for dense traffic: each vehicle against the fixed plans of those before
it (the search :func:`gcs.deconflict.dense.plan_dense` runs).

Vehicles are planned one at a time in priority order. Each one is checked against the fixed 4D
trajectories (as flown: retimed with their profiles) of every vehicle already planned, against
the cylinder grown by the margins and for every relative time offset within the timing
tolerance. The horizontal margin is per pair and per moment: full, except while one of a pair
stands by a pad or landing spot closer than ``H + margin`` to one of the other's
(:mod:`gcs.deconflict.margins`). If it conflicts, candidate manoeuvres (``candidates.py``: the
paper's pairwise CPA step, altitude layers, lateral offsets, holds, slowing down, departure
delays, layer + delay) are built, retimed and scored by the time they add at the end of the
flight plus the distance they add (at cruise speed); the cheapest one that is clear wins. The
smallest clear departure delay is found first (it is cheap, and always there when pads are
apart); its cost bounds the search of the others, which builds a candidate only while its lower
bound can still win.

A departure delay is always possible, so when pads and landing spots are apart the planner ends
with every vehicle clear of all the ones before it: a verified plan. Pads closer than ``H`` (or
landing spots) are refused up front (:func:`gcs.deconflict.dense.unresolvable`), since no
manoeuvre separates them.

How a query is answered (``search.py``): the set of time shifts at which a candidate conflicts
with the fixed flights is computed exactly, in closed form per pair of linear pieces
(``shift.py``), over the pieces a grid of cells and time buckets (``index.py``) cannot rule out.
"Clear within ±T" and "the smallest clear departure delay" are then read off that set.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

from gcs.core.profile import VehicleProfile
from gcs.core.stages import advance
from gcs.core.trajectory import Trajectory
from gcs.deconflict.candidates import (
    BUFFER_M,
    Candidate,
    Cost,
    Layers,
    build_all,
    delayed,
    families,
    paper_avoidance,
    path_length_m,
)
from gcs.deconflict.index import FixedIndex
from gcs.deconflict.margins import GroundMargins
from gcs.deconflict.result import Choice
from gcs.deconflict.retime import Retimed, retime_each
from gcs.deconflict.search import DELAY_STEP_S, SAFETY_M, ShiftSearch
from gcs.deconflict.shift import pieces_of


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


@dataclass
class _Fleet:
    """What the vehicles planned so far fly, indexed for queries, and how to query it."""

    index: FixedIndex
    flown: dict[int, Trajectory]
    searches: list[ShiftSearch]
    method: str
    max_delay_s: float
    v_m: float
    tol_s: float

    def add(self, g: int, r: Retimed) -> None:
        self.index.add(g, pieces_of(r.flown))
        self.flown[g] = r.flown


_Best = tuple[float, Retimed, Choice]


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
    ground: GroundMargins | None = None,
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
    ground : GroundMargins, optional
        Smaller horizontal margins where one vehicle of a pair stands by the other's pad or
        landing spot (:mod:`gcs.deconflict.margins`); ``separation_h_m`` holds elsewhere.
    """
    if method not in ("full", "delay"):
        raise ValueError(f"method must be 'full' or 'delay', got {method!r}")
    n = len(waypoints)
    base = list(base) if base is not None else retime_each(waypoints, profiles)
    index = FixedIndex(max(separation_h_m, *(fallback or (0.0,))) + SAFETY_M)
    flown: dict[int, Trajectory] = {}
    cylinders = [(separation_h_m, separation_v_m)] + ([fallback] if fallback else [])
    searches = [ShiftSearch(index, flown, h, v, tolerance_s, ignore or (),
                            ground=ground if k == 0 else None)
                for k, (h, v) in enumerate(cylinders)]
    fleet = _Fleet(index, flown, searches, method, max_delay_s, separation_v_m, tolerance_s)
    out: list[Retimed | None] = [None] * n
    choices: list[Choice | None] = [None] * n
    for g in order:
        r, choices[g] = _plan_vehicle(fleet, g, base[g], profiles[g])
        out[g] = r
        fleet.add(g, r)
        advance()
    return Prioritised(tuple(r for r in out if r is not None), tuple(base),
                       tuple(c for c in choices if c is not None), tuple(order),
                       sum(s.checks for s in searches))


def _plan_vehicle(fleet: _Fleet, g: int, b: Retimed, prof: VehicleProfile
                  ) -> tuple[Retimed, Choice]:
    """The cheapest clear flight of vehicle ``g``: its own, a manoeuvre, or a delay; its own
    (``unresolved``) when nothing within the limits is clear."""
    primary = fleet.searches[0]
    q0 = primary.clear(g, b.flown, window=True)
    if not q0.conflict:
        return b, Choice(g, "none", tried=1)
    against, tried = q0.partners, 1
    cost = Cost(b.flown.end_s, path_length_m(b.flown), prof.speed_h_m_s)
    layers = Layers(b.waypoints, prof)
    layer_m = fleet.v_m + BUFFER_M
    # the margins first; when nothing keeps them, the exact cylinder (a warning says so)
    for srch in fleet.searches:
        if srch is not primary:
            tried += 1
            if not srch.clear(g, b.flown).conflict:
                return b, Choice(g, "none", against, tried=tried, margin_dropped=True)
        # the delay alone first: it is cheap to find, and what it costs bounds the rest
        best, n = _cheapest_delay(fleet, srch, g, [(0.0, b, 0.0)], cost, against, None)
        tried += n
        if fleet.method == "full":
            fams = families(b, prof, layer_m, srch.h_exact, fleet.tol_s,
                            q0.window, _paper_builder(fleet, q0, b.waypoints, prof, srch))
            best, n = _cheapest_clear(srch, g, fams, cost, against, best, prof, layers)
            tried += n
            tops = [(k * layer_m, layers(k * layer_m)) for k in (1, -1, 2, -2)]
            starts = [(dz, r0, cost.of(r0)[0]) for dz, r0 in tops if r0 is not None]
            best, n = _cheapest_delay(fleet, srch, g, starts, cost, against, best)
            tried += n
        if best is not None:
            ch = best[2]
            if srch is not primary:
                ch = dataclasses.replace(ch, margin_dropped=True)
            return best[1], dataclasses.replace(ch, tried=tried)
    return b, Choice(g, "unresolved", against, tried=tried)


def _paper_builder(fleet: _Fleet, q0, wp: Trajectory, prof: VehicleProfile, srch: ShiftSearch):
    """The paper's avoidance for a two-vehicle encounter, else None."""
    if len(q0.partners) != 1 or q0.window is None:
        return None
    other = fleet.flown[q0.partners[0]]
    return lambda: paper_avoidance(other, wp, prof, srch.h_exact, srch.v_exact)


def _cheapest_clear(srch: ShiftSearch, g: int, fams: list[list[Candidate]], cost: Cost,
                    against: tuple[int, ...], best: _Best | None, prof: VehicleProfile,
                    layers: Layers) -> tuple[_Best | None, int]:
    """The cheapest clear candidate of the families (each in increasing cost) if cheaper than
    ``best``, taking entries in order of cost, a lower bound standing in for the cost of what
    is not built yet. Every candidate whose bound is below the ceiling is built and checked
    at once first (one retiming batch, one query: far cheaper than one by one); the walk in
    order of cost then reads those answers, so it picks what building lazily would."""
    ceiling = math.inf if best is None else best[0]
    made: dict[tuple[int, int], Retimed | None] = {}
    verdict: dict[tuple[int, int], bool] = {}

    def batch(keys: list[tuple[int, int]]) -> None:
        made.update(zip(keys, build_all([fams[fi][mi] for fi, mi in keys], prof, layers),
                        strict=True))
        flown = [(k, made[k]) for k in keys if made[k] is not None]
        verdict.update(zip((k for k, _ in flown),
                           srch.conflicts(g, [r.flown for _, r in flown if r is not None]),
                           strict=True))

    # everything the walk may reach (building only each family's first entries up front
    # and the rest as reached measured slower: the walk often goes deep)
    batch([(fi, mi) for fi, fam in enumerate(fams) for mi, c in enumerate(fam)
           if c.bound < ceiling])
    heap: list = []
    for fi, fam in enumerate(fams):
        if fam:
            heapq.heappush(heap, (fam[0].bound, fi, 0, None))
    tried = 0
    while heap:
        key, fi, mi, r = heapq.heappop(heap)
        if key >= ceiling:
            break
        cand = fams[fi][mi]
        if r is None:  # not built yet: build it and queue it at its real cost
            if (fi, mi) not in made:
                batch([(fi, mi)])
            r = made[fi, mi]
            if r is None:
                if mi + 1 < len(fams[fi]):
                    heapq.heappush(heap, (fams[fi][mi + 1].bound, fi, mi + 1, None))
                continue
            heapq.heappush(heap, (cost.of(r)[0], fi, mi, r))
            continue
        tried += 1
        if not verdict[fi, mi]:
            c, at, ad = cost.of(r)
            return (c, r, Choice(g, against=against, added_time_s=at, added_distance_m=ad,
                                 cost=c, **cand.info)), tried
        if mi + 1 < len(fams[fi]):
            heapq.heappush(heap, (max(fams[fi][mi + 1].bound, key), fi, mi + 1, None))
    return best, tried


def _cheapest_delay(fleet: _Fleet, srch: ShiftSearch, g: int,
                    starts: list[tuple[float, Retimed, float]], cost: Cost,
                    against: tuple[int, ...], best: _Best | None) -> tuple[_Best | None, int]:
    """A departure delay after one of ``starts`` (altitude change, flight, its cost) cheaper
    than ``best``, if there is one. The delay sweeps of all starts run in step
    (:meth:`ShiftSearch.first_delays`) up to the limits ``best`` sets before them; taken in
    order, each start then keeps its delay only within the limit the ones before it leave
    (the first clear delay within a smaller limit is the same delay, or none)."""

    def limit(c0: float, b: _Best | None) -> float | None:
        lim = fleet.max_delay_s if b is None else min(fleet.max_delay_s, b[0] - c0 - 1e-6)
        # no delay on the grid is cheaper than a manoeuvre costing less than one step
        return None if lim < DELAY_STEP_S or (b is not None and c0 >= b[0]) else lim

    first = [limit(c0, best) for _, _, c0 in starts]
    ask = [k for k, lim in enumerate(first) if lim is not None]
    found = dict(zip(ask, srch.first_delays(g, [starts[k][1].flown for k in ask],
                                            [first[k] or 0.0 for k in ask]), strict=True))
    tried = 0
    for k, (dz, r0, c0) in enumerate(starts):
        lim = limit(c0, best)
        if lim is None:
            continue
        tried += 1
        d = found[k]
        if d is None or d > lim + 1e-9:
            continue
        c, at, ad = cost.of(r0, d)
        if best is None or c < best[0]:
            kind = "delay" if dz == 0 else "layer+delay"
            best = (c, delayed(r0, d), Choice(g, kind, against, delay_s=d, dz_m=dz,
                                              added_time_s=at, added_distance_m=ad, cost=c))
    return best, tried


