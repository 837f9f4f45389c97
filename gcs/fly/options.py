"""How to fly a plan: :class:`FlyOptions`, the command line's choices for ``gcs fly``."""

from __future__ import annotations

from dataclasses import dataclass, field

from gcs.core.limits import TAKEOFF_ALT_M
from gcs.errors import InputError
from gcs.fly.missionspeed import SpeedPolicy
from gcs.fly.separation import Level, Thresholds

FOLLOW_MODES = ("trajectory", "mission")


@dataclass
class FlyOptions:
    """How to fly a plan.

    Parameters
    ----------
    follow : str
        ``"trajectory"`` (setpoints on the shared clock; missions where a vehicle cannot follow
        setpoints) or ``"mission"`` (the uploaded missions in AUTO with speed correction).
    takeoff_alt_m : float
        Minimum takeoff altitude above home, metres (the mission may ask for more).
    end : str
        ``"land"`` or ``"rtl"`` at the end of each plan.
    actions : dict Level -> str
        Monitor actions per alert level.
    thresholds : Thresholds or None
        Monitor thresholds; None = defaults with the plan's H and V.
    speed_policy : SpeedPolicy
        Timing correction in mission mode; ``correct_timing=False`` disables speed commands.
    conformance_hz, setpoint_hz : float
        Conformance checks / setpoints per vehicle second.
    ready_timeout_s : float
        Deadline for every vehicle to become armable, wall seconds.
    airborne_timeout_s, finish_margin_s : float
        Deadlines in vehicle seconds: for every vehicle to be airborne; beyond the plan's
        duration for every vehicle to finish.
    upload_concurrency : int
    resume_clear_s : float
        Clear time before a held vehicle resumes, vehicle seconds.
    max_start_offset_m : float
        Refuse to fly when a vehicle stands further than this from its plan's first point,
        metres (the takeoff is over where it stands).
    goto_start : bool
        Take vehicles from where they stand to their plans' first points first (on separate
        altitude layers), instead of refusing vehicles away from them.
    allow_ground_clash : bool
        Only warn (instead of refusing) when two vehicles stand closer than the plan's
        horizontal separation on the ground or one stands on another vehicle's pad
        (:mod:`gcs.fly.pads`).
    use_intent : bool
        Give the monitor the plans' intent (see :mod:`gcs.fly.intent`); a vehicle counts as
        flying its plan within the plan's margins and timing tolerance widened by its reported
        position accuracy (:func:`gcs.fly.airborne.conformance_bound`), or within
        ``intent_cross_track_m`` (m, horizontal) and ``intent_timing_s`` (s) where given.
    pace, pace_min_rate, pace_max_rate : str, float, float
        The fleet pace (:mod:`gcs.fly.pace`): ``"auto"`` or ``"off"``, its slowest rate and
        the fastest at which it gives slow-down back (1: never; above 1 bounded by the
        vehicle profiles' speed over the plan's fastest leg).
    """

    follow: str = "trajectory"
    takeoff_alt_m: float = TAKEOFF_ALT_M
    end: str = "land"
    actions: dict = field(default_factory=lambda: {Level.ADVISORY: "log", Level.WARNING: "log",
                                                   Level.CRITICAL: "hold"})
    thresholds: Thresholds | None = None
    speed_policy: SpeedPolicy = field(default_factory=SpeedPolicy)
    correct_timing: bool = True
    conformance_hz: float = 4.0
    setpoint_hz: float = 20.0
    ready_timeout_s: float = 120.0
    airborne_timeout_s: float = 60.0
    finish_margin_s: float = 60.0
    upload_concurrency: int = 4
    resume_clear_s: float = 2.0
    use_intent: bool = True
    max_start_offset_m: float = 25.0
    intent_cross_track_m: float | None = None
    intent_timing_s: float | None = None
    goto_start: bool = False
    allow_ground_clash: bool = False
    pace: str = "auto"
    pace_min_rate: float = 0.5
    pace_max_rate: float = 1.0

    def __post_init__(self) -> None:
        if self.follow not in FOLLOW_MODES:
            raise InputError(f"--follow must be one of {', '.join(FOLLOW_MODES)}, "
                             f"got {self.follow!r}")
        if self.pace not in ("auto", "off"):
            raise InputError(f"--pace must be auto or off, got {self.pace!r}")
        if self.end not in ("land", "rtl"):
            raise InputError(f"--end must be land or rtl, got {self.end!r}")
        if not 0.0 < self.pace_min_rate <= 1.0:
            raise InputError(f"pace_min_rate must be in (0, 1], got {self.pace_min_rate!r}")
        if not self.pace_max_rate >= 1.0:
            raise InputError(f"pace_max_rate must be >= 1, got {self.pace_max_rate!r}")


