"""Fly a plan together: check, upload, ready, take off, common start, fly, land, report.

:class:`Flight` does it, one method per phase:

1. :meth:`Flight.check`: every vehicle has a position and stands at its plan's first point.
2. :meth:`Flight.prepare` + :meth:`Flight.upload`: each vehicle's mission is encoded, uploaded
   and read back exactly as its autopilot keeps it (it is the fallback in trajectory mode);
   with ``goto_start`` the upload waits until the vehicles are at their start points.
3. :meth:`Flight.ready`: wait, with progress and a deadline, until every vehicle is armable.
4. :meth:`Flight.takeoff`: arm and take off all over their first points; wait until airborne
   (a vehicle whose plan waits on the ground takes off when it departs, in both modes).
5. :meth:`Flight.start`: one common instant becomes t = 0 of the plan's shared clock.
6. :meth:`Flight.fly`: each vehicle follows its plan (below), the separation monitor runs on
   every telemetry tick, conformance at ``conformance_hz``; ends when every vehicle has
   finished, or at the deadline.
7. :meth:`Flight.land_all`: whatever is still in the air lands (or returns).
8. :meth:`Flight.result`: the :class:`FlightResult`.

Two ways to follow the plan (``follow``):

- ``trajectory``: gcs plays each planned trajectory as setpoints on the shared clock (PX4
  offboard, ArduPilot GUIDED, through MAVSDK Offboard): :mod:`gcs.fly.follow` (setpoints, late
  departures, the follow loop, the fall back to the mission when a link drops).
- ``mission``: the uploaded missions in AUTO; every vehicle gets "current item = start_seq" and
  "start mission" at t = 0, each leg's DO_CHANGE_SPEED gives the planned timing, and the
  conformance loop (:mod:`gcs.fly.conformance_loop`, which also samples the timing and 4D error
  of every vehicle in both modes) sends a speed command when a vehicle is behind or ahead.

The monitor's holds, resumes and escapes are :mod:`gcs.fly.actions`; ``goto_start`` is
:mod:`gcs.fly.gotostart`.

Failures: anything that goes wrong after a vehicle has left the ground lands the vehicles in the
air and raises :class:`FlightAborted` naming the vehicle (one line, exit 2) — never a raw
exception group.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gcs.core.limits import TAKEOFF_ALT_M, Kinematics, is_airborne
from gcs.core.trajectory import geodetic_to_enu
from gcs.deconflict.priority import MARGIN_H_M, MARGIN_V_M, TIMING_TOLERANCE_S
from gcs.errors import GcsError, GroundClash, InputError, VehicleError, VehicleTimeout
from gcs.export.mission import mission_items
from gcs.fly.actions import FlightActions
from gcs.fly.conformance import ConformanceBound, SpeedPolicy
from gcs.fly.conformance_loop import conformance_loop
from gcs.fly.follow import LIFTOFF_M, TrajectoryFollower
from gcs.fly.gotostart import goto_start, layers
from gcs.fly.intent import PlanIntent
from gcs.fly.monitor import Monitor
from gcs.fly.pace import Pace, PaceLaw, pace_law
from gcs.fly.pads import ground_clash
from gcs.fly.params import check_parameters, plan_profiles
from gcs.fly.separation import Level, Thresholds
from gcs.fly.upload import to_link_items, upload_all
from gcs.link import VehicleLink
from gcs.link.retry import each

log = logging.getLogger(__name__)

FOLLOW_MODES = ("trajectory", "mission")
#: Wall-clock cap on monitor ticks per second (a SITL at a speedup would otherwise ask for its
#: speedup times more, and starve MAVSDK's callback thread of the GIL).
MONITOR_MAX_HZ = 25.0


class FlightAborted(VehicleError):
    """The flight could not go on; the vehicles in the air were landed or held."""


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
        position accuracy (:meth:`Flight.conformance_bound`), or within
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
    """Outcome of a :class:`Flight`; :mod:`gcs.fly.report` writes it out."""

    vehicles: list[VehicleRecord]
    pairs: list[dict]
    log: list[dict]
    separation_h_m: float
    separation_v_m: float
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


class TruthTracker:
    """Min separation per pair from a ground-truth sampler (the simulator), ENU metres, while
    at least one of the two is in the air (a vehicle on the ground is traffic too)."""

    def __init__(self, names, sampler: Callable[[], np.ndarray], H: float, V: float):
        self.names, self.sampler, self.H, self.V = list(names), sampler, H, V
        n = len(self.names)
        self.iu = np.triu_indices(n, k=1)
        self.min_norm = np.full(len(self.iu[0]), np.inf)
        self.min_d = np.full(len(self.iu[0]), np.inf)
        self.min_h = np.full(len(self.iu[0]), np.inf)
        self.tracks: dict[str, list] = {nm: [] for nm in self.names}

    def sample(self, t_s: float, airborne: np.ndarray) -> None:
        p = np.asarray(self.sampler(), float)
        i, j = self.iu
        dp = p[j] - p[i]
        dh = np.hypot(dp[:, 0], dp[:, 1])
        dz = np.abs(dp[:, 2])
        # a vehicle standing on the ground is traffic for one in the air (the plan keeps its
        # cylinder clear of it too, gcs.deconflict.margins); two standing ones do not move
        counted = airborne[i] | airborne[j]
        self.min_norm = np.where(counted, np.minimum(self.min_norm,
                                                     np.maximum(dh / self.H, dz / self.V)),
                                 self.min_norm)
        self.min_d = np.where(counted, np.minimum(self.min_d, np.hypot(dh, dz)), self.min_d)
        self.min_h = np.where(counted, np.minimum(self.min_h, dh), self.min_h)
        for k, nm in enumerate(self.names):
            self.tracks[nm].append((t_s, *map(float, p[k])))

    def report(self) -> list[dict]:
        def fin(x):
            return None if not np.isfinite(x) else round(float(x), 3)

        return [{"pair": [self.names[a], self.names[b]], "min_distance_m": fin(self.min_d[k]),
                 "min_distance_h_m": fin(self.min_h[k]),
                 "min_normalised_separation": fin(self.min_norm[k])}
                for k, (a, b) in enumerate(zip(*self.iu, strict=True))]


class Flight:
    """One flight of a loaded plan on a connected fleet (see module docstring).

    Parameters
    ----------
    fleet : LinkFleet
        Connected; vehicle k flies plan vehicle k.
    bundle : PlanBundle
        ``.vehicles`` (name, track, priority), ``.separation_h_m``, ``.separation_v_m``.
    options : FlyOptions
    progress : callable, optional
        ``progress(text)`` for phases and long waits.
    on_tick : callable, optional
        ``on_tick(assessment, ctx)`` after every monitor tick (the live view).
    truth : callable, optional
        Returns true ENU positions (N, 3) in the plan's frame, for the truth statistics.
    """

    def __init__(self, fleet, bundle, options: FlyOptions | None = None, *,
                 progress: Callable[[str], None] | None = None,
                 on_tick: Callable | None = None,
                 truth: Callable[[], np.ndarray] | None = None):
        self.fleet = fleet
        self.bundle = bundle
        self.opt = options or FlyOptions()
        self.say = progress or (lambda text: None)
        self.on_tick = on_tick
        self.truth = truth
        self.planned = list(bundle.vehicles)
        self.links: list[VehicleLink] = list(fleet.links)
        if len(self.links) != len(self.planned):
            raise InputError(f"the plan has {len(self.planned)} vehicles but {len(self.links)} "
                             "are connected (vehicle k of the plan flies on the k-th endpoint)")
        for link, pv in zip(self.links, self.planned, strict=True):
            link.name = pv.name
        self.names = [pv.name for pv in self.planned]
        #: The vehicle profile each plan was timed with (None: not recorded).
        self.profiles = plan_profiles(getattr(bundle, "report", None), self.names)
        self.origin = self.planned[0].track.origin
        self.plans = [pv.track.in_frame(self.origin) for pv in self.planned]
        self.H, self.V = bundle.separation_h_m, bundle.separation_v_m
        self.th = self.opt.thresholds or Thresholds(separation_h_m=self.H,
                                                    separation_v_m=self.V)
        self.rank = np.argsort(np.argsort(
            [getattr(pv, "priority", k) for k, pv in enumerate(self.planned)]))
        self.records = [VehicleRecord(pv.name, link.system_id, link.autopilot.name)
                        for link, pv in zip(self.links, self.planned, strict=True)]
        self.missions: list = []
        self.waypoint_t_s: list[np.ndarray] = []
        self.items: list = []
        self.bundle_parameters = dict(bundle.report.get("parameters", {})
                                      if isinstance(getattr(bundle, "report", None), dict) else {})
        #: What the plan allows a vehicle: margins (m) and timing tolerance (s).
        self.plan_margins = {
            "margin_h_m": float(self.bundle_parameters.get("margin_h_m", MARGIN_H_M)),
            "margin_v_m": float(self.bundle_parameters.get("margin_v_m", MARGIN_V_M)),
            "timing_tolerance_s": self._timing_tolerance_s()}
        self.takeoff_alt_m: list[float] = []
        self.following = [False] * len(self.links)  # trajectory mode, per vehicle
        self.end_s = max(p.end_s for p in self.plans)
        self.completed = False
        self._t_start_s: float | None = None
        self.start_unix_s: float | None = None
        self.actions = FlightActions(self)
        self.follower = TrajectoryFollower(self)
        self._landing_started = False
        self._late: set[int] = set()
        #: Late departures that have left the ground (a mission vehicle on the ground before
        #: that has not finished: it has not begun).
        self.departed: set[int] = set()
        self.monitor: Monitor | None = None
        self.truth_tracker: TruthTracker | None = None
        # one vehicle has no relative timing to keep: its plan clock never waits
        self.pace = Pace(self._pace_law() if self.opt.pace == "auto" and len(self.links) > 1
                         else None)
        #: Vehicle seconds from TAKEOFF to off the ground (LIFTOFF_M), per vehicle that took
        #: off at the common start, armed just before (spool-up included) ...
        self.takeoff_latency_s: dict[int, float] = {}
        #: ... and per late departure, armed ahead (:data:`~gcs.fly.follow.ARM_LEAD_S`): later
        #: departures take off this much early (:func:`~gcs.fly.follow.takeoff_lead_s`).
        self.takeoff_latency_armed_s: dict[int, float] = {}
        #: Fleet start-up times, wall s (FlightResult.startup).
        self.startup: dict = {}

    # ---- time ----------------------------------------------------------------------------

    def clock_s(self) -> float:
        """Shared plan clock: vehicle seconds since the common start (0 before it)."""
        return 0.0 if self._t_start_s is None else self.fleet.now_s()

    def paced_s(self) -> float:
        """The fleet's plan time: the shared clock slowed by the pace (:mod:`gcs.fly.pace`)."""
        return self.pace.at(self.clock_s())

    def plan_time_s(self, k: int) -> float:
        """Where on its plan vehicle ``k`` should be now (its holds shift its schedule)."""
        paced = self.paced_s()
        t = paced - self.records[k].schedule_shift_s
        if k in self.actions.held_at:
            t -= paced - self.actions.held_at[k]
        return t

    def _pace_law(self) -> PaceLaw:
        """The pace law of this plan: its timing tolerance (``report.json``), the fastest
        planned speed, the lowest horizontal acceleration and speed of its vehicle profiles."""
        report = getattr(self.bundle, "report", None)
        report = report if isinstance(report, dict) else {}
        tol = self.plan_margins["timing_tolerance_s"]
        profiles = [v.get("profile") or {} for v in (report.get("vehicle_timing") or {}).values()
                    if isinstance(v, dict)]
        accels = [float(p["accel_h_m_s2"]) for p in profiles if "accel_h_m_s2" in p]
        speeds = [float(p["speed_h_m_s"]) for p in profiles if "speed_h_m_s" in p]
        speed = max((float(np.hypot(*np.asarray(p.segment_velocity_m_s())[:, :2].T).max())
                     for p in self.plans if len(p) > 1), default=1.0)
        return pace_law(float(tol), max_speed_m_s=speed,
                        accel_h_m_s2=min(accels, default=Kinematics().accel_h_m_s2),
                        min_rate=self.opt.pace_min_rate, max_rate=self.opt.pace_max_rate,
                        profile_speed_h_m_s=min(speeds) if speeds else None)

    def _timing_tolerance_s(self) -> float:
        """The relative timing error the plan was made to survive (``report.json``), s."""
        report = getattr(self.bundle, "report", None)
        report = report if isinstance(report, dict) else {}
        return float((report.get("timing_tolerance") or {}).get("timing_tolerance_s")
                     or report.get("parameters", {}).get("timing_tolerance_s")
                     or TIMING_TOLERANCE_S)

    def position(self, k: int) -> np.ndarray:
        st = self.links[k].telemetry.state
        return geodetic_to_enu(st.lat_deg, st.lon_deg, st.alt_amsl_m, self.origin)

    # ---- the phases ------------------------------------------------------------------------

    async def run(self) -> FlightResult:
        """All phases in order; returns the result (a failure in the air raises FlightAborted)."""
        await self.check()
        self.prepare()
        if not self.opt.goto_start:
            await self.upload()
        await self.ready()
        try:
            try:
                await self.takeoff()
                if self.opt.goto_start:
                    # Uploaded once there: PX4 refuses to arm with a mission whose takeoff is
                    # far from where it stands (seen on PX4 SIH after a recorded flight).
                    await self.goto_start()
                    await self.upload()
                await self.start()
                await self.fly()
            except GcsError as e:
                await self._abort(e)
            await self.land_all()
        finally:
            # The setpoint-loss parameters were for this flight only: once every vehicle is
            # told to land, the vehicles get the user's values back.
            await self.restore_params()
        return self.result()

    async def restore_params(self) -> None:
        """Every vehicle's changed parameters back, bounded in time, never raising."""
        try:
            async with asyncio.timeout(10.0):
                await each(self.links, lambda x: x.param.restore())
        except (GcsError, TimeoutError) as e:
            log.warning("restoring parameters: %s", e)

    async def check(self) -> None:
        """Every vehicle has a position and stands where its plan starts; parameters that
        differ from the plan's vehicle profiles are warned about, naming them."""
        await self.fleet.wait_for(lambda: all(x.telemetry.state.has_position for x in self.links),
                                  what="a position from every vehicle",
                                  timeout_s=self.opt.ready_timeout_s)
        for line in await check_parameters(self.links, self.profiles):
            log.warning("%s", line)
            self.say(f"warning: {line}")
        self.check_ground()
        for k, link in enumerate(self.links):
            off_m = float(np.hypot(*(self.position(k)[:2] - self.plans[k].enu_m[0][:2])))
            if self.opt.goto_start:
                if off_m > self.opt.max_start_offset_m and not link.offboard.supported:
                    raise VehicleError(link.name, f"stands {off_m:.0f} m from the start of its "
                                                  "plan and cannot follow setpoints to go there")
                continue
            if off_m > self.opt.max_start_offset_m:
                raise VehicleError(
                    link.name, f"stands {off_m:.0f} m from the start of its plan (limit "
                               f"{self.opt.max_start_offset_m:g} m): wrong vehicle order or "
                               "plan? (vehicle k flies plan vehicle k; --goto-start takes "
                               "vehicles there)")

    def check_ground(self) -> None:
        """Refuse (:class:`GroundClash`) two vehicles standing closer than H to each other, or
        one on another vehicle's pad (:mod:`gcs.fly.pads`); ``allow_ground_clash`` only warns."""
        clash = ground_clash(
            self.names, np.array([self.position(k) for k in range(len(self.links))]),
            np.array([p.enu_m[0] for p in self.plans]),
            np.array([not x.telemetry.state.in_air for x in self.links]), self.H,
            own_pads=not self.opt.goto_start)
        if clash is None:
            return
        pair, line = clash
        if self.opt.allow_ground_clash:
            log.warning("%s", line)
            self.say(f"warning: {line} (--allow-ground-clash: flying anyway)")
            return
        raise GroundClash(pair, f"{line}: move them apart before flying "
                                "(--allow-ground-clash flies anyway)")

    def prepare(self) -> None:
        """Every vehicle's mission (and so its takeoff height): the one its plan files hold.

        ``gcs plan`` wrote each mission from the plan's waypoints and their timing; that is the
        mission flown (and the one QGroundControl shows). Only a folder without them, or a
        ``--end`` / higher ``--takeoff-alt-m`` than they were written with, is encoded again
        from the planned track.
        """
        written_end = self.bundle_parameters.get("end", "land")
        for link, pv in zip(self.links, self.planned, strict=True):
            m = pv.missions.get(link.autopilot.name)
            if (m is not None and self.opt.end == written_end
                    and self.opt.takeoff_alt_m <= m.items[m.takeoff_seq].z + 1e-6):
                wp_t = np.asarray(pv.waypoint_t_s, dtype=float)
            else:
                m = mission_items(pv.track, autopilot=link.autopilot.name,
                                  takeoff_alt_m=self.opt.takeoff_alt_m, end=self.opt.end)
                wp_t = np.asarray(pv.track.t_s)[list(m.waypoint_points)]
            self.missions.append(m)
            self.waypoint_t_s.append(wp_t)
            self.items.append(to_link_items(m, link.autopilot))
        self.takeoff_alt_m = [float(m.items[m.takeoff_seq].z) for m in self.missions]
        self._late = self.follower.late_departures()

    async def upload(self) -> None:
        """Upload and verify every vehicle's mission (what each autopilot keeps, exactly)."""
        self.say(f"uploading {len(self.links)} missions")
        await upload_all(self.links, self.items, concurrency=self.opt.upload_concurrency,
                         progress=self.say)

    async def ready(self) -> None:
        """Wait until every vehicle reports itself armable (position fix, home, pre-arm)."""
        loop = asyncio.get_running_loop()
        t0 = loop.time()
        await each(self.links, lambda x: x.action.prepare_to_arm())
        deadline = t0 + self.opt.ready_timeout_s
        last_say = -math.inf
        while True:
            now = loop.time()
            waiting = []
            for k, x in enumerate(self.links):
                if not (x.telemetry.state.health_ok and x.telemetry.state.link_alive):
                    waiting.append(x)
                else:
                    self.records[k].startup.setdefault("ready_s", round(now - t0, 2))
            if not waiting:
                break
            if now >= deadline:
                w = waiting[0]
                raise VehicleTimeout(
                    ", ".join(x.name for x in waiting),
                    f"not armable within {self.opt.ready_timeout_s:g} s "
                    f"({w.name}: {w.telemetry.state.health_note})")
            if now - last_say >= 5.0:
                last_say = now
                self.say("waiting until armable: " + ", ".join(
                    f"{x.name} ({x.telemetry.state.health_note})" for x in waiting))
            await asyncio.sleep(0.2)
        self.startup["ready_s"] = round(loop.time() - t0, 2)
        self.say(f"all {len(self.links)} vehicles armable")

    async def takeoff(self) -> None:
        """Arm and take off every vehicle; wait until all are airborne at takeoff height."""
        self.say("arming and taking off")

        alts = (layers(self.takeoff_alt_m, self.V) if self.opt.goto_start
                else [self.follower.start_alt_m(k) for k in range(len(self.links))])
        now = [x for k, x in enumerate(self.links) if k not in self._late]
        if self._late:
            self.say("on the ground until their plans depart: "
                     + ", ".join(self.links[k].name for k in sorted(self._late)))

        loop = asyncio.get_running_loop()
        t_arm = loop.time()

        async def up(link: VehicleLink) -> None:
            k = self.links.index(link)
            times = self.records[k].startup
            w0 = loop.time()
            await link.action.arm()
            w1 = loop.time()
            times["arm_s"] = round(w1 - w0, 2)
            t0 = self.fleet.now_s()
            await link.action.takeoff(alts[k])
            w2 = loop.time()
            times["takeoff_cmd_s"] = round(w2 - w1, 2)
            # what a late departure's takeoff must lead its plan by (TrajectoryFollower)
            await self.fleet.wait_for(
                lambda: link.telemetry.state.in_air
                and link.telemetry.state.rel_alt_m >= min(LIFTOFF_M, 0.5 * alts[k]),
                what=f"{link.name} off the ground", vehicle=link.name,
                timeout_s=self.opt.airborne_timeout_s / self.fleet.time_scale)
            self.takeoff_latency_s[k] = self.fleet.now_s() - t0
            w3 = loop.time()
            times["liftoff_s"] = round(w3 - w2, 2)
            await self.fleet.wait_for(
                lambda: is_airborne(link.telemetry.state.in_air, link.telemetry.state.rel_alt_m,
                                    alts[k]),
                what=f"{link.name} at takeoff altitude", vehicle=link.name,
                timeout_s=self.opt.airborne_timeout_s / self.fleet.time_scale)
            times["climb_s"] = round(loop.time() - w3, 2)

        await each(now, up)
        await self.fleet.wait_for(
            lambda: all(is_airborne(x.telemetry.state.in_air, x.telemetry.state.rel_alt_m, alts[k])
                        for k, x in enumerate(self.links) if k not in self._late),
            what="all vehicles airborne at takeoff altitude",
            timeout_s=self.opt.airborne_timeout_s / self.fleet.time_scale)
        self.startup["arm_to_all_airborne_s"] = round(loop.time() - t_arm, 2)
        slow = max(now, key=lambda x: sum(self.records[self.links.index(x)].startup.get(p, 0.0)
                                          for p in ("arm_s", "takeoff_cmd_s", "liftoff_s",
                                                    "climb_s")), default=None)
        if slow is not None:
            t = self.records[self.links.index(slow)].startup
            self.say(f"arm -> all airborne {self.startup['arm_to_all_airborne_s']:g} s; slowest "
                     f"{slow.name}: arm {t.get('arm_s')} s, takeoff command "
                     f"{t.get('takeoff_cmd_s')} s, lift-off {t.get('liftoff_s')} s, climb "
                     f"{t.get('climb_s')} s")
        # Let the climb settle: the takeoff mode holds once at altitude.
        await self.fleet.sleep(1.0)
        self.say("all airborne: common start")

    async def goto_start(self) -> None:
        """Take every vehicle from where it stands to its plan's first point, at takeoff height,
        on separate altitude layers (:mod:`gcs.fly.gotostart`)."""
        await goto_start(self)

    async def start(self) -> None:
        """t = 0 of the shared clock: setpoints or missions start together."""
        want = self.opt.follow == "trajectory"
        self.following = [want and link.offboard.supported for link in self.links]
        for k, rec in enumerate(self.records):
            rec.follow = "trajectory" if self.following[k] else "mission"
        mission_links = [x for k, x in enumerate(self.links) if not self.following[k]]
        await each(mission_links, lambda x: x.mission.set_current_item(
            self.missions[self.links.index(x)].start_seq))
        # late departures that must arm or take off before t = 0 (the others hover meanwhile)
        await self.follower.pre_start(self._late)
        early = await self._start_missions_early()
        self.fleet.zero_clock()
        self.pace.zero()
        self._t_start_s = 0.0
        self.start_unix_s = time.time()

        following = [x for k, x in enumerate(self.links) if self.following[k]]
        await each(following, lambda x: x.param.configure_setpoint_loss())

        async def go(link: VehicleLink) -> None:
            k = self.links.index(link)
            if k in early:
                return  # started ahead of t = 0
            if k in self._late:
                return  # it takes off when its plan departs (TrajectoryFollower.depart_late)
            if self.following[k]:
                try:
                    await link.offboard.start(*self.follower.setpoint_now(k))
                    return
                except VehicleError as e:
                    # that vehicle alone flies its uploaded mission; the others follow
                    self._no_setpoints(k, e)
                    self.following[k] = False
                    self.records[k].follow = "mission"
                    await link.mission.set_current_item(self.missions[k].start_seq)
            await link.mission.start()

        await each(self.links, go)

    async def _start_missions_early(self) -> set[int]:
        """Start the missions of autopilots that take a while to get going
        (:attr:`~gcs.autopilot.Autopilot.mission_start_latency_s`) that much before t = 0, so
        that they leave their start points when their plans do; returns those vehicles."""
        lead = {k: float(x.autopilot.mission_start_latency_s)
                for k, x in enumerate(self.links)
                if not self.following[k] and k not in self._late}
        lead = {k: v for k, v in lead.items() if v > 0}
        if not lead:
            return set()
        t0 = self.fleet.now_s() + max(lead.values())  # the common start to come

        async def one(k: int) -> None:
            await self.fleet.sleep(max(t0 - lead[k] - self.fleet.now_s(), 0.0))
            await self.links[k].mission.start()

        async with asyncio.TaskGroup() as tg:
            for k in lead:
                tg.create_task(one(k))
        await self.fleet.sleep(max(t0 - self.fleet.now_s(), 0.0))
        return set(lead)

    async def fly(self) -> None:
        """Follow the plans under the monitor until all have finished or the deadline."""
        self.monitor = Monitor(
            self.links, self.origin, self.th, self.fleet.age_s, self.clock_s, actions=self.actions,
            intent=self._intent() if self.opt.use_intent else None,
            policy=dict(self.opt.actions), rank=[int(r) for r in self.rank],
            resume_clear_s=self.opt.resume_clear_s)
        if self.truth is not None:
            self.truth_tracker = TruthTracker(self.names, self.truth, self.H, self.V)
        try:
            await self._fly()
        except* GcsError as eg:
            # one line for the caller (run() lands the others), not an ExceptionGroup
            raise _first(eg) from None

    async def _fly(self) -> None:
        assert self.monitor is not None  # built by fly()
        async with asyncio.TaskGroup() as tg:
            self.actions.tg = tg
            loops = [tg.create_task(self.monitor.run(on_tick=self._tick,
                                                     max_rate_hz=MONITOR_MAX_HZ)),
                     tg.create_task(conformance_loop(self))]
            if self.truth_tracker is not None:
                loops.append(tg.create_task(self._truth_loop()))
            for k in range(len(self.links)):
                if k in self._late:
                    loops.append(tg.create_task(self._own(k, self.follower.depart_late(k))))
                elif self.following[k]:
                    loops.append(tg.create_task(self._own(k, self.follower.follow(k))))
            # the pace may stretch the plan up to 1 / min_rate
            stretch = 1.0 if self.pace.law is None else 1.0 / self.pace.law.min_rate
            try:
                await self.fleet.wait_for(
                    self._all_done, what="all vehicles finished",
                    timeout_s=(self.end_s * stretch + self.opt.finish_margin_s)
                    / self.fleet.time_scale)
                self.completed = True
            except VehicleTimeout as e:
                self.say(f"deadline: {e}")
            finally:
                # The flight is over: commands still being retried are not wanted any more.
                for t in [*loops, *self.actions.pending]:
                    t.cancel()
        self.actions.tg = None

    async def _own(self, k: int, follow) -> None:
        """Vehicle ``k``'s setpoint follower; a failure of its own (setpoints refused, no local
        frame) hands it to its uploaded mission, or lands it if that fails too, while the
        other vehicles go on."""
        link = self.links[k]
        try:
            await follow
        except GcsError as e:
            self._no_setpoints(k, e)
            try:
                await self.follower.to_mission(k)
            except GcsError as e2:
                self.say(f"{link.name}: {e2.problem}: landing it")
                self.record_note(k, f"mission could not take over ({e2}): landing")
                self.following[k] = False
                with contextlib.suppress(GcsError):
                    await link.action.land()

    def _no_setpoints(self, k: int, e: GcsError) -> None:
        """Say once, and note in the report, why vehicle ``k`` flies its mission instead."""
        self.say(f"{self.names[k]}: {e.problem}: flying its mission instead")
        self.record_note(k, f"cannot follow setpoints ({e.problem})")

    async def land_all(self) -> None:
        """Land (or return) whatever is still in the air."""
        still = [x for x in self.links if x.telemetry.state.in_air and x.telemetry.state.link_alive]
        if not still:
            return
        self.say(f"sending {len(still)} vehicle(s) to {self.opt.end}")

        async def down(link: VehicleLink) -> None:
            try:
                await (link.action.land() if self.opt.end == "land"
                       else link.action.return_to_launch())
            except GcsError as e:
                log.warning("%s", e)

        await each(still, down)

    def result(self) -> FlightResult:
        loop = asyncio.get_running_loop()
        now = loop.time()
        events = sorted((t, x.name, text)
                        for x in self.links for t, text in x.telemetry.state.events)
        mon = self.monitor
        tt = self.truth_tracker
        return FlightResult(
            vehicles=self.records, pairs=mon.pair_report() if mon else [],
            log=mon.log if mon else [], separation_h_m=self.H, separation_v_m=self.V,
            duration_s=self.clock_s(), completed=self.completed,
            monitor_ticks=mon.ticks if mon else 0,
            truth_pairs=tt.report() if tt else None, truth_tracks=tt.tracks if tt else None,
            events=[{"t_wall_ago_s": round(now - t, 2), "vehicle": v, "event": e}
                    for t, v, e in events],
            start_unix_s=self.start_unix_s, pace=self.pace.report(), startup=dict(self.startup))

    async def _abort(self, e: GcsError) -> None:
        """Something failed with vehicles in the air: land those, then one line naming it."""
        up = [x for x in self.links if x.telemetry.state.in_air or x.telemetry.state.armed]
        if up:
            self.say(f"aborting ({e}): landing {', '.join(x.name for x in up)}")
            await self.land_all()
        raise FlightAborted(e.vehicle or "fleet",
                            f"{e.problem} (flight aborted, vehicles in the air landed)") from e

    def record_note(self, k: int, text: str) -> None:
        if self.monitor is not None:
            self.monitor.log.append({"t_s": round(self.clock_s(), 2), "kind": "note",
                                     "vehicle": self.names[k], "note": text})
        self.links[k].event(text)

    # ---- loops -------------------------------------------------------------------------

    def _intent(self) -> PlanIntent:
        return PlanIntent(
            self.plans, plan_time_s=self.plan_time_s,
            held=lambda k: self.monitor is not None and k in self.monitor.held,
            thresholds=self.th, bound=self.conformance_bound, clock_s=self.clock_s)

    def conformance_bound(self) -> ConformanceBound:
        """What counts as flying the plan, per vehicle: the plan's margins and timing
        tolerance (``report.json``) widened by each vehicle's reported position accuracy
        (:meth:`ConformanceBound.from_plan`); ``intent_cross_track_m`` / ``intent_timing_s``
        fix the horizontal bound / the timing one instead."""
        m = self.plan_margins
        b = ConformanceBound.from_plan(
            m["margin_h_m"], m["margin_v_m"], m["timing_tolerance_s"],
            accuracy_h_m=np.array([x.telemetry.state.pos_accuracy_h_m for x in self.links]),
            accuracy_v_m=np.array([x.telemetry.state.pos_accuracy_v_m for x in self.links]))
        if self.opt.intent_cross_track_m is None and self.opt.intent_timing_s is None:
            return b
        return dataclasses.replace(
            b, cross_track_h_m=self.opt.intent_cross_track_m or b.cross_track_h_m,
            timing_s=self.opt.intent_timing_s or b.timing_s)

    def _tick(self, a) -> None:
        if self.on_tick is not None:
            self.on_tick(a, {"t_s": self.clock_s(), "records": self.records,
                             "monitor": self.monitor, "links": self.links,
                             "missions": self.missions})

    def _all_done(self) -> bool:
        out = True
        for k, link in enumerate(self.links):
            st = link.telemetry.state
            rec = self.records[k]
            if not rec.finished and not self.following[k]:
                fin = link.autopilot.mission_finished(st.mission_current, st.mission_total,
                                                      len(self.items[k]))
                begun = k not in self._late or k in self.departed
                if fin or (not st.in_air and self.clock_s() > 2.0 and begun):
                    rec.finished = True
            landed = not st.in_air or not st.armed
            out = out and rec.finished and (landed or self.opt.end != "land")
        return out

    async def _truth_loop(self) -> None:
        assert self.truth_tracker is not None
        while True:
            airborne = np.array([x.telemetry.state.in_air for x in self.links])
            self.truth_tracker.sample(self.clock_s(), airborne)
            await self.fleet.sleep(0.05)


async def fly_plan(fleet, bundle, options: FlyOptions | None = None, *,
                   progress: Callable[[str], None] | None = None, on_tick: Callable | None = None,
                   truth: Callable[[], np.ndarray] | None = None) -> FlightResult:
    """Fly a loaded plan (``gcs.export.load_plan_dir``) on a connected fleet: :meth:`Flight.run`."""
    return await Flight(fleet, bundle, options, progress=progress, on_tick=on_tick,
                        truth=truth).run()


def _first(eg: BaseExceptionGroup) -> BaseException:
    """The first leaf of a (nested) exception group."""
    e: BaseException = eg
    while isinstance(e, BaseExceptionGroup):
        e = e.exceptions[0]
    return e
