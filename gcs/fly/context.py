"""What the phases of a flight share: :class:`FlightContext` and its parts.

A phase (:mod:`gcs.fly.preflight`, :mod:`gcs.fly.startup`, :mod:`gcs.fly.airborne`) and the
parts that act during the flight (:mod:`gcs.fly.follow`, :mod:`gcs.fly.actions`,
:mod:`gcs.fly.conformance_loop`, :mod:`gcs.fly.gotostart`) receive these, never the
:class:`~gcs.fly.fly.Flight` that runs them:

- :class:`FleetClock`: the fleet's vehicle clock (a :class:`~gcs.fly.fleet.LinkFleet`);
- :class:`PlanClock`: the shared plan clock from the common start, the fleet pace, each
  vehicle's holds and the schedule shift they leave;
- :class:`FlightPlans`: the planned trajectories in one frame, their vehicle profiles, the
  separation, margins and timing tolerance;
- :class:`FlightMissions`: each vehicle's mission as uploaded (made by the prepare phase);
- :class:`FleetState`: which vehicles follow setpoints, depart late, have departed, their
  measured takeoff latencies and escape offsets;
- :class:`FlightLog`: progress lines and notes on a vehicle (its events, the monitor's log).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from gcs.core.limits import Margins, Separation
from gcs.core.profile import VehicleProfile
from gcs.core.trajectory import GeodeticOrigin, Trajectory, geodetic_to_enu
from gcs.export.mission import Mission
from gcs.fly.options import FlyOptions
from gcs.fly.pace import Pace
from gcs.fly.records import VehicleRecord
from gcs.link import VehicleLink, VehicleState


class FleetClock(Protocol):
    """The fleet's vehicle clock (:class:`~gcs.fly.fleet.LinkFleet`)."""

    @property
    def time_scale(self) -> float: ...

    def now_s(self) -> float: ...

    def zero_clock(self) -> None: ...

    def age_s(self, stamp: float) -> float: ...

    async def sleep(self, vehicle_s: float) -> None: ...

    async def wait_for(self, predicate: Callable[[], bool], *, what: str, timeout_s: float,
                       poll_s: float = 0.05, vehicle: str = "fleet") -> None: ...


class PlanClock:
    """The shared plan clock: vehicle seconds since the common start (0 before it), slowed by
    the fleet pace (:mod:`gcs.fly.pace`), and per vehicle shifted by the time it was held.

    Parameters
    ----------
    fleet : FleetClock
    pace : Pace
    n : int
        Number of vehicles.
    """

    def __init__(self, fleet: FleetClock, pace: Pace, n: int):
        self._fleet = fleet
        self.pace = pace
        self.started = False
        #: Vehicle -> paced plan time its hold began, s.
        self.held_at: dict[int, float] = {}
        #: Per vehicle, how far its holds have shifted its schedule, s.
        self.shift_s = [0.0] * n

    def start(self) -> None:
        """Now is t = 0 of the plan (the common start)."""
        self._fleet.zero_clock()
        self.pace.zero()
        self.started = True

    def clock_s(self) -> float:
        """Vehicle seconds since the common start (0 before it)."""
        return self._fleet.now_s() if self.started else 0.0

    def paced_s(self) -> float:
        """The fleet's plan time: the shared clock slowed by the pace."""
        return self.pace.at(self.clock_s())

    def plan_time_s(self, k: int) -> float:
        """Where on its plan vehicle ``k`` should be now (its holds shift its schedule), s."""
        paced = self.paced_s()
        t = paced - self.shift_s[k]
        if k in self.held_at:
            t -= paced - self.held_at[k]
        return t

    def held(self, k: int) -> bool:
        """Vehicle ``k``'s plan time stands still (a hold)."""
        return k in self.held_at

    def hold(self, k: int) -> None:
        """Vehicle ``k``'s plan time stands still from now."""
        self.held_at[k] = self.paced_s()

    def resume(self, k: int) -> float:
        """Vehicle ``k``'s plan time goes on; returns its schedule shift so far, s."""
        if k in self.held_at:
            self.shift_s[k] += self.paced_s() - self.held_at.pop(k)
        return self.shift_s[k]


@dataclass(frozen=True)
class FlightPlans:
    """The plans a flight flies, in one frame.

    Attributes
    ----------
    names : list of str
    origin : GeodeticOrigin
        The frame (the first plan's).
    tracks : list of Trajectory
        Vehicle k's planned trajectory in that frame, ENU m.
    profiles : list of VehicleProfile or None
        The vehicle profile each plan was timed with (None: the paper planner's).
    separation : Separation
        The protected cylinder the plan keeps.
    margins : Margins
        What it keeps beyond it: how far off its plan a vehicle still flies it, m.
    timing_tolerance_s : float
        The relative timing error the plan survives, s.
    """

    names: list[str]
    origin: GeodeticOrigin
    tracks: list[Trajectory]
    profiles: list[VehicleProfile | None]
    separation: Separation
    margins: Margins
    timing_tolerance_s: float

    @property
    def end_s(self) -> float:
        """The last plan's end, plan s."""
        return max(p.end_s for p in self.tracks)


@dataclass(frozen=True)
class FlightMissions:
    """Each vehicle's mission: as encoded, its waypoints' planned times (plan s), its items as
    the link uploads them, its takeoff height above home (m)."""

    missions: list[Mission]
    waypoint_t_s: list[np.ndarray]
    items: list[list]
    takeoff_alt_m: list[float]


@dataclass
class FleetState:
    """How each vehicle flies the plan, as the flight goes on."""

    #: Per vehicle: it follows its plan with setpoints (trajectory mode), else its mission.
    following: list[bool]
    #: Vehicles whose plan waits on the ground after t = 0 (they take off when it departs).
    late: set[int] = field(default_factory=set)
    #: Late departures that have left the ground (a mission vehicle on the ground before that
    #: has not finished: it has not begun).
    departed: set[int] = field(default_factory=set)
    #: Vehicle seconds from TAKEOFF to off the ground (LIFTOFF_M), per vehicle that took off
    #: at the common start, armed just before (spool-up included) ...
    takeoff_latency_s: dict[int, float] = field(default_factory=dict)
    #: ... and per late departure, armed ahead (:data:`~gcs.fly.departure.ARM_LEAD_S`): later
    #: departures take off this much early (:func:`~gcs.fly.departure.takeoff_lead_s`).
    takeoff_latency_armed_s: dict[int, float] = field(default_factory=dict)
    #: Vehicle -> ENU offset (m) of the monitor's escape while it is held.
    escape_offset: dict[int, np.ndarray] = field(default_factory=dict)


class FlightLog:
    """Progress lines for the user, and notes on a vehicle: in its events and, once the
    monitor runs, in the monitor's log (the report's).

    Parameters
    ----------
    say : callable
        ``say(text)``: one progress line.
    links : sequence of VehicleLink
    clock_s : callable
        The shared plan clock, s (the notes' time).
    """

    def __init__(self, say: Callable[[str], None], links: Sequence[VehicleLink],
                 clock_s: Callable[[], float]):
        self.say = say
        self._links = links
        self._clock_s = clock_s
        #: The monitor's log while it runs (None before).
        self.entries: list[dict] | None = None

    def name(self, k: int) -> str:
        """Vehicle ``k``'s name."""
        return self._links[k].name

    def note(self, k: int, text: str) -> None:
        """A note on vehicle ``k``."""
        if self.entries is not None:
            self.entries.append({"t_s": round(self._clock_s(), 2), "kind": "note",
                                 "vehicle": self._links[k].name, "note": text})
        self._links[k].event(text)

    def error(self, what: str, error: str) -> None:
        """A command that failed (in the monitor's log, when it runs)."""
        if self.entries is not None:
            self.entries.append({"t_s": round(self._clock_s(), 2), "kind": "error",
                                 "what": what, "error": error})


def position_enu_m(state: VehicleState, origin: GeodeticOrigin) -> np.ndarray:
    """A vehicle's reported position in the frame of ``origin``, ENU m."""
    return geodetic_to_enu(state.lat_deg, state.lon_deg, state.alt_amsl_m, origin)


@dataclass(frozen=True)
class FlightContext:
    """What the phases of a flight share (see the module docstring); vehicle k of the plans
    flies on ``links[k]`` and has ``records[k]``."""

    links: list[VehicleLink]
    fleet: FleetClock
    clock: PlanClock
    plans: FlightPlans
    state: FleetState
    records: list[VehicleRecord]
    log: FlightLog
    opt: FlyOptions

    def position(self, k: int) -> np.ndarray:
        """Vehicle ``k``'s reported position in the plans' frame, ENU m."""
        return position_enu_m(self.links[k].telemetry.state, self.plans.origin)
