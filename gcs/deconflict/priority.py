"""Prioritised planning for dense traffic: each vehicle against the fixed plans of those before it.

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
landing spots) are refused up front (:func:`unresolvable`), since no manoeuvre separates them.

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

import numpy as np

from gcs.core.limits import DEFAULT_SEPARATION
from gcs.core.profile import VehicleProfile
from gcs.core.stages import advance, stage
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
from gcs.deconflict.margins import GroundMargins, ground_margins
from gcs.deconflict.retime import Retimed, retime_each
from gcs.deconflict.search import DELAY_STEP_S, SAFETY_M, ShiftSearch
from gcs.deconflict.shift import pieces_of
from gcs.errors import InputError

__all__ = ["BUFFER_M", "MARGIN_H_M", "MARGIN_V_M", "TIMING_TOLERANCE_S", "Choice",
           "Prioritised", "path_length_m", "plan_dense",
           "plan_prioritised", "refuse_unresolvable", "unresolvable"]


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
                         f"separates them{more} (--plan-anyway plans the rest)")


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
    from gcs.deconflict.detect import detect
    from gcs.deconflict.planner import PlanResult, _ranks
    from gcs.deconflict.tolerance import check_tolerant

    tracks = list(tracks)
    names = [tr.name for tr in tracks]
    if len(set(names)) != len(names):
        raise InputError(f"vehicle names must be unique, got {', '.join(names)}")
    n = len(tracks)
    profs = _profiles_for(profiles, n)
    _check_numbers(separation_h_m=separation_h_m, separation_v_m=separation_v_m,
                   margin_h_m=margin_h_m, margin_v_m=margin_v_m,
                   timing_tolerance_s=timing_tolerance_s)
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
    mh = float(margin_h_m)
    ground, more = ground_margins(tracks, h, v, mh, float(margin_v_m))
    warnings.extend(more)
    with stage("retime"):
        base = retime_each(tracks, profs)
    for r in base:
        if r.stretch_s > 0.5:
            warnings.append(f"{r.flown.name}: the profile ({r.profile.source}) cannot fly "
                            f"{r.legs_retimed} leg(s) as recorded: the flight takes "
                            f"{r.stretch_s:.1f} s longer")
    with stage("plan", total=n):
        res = plan_prioritised(tracks, profs, separation_h_m=h + mh,
                               separation_v_m=v + margin_v_m,
                               tolerance_s=float(timing_tolerance_s), order=order,
                               method=method, max_delay_s=max_delay_s, ignore=ignore,
                               base=base, fallback=(h, v), ground=ground)
    for c in res.choices:
        if c.margin_dropped:
            warnings.append(f"{names[c.vehicle]}: no manoeuvre keeps the margins against "
                            f"{', '.join(names[k] for k in c.against)}: planned against the "
                            "protected cylinder itself")
    flown0 = [r.flown for r in base]
    flown = [r.flown for r in res.retimed]
    if near_m is None:
        near_m = math.inf if n <= 100 else 10.0 * h
    tol = float(timing_tolerance_s)
    with stage("verify"):
        before = detect(flown0, separation_h_m=h, separation_v_m=v, near_m=near_m)
        after = detect(flown, separation_h_m=h, separation_v_m=v, near_m=near_m)
        tolerant = check_tolerant(flown, separation_h_m=h, separation_v_m=v, tolerance_s=tol)
        margins = check_tolerant(flown, separation_h_m=h + mh, separation_v_m=v + margin_v_m,
                                 tolerance_s=tol, ground=ground)
    manoeuvres = _manoeuvres(res, base)
    params = {
        "planner": "prioritised" if method == "full" else "prioritised, delays only",
        "separation_h_m": h, "separation_v_m": v, "margin_h_m": float(mh),
        "margin_v_m": float(margin_v_m), "ground_margins": ground.to_list(names),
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


def _profiles_for(profiles: VehicleProfile | Sequence[VehicleProfile] | None, n: int
                  ) -> list[VehicleProfile]:
    """One profile per vehicle (default: PX4 multicopter)."""
    from gcs.core.profile import PX4
    from gcs.errors import PlanError

    if profiles is None:
        return [PX4] * n
    if isinstance(profiles, VehicleProfile):
        return [profiles] * n
    profs = list(profiles)
    if len(profs) != n:
        raise PlanError(f"{len(profs)} profiles for {n} vehicles")
    return profs


def _check_numbers(**values: float) -> None:
    """Separations must be positive; margins and the tolerance finite and >= 0."""
    from gcs.errors import PlanError

    for what, value in values.items():
        if what.startswith("separation"):
            if not value > 0:
                raise PlanError(f"{what} must be positive, got {value!r}")
        elif not (math.isfinite(value) and value >= 0):
            raise PlanError(f"{what} must be a finite number >= 0, got {value!r}")


def _manoeuvres(res: Prioritised, base: Sequence[Retimed]) -> list:
    """The choices as the paper planner's :class:`Manoeuvre` records (for the report)."""
    from gcs.deconflict.planner import Manoeuvre

    out = []
    for c in res.choices:
        against = c.against[0] if c.against else -1
        if c.delay_s > 0:
            t0 = base[c.vehicle].flown.start_s
            out.append(Manoeuvre(c.vehicle, against, "delay", "priority", t0, t0, 0.0,
                                 (t0, t0 + c.delay_s), (0.0, 0.0, 0.0), c.delay_s))
        if c.kind in ("layer", "lateral", "layer+delay"):
            r = res.retimed[c.vehicle]
            out.append(Manoeuvre(c.vehicle, against, "detour", "priority", r.flown.start_s,
                                 r.flown.start_s, 0.0, (r.flown.start_s, r.flown.end_s),
                                 (0.0, 0.0, c.dz_m) if c.dz_m else (c.lateral_m, 0.0, 0.0),
                                 0.0))
    return out

