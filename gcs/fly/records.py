"""What a flight leaves behind: per vehicle (:class:`VehicleRecord`) and for the fleet
(:class:`FlightResult`, which :mod:`gcs.fly.report` writes out)."""

from __future__ import annotations

from dataclasses import dataclass, field

from gcs.core.limits import Separation


@dataclass
class VehicleRecord:
    """What happened to one vehicle during the flight (for the report)."""

    name: str
    system_id: int
    autopilot: str
    follow: str = "mission"
    timing_error_s: list = field(default_factory=list)  # (t_s, err_s, cross_m)
    speed_commands: list = field(default_factory=list)  # (t_s, speed_m_s or None)
    hold_releases: list = field(default_factory=list)  # (t_s, seq, s late) in mission mode
    track: list = field(default_factory=list)  # (t_s, e, n, u) telemetry
    #: Distance from the plan's position at the plan's clock (4D error), metres, per sample
    #: once the plan is airborne (from its first airborne point on, also past its end).
    error_4d_m: list = field(default_factory=list)
    schedule_shift_s: float = 0.0
    #: How long getting it into the air took, wall seconds (loop clock): ``ready_s`` from the
    #: start of the readiness wait until armable, ``arm_s`` for the arm command (retries
    #: included), ``takeoff_cmd_s`` for the takeoff command, ``liftoff_s`` from it being
    #: accepted until off the ground, ``climb_s`` from then until at takeoff altitude.
    startup: dict = field(default_factory=dict)
    finished: bool = False
    fell_back_at_s: float | None = None


@dataclass
class FlightResult:
    """Outcome of a :class:`~gcs.fly.fly.Flight`; :mod:`gcs.fly.report` writes it out."""

    vehicles: list[VehicleRecord]
    pairs: list[dict]
    log: list[dict]
    separation: Separation
    duration_s: float
    completed: bool
    monitor_ticks: int
    truth_pairs: list[dict] | None = None
    truth_tracks: dict | None = None
    events: list = field(default_factory=list)
    #: Wall-clock time (Unix s) at which plan time 0 began, to line other logs up with it.
    start_unix_s: float | None = None
    #: The fleet pace (:meth:`gcs.fly.pace.Pace.report`).
    pace: dict | None = None
    #: Fleet start-up, wall seconds: ``ready_s`` (until all armable) and
    #: ``arm_to_all_airborne_s`` (first arm command until every vehicle taking off at the
    #: common start is at takeoff altitude); per vehicle in ``VehicleRecord.startup``.
    startup: dict = field(default_factory=dict)

    @property
    def separation_kept(self) -> bool:
        """No pair entered the protected cylinder (by truth when there is one)."""
        basis = self.truth_pairs if self.truth_pairs else self.pairs
        return all(p["min_normalised_separation"] is None or p["min_normalised_separation"] >= 1.0
                   for p in basis)

    @property
    def exit_code(self) -> int:
        """0: every vehicle finished and separation was kept; 1 otherwise."""
        return 0 if self.completed and self.separation_kept else 1
