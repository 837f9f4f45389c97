"""Fly a plan together: upload -> take off all -> common start -> monitor -> land -> report.

The mission semantics are those of the plan folder contract: every vehicle's mission is
uploaded and verified first; then all are armed and take off over their first point; once all
are airborne at their takeoff altitude, one common instant becomes t = 0 of the plan's shared
clock, and every vehicle gets "current item = start_seq" and "start mission" at that instant, so
each leg's DO_CHANGE_SPEED reproduces the planned timing.

While flying, two loops run in the flight's TaskGroup:

- the separation :class:`~gcs.fly.monitor.Monitor` on every telemetry tick (holds and resumes
  give-way vehicles on critical alerts by default);
- conformance at ``conformance_hz``: each vehicle's along-track timing error and cross-track
  error against its planned track, with a speed command when it is behind or ahead beyond the
  threshold (and back to the plan's speed once within the release band). A vehicle the monitor
  held has its schedule shifted by the time it held, so it does not race to catch up into the
  conflict it just avoided.

The flight ends when every vehicle has finished its mission and is on the ground (or
disarmed), or on the deadline; then all still-flying vehicles are sent to land/RTL.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gcs.core.trajectory import geodetic_to_enu
from gcs.errors import GcsError, InputError, VehicleError
from gcs.fly.conformance import SpeedPolicy, conformance, speed_correction
from gcs.fly.fleet import Fleet
from gcs.fly.monitor import Monitor
from gcs.fly.separation import Level, Thresholds
from gcs.fly.upload import to_link_items, upload_all

log = logging.getLogger(__name__)


@dataclass
class FlyOptions:
    """How to fly a plan.

    Parameters
    ----------
    takeoff_alt_m : float
        Minimum takeoff altitude above home, metres (the mission may ask for more).
    end : str
        ``"land"`` or ``"rtl"`` at the end of each mission.
    actions : dict Level -> str
        Monitor actions per alert level.
    thresholds : Thresholds or None
        Monitor thresholds; None = defaults with the plan's H and V.
    speed_policy : SpeedPolicy
        Timing correction; ``correct_timing=False`` disables speed commands.
    conformance_hz : float
        Conformance checks per vehicle-second.
    airborne_timeout_s, finish_margin_s : float
        Deadlines in vehicle seconds: for every vehicle to be airborne; beyond the plan's
        duration for every mission to finish.
    upload_concurrency : int
    resume_clear_s : float
        Clear time before a held vehicle resumes, vehicle seconds.
    max_start_offset_m : float
        Refuse to fly when a vehicle stands further than this from its plan's first point,
        metres (the takeoff is over where it stands).
    use_intent : bool
        Let a critical alert that comes only from the straight-line look-ahead pass without
        action when both vehicles are within ``intent_cross_track_m`` (m) and
        ``intent_timing_s`` (s) of their plans and the plans, followed from where the vehicles
        really are, keep them ``intent_margin`` times the cylinder apart over the look-ahead
        (planned turns otherwise look like conflicts).
    """

    takeoff_alt_m: float = 5.0
    end: str = "land"
    actions: dict = field(default_factory=lambda: {Level.ADVISORY: "log", Level.WARNING: "log",
                                                   Level.CRITICAL: "hold"})
    thresholds: Thresholds | None = None
    speed_policy: SpeedPolicy = field(default_factory=SpeedPolicy)
    correct_timing: bool = True
    conformance_hz: float = 4.0
    airborne_timeout_s: float = 60.0
    finish_margin_s: float = 60.0
    upload_concurrency: int = 4
    resume_clear_s: float = 2.0
    use_intent: bool = True
    max_start_offset_m: float = 25.0
    intent_cross_track_m: float = 2.0
    intent_timing_s: float = 1.5
    intent_margin: float = 1.2


@dataclass
class VehicleRecord:
    """What happened to one vehicle during the flight (for the report)."""

    name: str
    system_id: int
    autopilot: str
    timing_error_s: list = field(default_factory=list)  # (t_s, err_s, cross_m)
    speed_commands: list = field(default_factory=list)  # (t_s, speed_m_s or None)
    track: list = field(default_factory=list)  # (t_s, e, n, u) telemetry
    schedule_shift_s: float = 0.0
    finished: bool = False


@dataclass
class FlightResult:
    """Outcome of :func:`fly_plan`; :mod:`gcs.fly.report` writes it out."""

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


class TruthTracker:
    """Min separation per pair from a ground-truth sampler (the simulator), ENU metres."""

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
        both = airborne[i] & airborne[j]
        self.min_norm = np.where(both, np.minimum(self.min_norm,
                                                  np.maximum(dh / self.H, dz / self.V)),
                                 self.min_norm)
        self.min_d = np.where(both, np.minimum(self.min_d, np.hypot(dh, dz)), self.min_d)
        self.min_h = np.where(both, np.minimum(self.min_h, dh), self.min_h)
        for k, nm in enumerate(self.names):
            self.tracks[nm].append((t_s, *map(float, p[k])))

    def report(self) -> list[dict]:
        def fin(x):
            return None if not np.isfinite(x) else round(float(x), 3)

        return [{"pair": [self.names[a], self.names[b]], "min_distance_m": fin(self.min_d[k]),
                 "min_distance_h_m": fin(self.min_h[k]),
                 "min_normalised_separation": fin(self.min_norm[k])}
                for k, (a, b) in enumerate(zip(*self.iu, strict=True))]


async def _all(fleet_links, fn, *, limit: int = 16):
    sem = asyncio.Semaphore(limit)

    async def one(link):
        async with sem:
            return await fn(link)

    async with asyncio.TaskGroup() as tg:
        tasks = [tg.create_task(one(link)) for link in fleet_links]
    return [t.result() for t in tasks]


async def fly_plan(
    fleet: Fleet,
    bundle,
    options: FlyOptions | None = None,
    *,
    progress: Callable[[str], None] | None = None,
    on_tick: Callable | None = None,
    truth: Callable[[], np.ndarray] | None = None,
) -> FlightResult:
    """Fly a loaded plan (``gcs.export.load_plan_dir``) on a connected fleet.

    Parameters
    ----------
    fleet : Fleet
        Connected; vehicle k flies plan vehicle k.
    bundle : PlanBundle
        ``.vehicles`` (name, track, priority), ``.separation_h_m``, ``.separation_v_m``.
    options : FlyOptions
    progress : callable, optional
        ``progress(text)`` for phases and long waits.
    on_tick : callable, optional
        ``on_tick(assessment, flight)`` after every monitor tick (the live view).
    truth : callable, optional
        Returns true ENU positions (N, 3) in the plan's frame, for the truth statistics.

    Returns
    -------
    FlightResult
    """
    from gcs.export import mission_items

    opt = options or FlyOptions()
    say = progress or (lambda text: None)
    planned = list(bundle.vehicles)
    links = list(fleet.links)
    if len(links) != len(planned):
        raise InputError(f"the plan has {len(planned)} vehicles but {len(links)} are connected "
                         "(vehicle k of the plan flies on the k-th endpoint)")
    for link, pv in zip(links, planned, strict=True):
        link.name = pv.name
    names = [pv.name for pv in planned]
    origin = planned[0].track.origin
    H, V = bundle.separation_h_m, bundle.separation_v_m
    th = opt.thresholds or Thresholds(separation_h_m=H, separation_v_m=V)
    rank = np.argsort(np.argsort([getattr(pv, "priority", k) for k, pv in enumerate(planned)]))

    # ---- are the vehicles where their plans start? ----------------------------------------
    await fleet.wait_for(lambda: all(math.isfinite(x.state.lat_deg) for x in links),
                         what="a position from every vehicle", timeout_s=30.0)
    for link, pv in zip(links, planned, strict=True):
        st = link.state
        here = geodetic_to_enu(st.lat_deg, st.lon_deg, st.alt_amsl_m, pv.track.origin)
        off_m = float(np.hypot(*(here[:2] - pv.track.enu_m[0][:2])))
        if off_m > opt.max_start_offset_m:
            raise VehicleError(link.name, f"stands {off_m:.0f} m from the start of its plan "
                                          f"(limit {opt.max_start_offset_m:g} m): wrong vehicle "
                                          "order or plan? (vehicle k flies plan vehicle k)")

    # ---- missions ------------------------------------------------------------------------
    missions, items = [], []
    for link, pv in zip(links, planned, strict=True):
        m = mission_items(pv.track, autopilot=link.autopilot.name,
                          takeoff_alt_m=opt.takeoff_alt_m, end=opt.end)
        missions.append(m)
        items.append(to_link_items(m))
    say(f"uploading {len(links)} missions")
    await upload_all(links, items, concurrency=opt.upload_concurrency, progress=say)

    records = [VehicleRecord(pv.name, link.system_id, link.autopilot.name)
               for link, pv in zip(links, planned, strict=True)]
    takeoff_alt = [float(m.items[m.takeoff_seq].z) for m in missions]

    # ---- take off all --------------------------------------------------------------------
    say("arming and taking off")

    async def up(link):
        k = links.index(link)
        await link.arm()
        await link.takeoff(takeoff_alt[k])

    await _all(links, up)
    await fleet.wait_for(
        lambda: all(link.state.in_air and link.state.rel_alt_m >= 0.9 * takeoff_alt[k]
                    for k, link in enumerate(links)),
        what="all vehicles airborne at takeoff altitude",
        timeout_s=opt.airborne_timeout_s / fleet.time_scale)
    # Let the climb settle: the takeoff mode holds once at altitude.
    await fleet.sleep(1.0)
    say("all airborne: common start")

    # ---- common start ---------------------------------------------------------------------
    await _all(links, lambda link: link.set_current_item(missions[links.index(link)].start_seq))
    t_start = fleet.now_s()
    await _all(links, lambda link: link.start_mission())

    def clock_s() -> float:
        return fleet.now_s() - t_start

    monitor = Monitor(links, origin, th, fleet.age_s, clock_s, actions=dict(opt.actions),
                      rank=rank, resume_clear_s=opt.resume_clear_s)  # type: ignore[arg-type]
    end_s = max(pv.track.end_s for pv in planned)
    held_at: dict[int, float] = {}
    pending: set[asyncio.Task] = set()
    result_holder: dict = {}

    async with asyncio.TaskGroup() as tg:

        def spawn(coro, what):
            async def guarded():
                try:
                    await coro
                except GcsError as e:
                    monitor.log.append({"t_s": round(clock_s(), 2), "kind": "error",
                                        "what": what, "error": str(e)})
                    log.warning("%s: %s", what, e)

            t = tg.create_task(guarded())
            pending.add(t)
            t.add_done_callback(pending.discard)

        def do_hold(v):
            held_at[v] = clock_s()
            spawn(links[v].pause_mission(), f"hold {names[v]}")

        def do_resume(v):
            if v in held_at:
                records[v].schedule_shift_s += clock_s() - held_at.pop(v)
            spawn(links[v].start_mission(), f"resume {names[v]}")

        def intent_clear(i, j):
            return _plans_keep_apart(planned, records, (i, j), clock_s(), th, opt)

        def intent_ttlos(i, j):
            return _plans_ttlos(planned, records, links, monitor.held, (i, j), clock_s(), th,
                                opt)

        if opt.use_intent:
            monitor.intent_clear = intent_clear
            monitor.intent_ttlos = intent_ttlos
        def do_escape(v, alt_amsl_m):
            st = links[v].state
            spawn(links[v].goto(st.lat_deg, st.lon_deg, alt_amsl_m), f"escape {names[v]}")

        monitor.do_escape = do_escape
        monitor.do_hold = do_hold
        monitor.do_resume = do_resume
        monitor.do_rtl = lambda v: spawn(links[v].return_to_launch(), f"rtl {names[v]}")
        monitor.do_land = lambda v: spawn(links[v].land(), f"land {names[v]}")

        def tick_cb(a):
            if on_tick is not None:
                on_tick(a, {"t_s": clock_s(), "records": records, "monitor": monitor,
                            "links": links, "missions": missions})

        mon_task = tg.create_task(monitor.run(on_tick=tick_cb))
        conf_task = tg.create_task(_conformance_loop(
            fleet, links, planned, records, missions, opt, clock_s, monitor, origin))
        tt = None
        truth_tracker = None
        if truth is not None:
            truth_tracker = TruthTracker(names, truth, H, V)
            tt = tg.create_task(_truth_loop(fleet, links, truth_tracker, clock_s))

        async def finish():
            def done():
                out = True
                for k, link in enumerate(links):
                    st = link.state
                    fin = link.autopilot.mission_finished(
                        st.mission_current, st.mission_total, len(items[k]))
                    if fin or (not st.in_air and clock_s() > 2.0):
                        records[k].finished = records[k].finished or fin or not st.in_air
                    landed = not st.in_air or not st.armed
                    out = out and records[k].finished and (landed or opt.end != "land")
                return out

            deadline_wall = (end_s + opt.finish_margin_s) / fleet.time_scale
            try:
                await fleet.wait_for(done, what="all missions finished", timeout_s=deadline_wall)
                result_holder["completed"] = True
            except VehicleError as e:
                say(f"deadline: {e}")
                result_holder["completed"] = False
            finally:
                for t in (mon_task, conf_task, tt):
                    if t is not None:
                        t.cancel()

        await finish()

    # ---- land anything still up ------------------------------------------------------------
    still = [link for link in links if link.state.in_air and link.state.link_alive]
    if still:
        say(f"sending {len(still)} vehicle(s) to {opt.end}")

        async def down(link):
            try:
                await (link.land() if opt.end == "land" else link.return_to_launch())
            except GcsError as e:
                log.warning("%s", e)

        await _all(still, down)
    events = sorted(((t, link.name, text) for link in links for t, text in link.state.events))
    t_wall0 = time.monotonic()
    return FlightResult(
        vehicles=records, pairs=monitor.pair_report(), log=monitor.log,
        separation_h_m=H, separation_v_m=V, duration_s=clock_s(),
        completed=bool(result_holder.get("completed")), monitor_ticks=monitor.ticks,
        truth_pairs=truth_tracker.report() if truth_tracker else None,
        truth_tracks=truth_tracker.tracks if truth_tracker else None,
        events=[{"t_wall_ago_s": round(t_wall0 - t, 2), "vehicle": v, "event": e}
                for t, v, e in events],
    )


def _plans_keep_apart(planned, records, pair, t_s: float, th: Thresholds,
                      opt: FlyOptions) -> bool:
    """Whether both vehicles follow their plans and the plans keep the pair separated."""
    taus = np.linspace(0.0, th.advisory_ttlos_s, 41)
    pos = []
    for k in pair:
        errs = records[k].timing_error_s
        if not errs:
            return False
        _, err_s, cross_m = errs[-1]
        if abs(err_s) > opt.intent_timing_s or cross_m > opt.intent_cross_track_m:
            return False
        plan_t = t_s - records[k].schedule_shift_s - err_s  # where it really is on its plan
        pos.append(planned[k].track.position_at(plan_t + taus))
    d = pos[1] - pos[0]
    norm = np.maximum(np.hypot(d[:, 0], d[:, 1]) / th.separation_h_m,
                      np.abs(d[:, 2]) / th.separation_v_m)
    return bool(norm.min() >= opt.intent_margin)


def _plans_ttlos(planned, records, links, held, pair, t_s: float, th: Thresholds,
                 opt: FlyOptions) -> float:
    """When the pair enters the cylinder if each vehicle flies on along its plan from where it
    really is (a held vehicle stays put), seconds; inf if not within the look-ahead or if a
    vehicle is too far off its plan for its plan to say where it goes."""
    taus = np.arange(0.0, th.advisory_ttlos_s + 1e-9, 0.25)
    pos = []
    for k in pair:
        st = links[k].state
        errs = records[k].timing_error_s
        if k in held or not errs:
            here = geodetic_to_enu(st.lat_deg, st.lon_deg, st.alt_amsl_m,
                                   planned[0].track.origin)
            if not np.isfinite(here).all():
                return math.inf
            pos.append(np.broadcast_to(here, (len(taus), 3)))
            continue
        _, err_s, cross_m = errs[-1]
        if cross_m > 2 * opt.intent_cross_track_m:
            return math.inf
        plan_t = t_s - records[k].schedule_shift_s - err_s
        pos.append(planned[k].track.position_at(plan_t + taus))
    d = pos[1] - pos[0]
    inside = (np.hypot(d[:, 0], d[:, 1]) < th.separation_h_m) & \
        (np.abs(d[:, 2]) < th.separation_v_m)
    return float(taus[np.argmax(inside)]) if inside.any() else math.inf


async def _truth_loop(fleet, links, tracker: TruthTracker, clock_s) -> None:
    while True:
        airborne = np.array([link.state.in_air for link in links])
        tracker.sample(clock_s(), airborne)
        await fleet.sleep(0.05)


async def _conformance_loop(fleet, links, planned, records, missions, opt: FlyOptions,
                            clock_s, monitor: Monitor, origin) -> None:
    """Timing error per vehicle; speed commands when behind/ahead beyond the threshold."""
    correcting = [False] * len(links)
    last_cmd: list[float | None] = [None] * len(links)
    last_leg = [-1] * len(links)
    busy: set[int] = set()

    async def command(k, speed, t):
        busy.add(k)
        try:
            await links[k].set_speed(speed)
            records[k].speed_commands.append((round(t, 2), round(speed, 2)))
        except GcsError as e:
            log.info("%s", e)
        finally:
            busy.discard(k)

    async with asyncio.TaskGroup() as tg:
        while True:
            await fleet.sleep(1.0 / opt.conformance_hz)
            t = clock_s()
            for k, link in enumerate(links):
                st = link.state
                if not (math.isfinite(st.lat_deg) and st.in_air) or records[k].finished:
                    continue
                p = geodetic_to_enu(st.lat_deg, st.lon_deg, st.alt_amsl_m, origin)
                records[k].track.append((round(t, 3), *map(float, p)))
                if k in monitor.held:
                    continue
                plan_t = t - records[k].schedule_shift_s
                if plan_t > planned[k].track.end_s:
                    continue  # past the plan's end: landing, nothing left to time
                c = conformance(planned[k].track, p, plan_t)
                records[k].timing_error_s.append(
                    (round(t, 2), round(c.timing_error_s, 3), round(c.cross_track_m, 3)))
                if not opt.correct_timing or k in busy:
                    continue
                want = speed_correction(c, opt.speed_policy, correcting=correcting[k])
                # The mission's own DO_CHANGE_SPEED at each new item resets the speed.
                leg_changed = st.mission_current != last_leg[k]
                last_leg[k] = st.mission_current
                if want is None:
                    if correcting[k]:
                        # back to the plan's speed for this leg
                        correcting[k] = False
                        last_cmd[k] = None
                        if c.planned_speed_m_s > 0.1:
                            tg.create_task(command(k, c.planned_speed_m_s, t))
                    continue
                # The mission's next DO_CHANGE_SPEED resets the speed: re-send on a new leg.
                if (last_cmd[k] is None or abs(want - last_cmd[k]) > 0.3 or leg_changed):  # type: ignore[operator]
                    correcting[k] = True
                    last_cmd[k] = want
                    tg.create_task(command(k, want, t))
