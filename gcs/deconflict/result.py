"""What the planners return, and the priority order both of them read.

:class:`PlanResult` is what :func:`gcs.deconflict.paper.plan` (the paper's planner) and
:func:`gcs.deconflict.dense.plan_dense` (the dense planner ``gcs plan`` runs) give back, and
what the plan folder and its report are written from (``gcs.export``): the planned tracks,
their exact checks, the manoeuvres and inserted points (:class:`Manoeuvre`,
:class:`AvoidanceState`) and, from the dense planner, the choice per vehicle (:class:`Choice`)
and the checks with the timing tolerance. :func:`vehicle_ranks` reads a priority list.
Pure, no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from gcs.autopilot import autopilot_for
from gcs.core.trajectory import Trajectory
from gcs.deconflict.detect import Detection
from gcs.errors import InputError

if TYPE_CHECKING:
    from gcs.deconflict.retime import Retimed
    from gcs.deconflict.tolerance import TolerantCheck


@dataclass(frozen=True)
class AvoidanceState:
    """A point the planner inserted (the paper's avoidance state A_n,k, plus why).

    Attributes
    ----------
    vehicle : int
        Index of the vehicle whose track got the point.
    against : int
        Index of the vehicle it avoids.
    t_s : float
        Time on the plan's clock, seconds.
    enu_m : tuple of float
        Position, metres ENU.
    role : str
        ``"avoidance"`` (the paper's P at t'_m + t''), ``"plateau"`` (window entry/exit at the
        same displacement), ``"ramp"`` (where the displacement starts/ends), ``"hover"`` (end of
        a delay) or ``"shifted"`` (an input point moved later by a delay). ``against`` is -1
        for shifted points.
    """

    vehicle: int
    against: int
    t_s: float
    enu_m: tuple[float, float, float]
    role: str


@dataclass(frozen=True)
class Manoeuvre:
    """One accepted change to a give-way vehicle's track.

    Attributes
    ----------
    vehicle, against : int
        Give-way vehicle and the one it avoids (indices).
    kind : str
        ``"detour"`` (displacement ``displacement_m`` over ``window_s``) or ``"delay"`` (hover or
        wait on the ground at ``window_s[0]`` for ``delay_s``).
    source : str
        ``"prediction"`` (the paper's segment-wise CPA at a computation time) or ``"exact"``
        (a window from the exact check).
    t_m_s : float
        The computation time t'_m (prediction) or the window start (exact), seconds.
    t_cpa_s : float
        Predicted time of closest approach, seconds.
    miss_m : float
        Predicted miss distance before the change, metres.
    window_s : tuple of float
        Conflict window the change clears (detour), or (hover start, hover end) (delay), s.
    displacement_m : tuple of float
        ENU displacement of the plateau, metres (zeros for a delay).
    delay_s : float
        Seconds of delay (0 for a detour).
    swapped : bool
        True when the higher-priority vehicle had to give way because the other could not.
    points : tuple of (float, str)
        Times (s) and roles of the points this change inserted.
    """

    vehicle: int
    against: int
    kind: str
    source: str
    t_m_s: float
    t_cpa_s: float
    miss_m: float
    window_s: tuple[float, float]
    displacement_m: tuple[float, float, float]
    delay_s: float
    swapped: bool = False
    points: tuple[tuple[float, str], ...] = ()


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


@dataclass(frozen=True)
class PlanResult:
    """Outcome of a planner (:func:`gcs.deconflict.paper.plan`,
    :func:`gcs.deconflict.dense.plan_dense`).

    Attributes
    ----------
    original, tracks : tuple of Trajectory
        Input and planned tracks, input order, one ENU frame.
    rank : tuple of int
        Priority rank per vehicle, 0 = highest (keeps its path).
    before, after : Detection
        Exact checks of the input and of the result (all pairs listed).
    manoeuvres : tuple of Manoeuvre
    inserted : tuple of AvoidanceState
        Points present in the planned tracks that the input did not have.
    sweeps : int
        Sweeps run (each: the paper's pass over all conflicting pairs, then exact repair).
    hit_cap : bool
        True when the iteration cap stopped the planner.
    parameters : dict
    """

    original: tuple[Trajectory, ...]
    tracks: tuple[Trajectory, ...]
    rank: tuple[int, ...]
    before: Detection
    after: Detection
    manoeuvres: tuple[Manoeuvre, ...]
    inserted: tuple[AvoidanceState, ...]
    sweeps: int
    hit_cap: bool
    parameters: dict = field(default_factory=dict)
    #: Second generation (:func:`gcs.deconflict.dense.plan_dense`): per vehicle the planned
    #: waypoints a mission encodes (``tracks`` are then the flights as flown), their retiming,
    #: the manoeuvre chosen, and the checks with the timing tolerance (exact cylinder, and
    #: cylinder grown by the margins).
    waypoints: tuple[Trajectory, ...] = ()
    retimed: tuple[Retimed, ...] = ()
    choices: tuple[Choice, ...] = ()
    tolerant: TolerantCheck | None = None
    margin_check: TolerantCheck | None = None
    warnings: tuple[str, ...] = ()

    @property
    def conflict_free(self) -> bool:
        """The exact check's verdict on the planned tracks (with the timing tolerance when
        the plan has one)."""
        return self.after.conflict_free and (self.tolerant is None
                                             or self.tolerant.conflict_free)

    def mission_track(self, n: int) -> Trajectory:
        """What vehicle ``n``'s mission encodes: its waypoints, or its track."""
        return self.waypoints[n] if self.waypoints else self.tracks[n]

    def details(self) -> dict:
        """The second generation's part of ``report.json`` (empty for the paper planner)."""
        if not self.retimed:
            return {}
        names = [tr.name for tr in self.tracks]
        return {
            "vehicle_timing": {
                names[n]: {"profile": autopilot_for(r.limits.autopilot).profile_report(r.limits),
                           "retiming": r.summary(),
                           "manoeuvre": self.choices[n].to_dict(names) if self.choices else None}
                for n, r in enumerate(self.retimed)},
            "timing_tolerance": None if self.tolerant is None else self.tolerant.to_dict(),
            "with_margins": None if self.margin_check is None else self.margin_check.to_dict(),
        }

    def delays_s(self, vehicle: int) -> list[tuple[float, float]]:
        """``(at_s, delay_s)`` of every delay given to ``vehicle``."""
        return [(m.window_s[0], m.delay_s) for m in self.manoeuvres
                if m.vehicle == vehicle and m.kind == "delay"]


def vehicle_ranks(names: Sequence[str], priority: Sequence[str | int] | None) -> list[int]:
    """Rank per vehicle: listed vehicles first, in the given order, then the rest by index."""
    order: list[int] = []
    for p in priority or ():
        if isinstance(p, str):
            if p not in names:
                raise InputError(f"priority names vehicle {p!r}, which is not in the plan "
                                 f"(vehicles: {', '.join(names)})")
            k = list(names).index(p)
        else:
            k = int(p)
            if not 0 <= k < len(names):
                raise InputError(f"priority index {k} is out of range 0..{len(names) - 1}")
        if k in order:
            raise InputError(f"priority lists vehicle {names[k]!r} twice")
        order.append(k)
    order += [k for k in range(len(names)) if k not in order]
    rank = [0] * len(names)
    for r, k in enumerate(order):
        rank[k] = r
    return rank
