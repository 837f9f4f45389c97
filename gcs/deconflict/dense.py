"""The dense planner ``gcs plan`` runs: retime, refuse what cannot be separated, plan each
vehicle against those before it, verify.

:func:`plan_dense` retimes every track with its vehicle's profile (``retime.py``), refuses
pairs no manoeuvre separates (pads or landing spots closer than the cylinder,
:func:`unresolvable`), plans the vehicles in priority order against the cylinder grown by the
margins for every relative offset within the timing tolerance
(:func:`gcs.deconflict.prioritised.plan_prioritised`), and verifies the result: the exact check
and the tolerant one against the exact cylinder decide the verdict. Pure numpy, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gcs.core.limits import DEFAULT_SEPARATION
from gcs.core.profile import PX4, VehicleProfile
from gcs.core.stages import stage
from gcs.core.trajectory import Trajectory
from gcs.deconflict.detect import Detection, detect
from gcs.deconflict.margins import GroundMargins, ground_margins
from gcs.deconflict.prioritised import Prioritised, plan_prioritised
from gcs.deconflict.result import Manoeuvre, PlanResult, vehicle_ranks
from gcs.deconflict.retime import Retimed, retime_each
from gcs.deconflict.tolerance import TolerantCheck, check_tolerant
from gcs.errors import InputError, PlanError

#: Default margins over the protected cylinder (m), from measured flight errors: see
#: docs/planning.md ("Margins"). Flown without margins, resolutions lost up to 32 % of H = 5 m
#: (1.6 m) and turns inside a 2 m acceptance radius cut corners by up to 0.8 m.
MARGIN_H_M = 2.0
MARGIN_V_M = 1.0
#: Default timing tolerance (s): vehicles may run this much early or late against each other.
TIMING_TOLERANCE_S = 1.0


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
) -> PlanResult:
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
    PlanResult
        With ``waypoints``, ``retimed``, ``choices``, ``tolerant`` and ``margin_check``.
    """
    tracks = list(tracks)
    names = [tr.name for tr in tracks]
    if len(set(names)) != len(names):
        raise InputError(f"vehicle names must be unique, got {', '.join(names)}")
    n = len(tracks)
    profs = _profiles_for(profiles, n)
    _check_numbers(separation_h_m=separation_h_m, separation_v_m=separation_v_m,
                   margin_h_m=margin_h_m, margin_v_m=margin_v_m,
                   timing_tolerance_s=timing_tolerance_s)
    rank = vehicle_ranks(names, priority)
    order = sorted(range(n), key=lambda k: rank[k])
    h, v = float(separation_h_m), float(separation_v_m)
    mh, mv, tol = float(margin_h_m), float(margin_v_m), float(timing_tolerance_s)
    ignore, warnings = _pairs_left_alone(tracks, h, v, plan_anyway)
    ground, more = ground_margins(tracks, h, v, mh, mv)
    warnings.extend(more)
    with stage("retime"):
        base = retime_each(tracks, profs)
    warnings.extend(_stretch_warnings(base))
    with stage("plan", total=n):
        res = plan_prioritised(tracks, profs, separation_h_m=h + mh, separation_v_m=v + mv,
                               tolerance_s=tol, order=order, method=method,
                               max_delay_s=max_delay_s, ignore=ignore, base=base,
                               fallback=(h, v), ground=ground)
    warnings.extend(f"{names[c.vehicle]}: no manoeuvre keeps the margins against "
                    f"{', '.join(names[k] for k in c.against)}: planned against the "
                    "protected cylinder itself" for c in res.choices if c.margin_dropped)
    flown0 = [r.flown for r in base]
    flown = [r.flown for r in res.retimed]
    with stage("verify"):
        before, after, tolerant, margins = _verify(
            flown0, flown, h, v, mh, mv, tol, ground,
            (math.inf if n <= 100 else 10.0 * h) if near_m is None else near_m)
    params = {
        "planner": "prioritised" if method == "full" else "prioritised, delays only",
        "separation_h_m": h, "separation_v_m": v, "margin_h_m": mh,
        "margin_v_m": mv, "ground_margins": ground.to_list(names),
        "timing_tolerance_s": tol, "max_delay_s": float(max_delay_s),
        "priority": [names[k] for k in order], "plan_anyway": bool(plan_anyway),
        "max_speed_h_m_s": [p.speed_h_m_s for p in profs],
        "max_speed_v_m_s": [max(p.climb_m_s, p.descent_m_s) for p in profs],
        "conflict_checks": res.checks,
    }
    return PlanResult(
        original=tuple(flown0), tracks=tuple(flown), rank=tuple(rank), before=before,
        after=after, manoeuvres=tuple(_manoeuvres(res, base)), inserted=(), sweeps=1,
        hit_cap=False, parameters=params, waypoints=tuple(r.waypoints for r in res.retimed),
        retimed=tuple(res.retimed), choices=res.choices_by_vehicle(), tolerant=tolerant,
        margin_check=margins, warnings=tuple(warnings))


def _pairs_left_alone(tracks: Sequence[Trajectory], h_m: float, v_m: float, plan_anyway: bool
                      ) -> tuple[set[tuple[int, int]], list[str]]:
    """The unresolvable pairs ``(i, j)``, ``i < j``, planned anyway and a warning for each;
    without ``plan_anyway`` the first one is refused (:func:`refuse_unresolvable`)."""
    bad = unresolvable(tracks, h_m, v_m)
    if bad and not plan_anyway:
        refuse_unresolvable(tracks, h_m, v_m)
    warnings = [f"{tracks[i].name} and {tracks[j].name}: {why}: planned anyway, they stay in "
                "conflict" for i, j, why in bad]
    return {(min(i, j), max(i, j)) for i, j, _ in bad}, warnings


def _stretch_warnings(base: Sequence[Retimed]) -> list[str]:
    """A warning per vehicle whose profile makes its flight more than 0.5 s longer."""
    return [f"{r.flown.name}: the profile ({r.profile.source}) cannot fly {r.legs_retimed} "
            f"leg(s) as recorded: the flight takes {r.stretch_s:.1f} s longer"
            for r in base if r.stretch_s > 0.5]


def _verify(flown0: Sequence[Trajectory], flown: Sequence[Trajectory], h_m: float, v_m: float,
            margin_h_m: float, margin_v_m: float, tolerance_s: float, ground: GroundMargins,
            near_m: float) -> tuple[Detection, Detection, TolerantCheck, TolerantCheck]:
    """The exact checks of the flights before and after planning (pairs within ``near_m``
    listed), the tolerant check against the cylinder (the verdict) and against the margins."""
    before = detect(flown0, separation_h_m=h_m, separation_v_m=v_m, near_m=near_m)
    after = detect(flown, separation_h_m=h_m, separation_v_m=v_m, near_m=near_m)
    tolerant = check_tolerant(flown, separation_h_m=h_m, separation_v_m=v_m,
                              tolerance_s=tolerance_s)
    margins = check_tolerant(flown, separation_h_m=h_m + margin_h_m,
                             separation_v_m=v_m + margin_v_m, tolerance_s=tolerance_s,
                             ground=ground)
    return before, after, tolerant, margins


def _profiles_for(profiles: VehicleProfile | Sequence[VehicleProfile] | None, n: int
                  ) -> list[VehicleProfile]:
    """One profile per vehicle (default: PX4 multicopter)."""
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
    for what, value in values.items():
        if what.startswith("separation"):
            if not value > 0:
                raise PlanError(f"{what} must be positive, got {value!r}")
        elif not (math.isfinite(value) and value >= 0):
            raise PlanError(f"{what} must be a finite number >= 0, got {value!r}")


def _manoeuvres(res: Prioritised, base: Sequence[Retimed]) -> list[Manoeuvre]:
    """The choices as :class:`Manoeuvre` records, as the paper's planner gives them (for the
    report)."""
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
