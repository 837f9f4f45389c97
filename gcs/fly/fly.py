"""Fly a plan together: check, upload, ready, take off, common start, fly, land, report.

:class:`Flight` runs the phases in order, each a function over the flight's
:class:`~gcs.fly.context.FlightContext` (or the few parts of it the phase uses):

1. :func:`gcs.fly.preflight.check`: every vehicle has a position and stands at its plan's
   first point.
2. :func:`gcs.fly.preflight.prepare` + :func:`gcs.fly.preflight.upload`: each vehicle's mission
   is encoded, uploaded and read back exactly as its autopilot keeps it (it is the fallback in
   trajectory mode); with ``goto_start`` the upload waits until the vehicles are at their start
   points (:func:`gcs.fly.gotostart.goto_start`).
3. :func:`gcs.fly.preflight.ready`: wait, with progress and a deadline, until every vehicle is
   armable.
4. :func:`gcs.fly.startup.takeoff`: arm and take off all over their first points; wait until
   airborne (a vehicle whose plan waits on the ground takes off when it departs, in both
   modes).
5. :func:`gcs.fly.startup.start`: one common instant becomes t = 0 of the plan's shared clock.
6. :func:`gcs.fly.airborne.fly`: each vehicle follows its plan (below), the separation monitor
   runs on every telemetry tick, conformance at ``conformance_hz``; ends when every vehicle has
   finished, or at the deadline.
7. :func:`gcs.fly.airborne.land_all`: whatever is still in the air lands (or returns).
8. :meth:`Flight.result`: the :class:`~gcs.fly.records.FlightResult`.

Two ways to follow the plan (``follow``):

- ``trajectory``: gcs plays each planned trajectory as setpoints on the shared clock (PX4
  offboard, ArduPilot GUIDED, through MAVSDK Offboard): :mod:`gcs.fly.follow` (setpoints, late
  departures, the follow loop, the fall back to the mission when a link drops).
- ``mission``: the uploaded missions in AUTO; every vehicle gets "current item = start_seq" and
  "start mission" at t = 0, each leg's DO_CHANGE_SPEED gives the planned timing, and the
  conformance loop (:mod:`gcs.fly.conformance_loop`, which also samples the timing and 4D error
  of every vehicle in both modes) sends a speed command when a vehicle is behind or ahead.

The monitor's holds, resumes and escapes are :mod:`gcs.fly.actions`.

Failures: anything that goes wrong after a vehicle has left the ground lands the vehicles in the
air and raises :class:`~gcs.fly.airborne.FlightAborted` naming the vehicle (one line, exit 2) —
never a raw exception group.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import numpy as np

from gcs.core.limits import Kinematics
from gcs.core.trajectory import Trajectory
from gcs.errors import GcsError, InputError
from gcs.export.bundle import PlanBundle
from gcs.fly import airborne, preflight, startup
from gcs.fly.actions import FlightActions
from gcs.fly.context import (
    FleetState,
    FlightContext,
    FlightLog,
    FlightMissions,
    FlightPlans,
    PlanClock,
)
from gcs.fly.departure import LateDepartures
from gcs.fly.follow import TrajectoryFollower
from gcs.fly.gotostart import goto_start
from gcs.fly.monitor import Monitor
from gcs.fly.options import FlyOptions
from gcs.fly.pace import Pace, PaceLaw, pace_law
from gcs.fly.records import FlightResult, VehicleRecord
from gcs.fly.separation import Thresholds
from gcs.fly.truth import TruthTracker


class Flight:
    """One flight of a loaded plan on a connected fleet: the phases in order (see the module
    docstring).

    Parameters
    ----------
    fleet : LinkFleet
        Connected; vehicle k flies plan vehicle k.
    bundle : PlanBundle
        The plan: its vehicles (track, priority, missions, profile), separation, margins and
        timing tolerance.
    options : FlyOptions
    progress : callable, optional
        ``progress(text)`` for phases and long waits.
    on_tick : callable, optional
        ``on_tick(assessment, ctx)`` after every monitor tick (the live view).
    truth : callable, optional
        Returns true ENU positions (N, 3) in the plan's frame, for the truth statistics.
    """

    def __init__(self, fleet, bundle: PlanBundle, options: FlyOptions | None = None, *,
                 progress: Callable[[str], None] | None = None,
                 on_tick: Callable | None = None,
                 truth: Callable[[], np.ndarray] | None = None):
        opt = self.opt = options or FlyOptions()
        self.bundle = bundle
        self.on_tick = on_tick
        self.truth = truth
        planned = list(bundle.vehicles)
        links = list(fleet.links)
        if len(links) != len(planned):
            raise InputError(f"the plan has {len(planned)} vehicles but {len(links)} "
                             "are connected (vehicle k of the plan flies on the k-th endpoint)")
        for link, pv in zip(links, planned, strict=True):
            link.name = pv.name
        names = [pv.name for pv in planned]
        origin = planned[0].track.origin
        tracks = [pv.track.in_frame(origin) for pv in planned]
        plans = FlightPlans(names, origin, tracks, [pv.profile for pv in planned],
                            bundle.separation, bundle.margins, bundle.timing_tolerance_s)
        # one vehicle has no relative timing to keep: its plan clock never waits
        pace = Pace(_pace_law(plans, opt) if opt.pace == "auto" and len(links) > 1 else None)
        clock = PlanClock(fleet, pace, len(links))
        self.th = opt.thresholds or Thresholds(separation=bundle.separation)
        self.rank = np.argsort(np.argsort([pv.priority for pv in planned]))
        self.ctx = FlightContext(
            links=links, fleet=fleet, clock=clock, plans=plans,
            state=FleetState(following=[False] * len(links)),
            records=[VehicleRecord(pv.name, link.system_id, link.autopilot.name)
                     for link, pv in zip(links, planned, strict=True)],
            log=FlightLog(progress or (lambda text: None), links, clock.clock_s), opt=opt)
        self.actions = FlightActions(self.ctx)
        self.missions: FlightMissions | None = None
        self.monitor: Monitor | None = None
        self.truth_tracker: TruthTracker | None = None
        self.completed = False
        self.start_unix_s: float | None = None
        #: Fleet start-up times, wall s (FlightResult.startup).
        self.startup: dict = {}

    async def run(self) -> FlightResult:
        """All phases in order; returns the result (a failure in the air raises FlightAborted)."""
        ctx, opt, say = self.ctx, self.opt, self.ctx.log.say
        await preflight.check(ctx)
        missions = self.missions = preflight.prepare(
            ctx.links, self.bundle.vehicles, opt, written_end=self.bundle.end)
        follower = TrajectoryFollower(ctx, missions)
        departures = LateDepartures(ctx, missions, follower)
        ctx.state.late = departures.due()
        if not opt.goto_start:
            await preflight.upload(ctx.links, missions, concurrency=opt.upload_concurrency,
                                   say=say)
        self.startup["ready_s"] = await preflight.ready(ctx.links, ctx.records,
                                                        timeout_s=opt.ready_timeout_s, say=say)
        try:
            try:
                self.startup["arm_to_all_airborne_s"] = await startup.takeoff(ctx, missions,
                                                                              follower)
                if opt.goto_start:
                    # Uploaded once there: PX4 refuses to arm with a mission whose takeoff is
                    # far from where it stands (seen on PX4 SIH after a recorded flight).
                    await goto_start(ctx.links, ctx.fleet, ctx.plans, missions.takeoff_alt_m,
                                     say)
                    await preflight.upload(ctx.links, missions,
                                           concurrency=opt.upload_concurrency, say=say)
                self.start_unix_s = await startup.start(ctx, missions, follower, departures)
                await self._fly(missions, follower, departures)
            except (GcsError, ExceptionGroup) as e:
                # a failure in any phase's task group is that failure, in one line
                await airborne.abort(ctx.links, airborne.the_error(e), end=opt.end, say=say)
            await airborne.land_all(ctx.links, end=opt.end, say=say)
        finally:
            # The setpoint-loss parameters were for this flight only: once every vehicle is
            # told to land, the vehicles get the user's values back.
            await airborne.restore_params(ctx.links)
        return self.result()

    async def _fly(self, missions: FlightMissions, follower: TrajectoryFollower,
                   departures: LateDepartures) -> None:
        """The flight in the air, under the monitor (and the truth tracker, if any)."""
        ctx = self.ctx
        self.monitor = airborne.watch(ctx, self.actions, self.th, [int(r) for r in self.rank])
        if self.truth is not None:
            self.truth_tracker = TruthTracker(ctx.plans.names, self.truth, ctx.plans.separation)
        self.completed = await airborne.fly(ctx, missions, follower, departures, self.actions,
                                            self.monitor, truth=self.truth_tracker,
                                            on_tick=self._tick)

    def _tick(self, a) -> None:
        if self.on_tick is not None:
            assert self.missions is not None  # the missions fly
            self.on_tick(a, {"t_s": self.ctx.clock.clock_s(), "records": self.ctx.records,
                             "monitor": self.monitor, "links": self.ctx.links,
                             "missions": self.missions.missions})

    def result(self) -> FlightResult:
        """What the flight did, so far."""
        ctx = self.ctx
        now = asyncio.get_running_loop().time()
        events = sorted((t, x.name, text)
                        for x in ctx.links for t, text in x.telemetry.state.events)
        mon = self.monitor
        tt = self.truth_tracker
        return FlightResult(
            vehicles=ctx.records, pairs=mon.flown.report() if mon else [],
            log=mon.log if mon else [], separation=ctx.plans.separation,
            duration_s=ctx.clock.clock_s(), completed=self.completed,
            monitor_ticks=mon.ticks if mon else 0,
            truth_pairs=tt.report() if tt else None, truth_tracks=tt.tracks if tt else None,
            events=[{"t_wall_ago_s": round(now - t, 2), "vehicle": v, "event": e}
                    for t, v, e in events],
            start_unix_s=self.start_unix_s, pace=ctx.clock.pace.report(),
            startup=dict(self.startup))


def _pace_law(plans: FlightPlans, opt: FlyOptions) -> PaceLaw:
    """The pace law of ``plans``: their timing tolerance, the fastest planned speed, the
    lowest horizontal acceleration and speed of their vehicle profiles (without profiles:
    :class:`~gcs.core.limits.Kinematics`' acceleration, no giving back)."""
    profiles = [p for p in plans.profiles if p is not None]
    accels = [p.accel_h_m_s2 for p in profiles]
    speeds = [p.speed_h_m_s for p in profiles]
    speed = max((_fastest_m_s(p) for p in plans.tracks if len(p) > 1), default=1.0)
    return pace_law(plans.timing_tolerance_s, max_speed_m_s=speed,
                    accel_h_m_s2=min(accels, default=Kinematics().accel_h_m_s2),
                    min_rate=opt.pace_min_rate, max_rate=opt.pace_max_rate,
                    profile_speed_h_m_s=min(speeds) if speeds else None)


def _fastest_m_s(track: Trajectory) -> float:
    """The track's fastest horizontal segment speed, m/s."""
    return float(np.hypot(*np.asarray(track.segment_velocity_m_s())[:, :2].T).max())


async def fly_plan(fleet, bundle: PlanBundle, options: FlyOptions | None = None, *,
                   progress: Callable[[str], None] | None = None, on_tick: Callable | None = None,
                   truth: Callable[[], np.ndarray] | None = None) -> FlightResult:
    """Fly a loaded plan (``gcs.export.load_plan_dir``) on a connected fleet: :meth:`Flight.run`."""
    return await Flight(fleet, bundle, options, progress=progress, on_tick=on_tick,
                        truth=truth).run()
