"""The phases of a flight in the air: fly the plans under the monitor, land, abort.

- :func:`watch`: the separation monitor of a flight, with the plans' intent (a vehicle counts
  as flying its plan within :func:`conformance_bound`);
- :func:`fly`: each vehicle follows its plan (setpoints from the follower, or its mission), the
  monitor runs on every telemetry tick, the conformance loop at ``conformance_hz``, the truth
  sampler where there is one; ends when every vehicle has finished, or at the deadline;
- :func:`land_all`: whatever is still in the air lands (or returns);
- :func:`abort`: something failed with vehicles in the air: those land, then one line
  (:class:`FlightAborted`) names the vehicle — never a raw exception group.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
from collections.abc import Awaitable, Callable, Sequence
from typing import NoReturn

import numpy as np

from gcs.core.limits import Margins
from gcs.errors import GcsError, VehicleError, VehicleTimeout
from gcs.fly.actions import FlightActions
from gcs.fly.conformance import ConformanceBound
from gcs.fly.conformance_loop import conformance_loop
from gcs.fly.context import FlightContext, FlightMissions
from gcs.fly.departure import LateDepartures
from gcs.fly.follow import TrajectoryFollower
from gcs.fly.intent import PlanIntent
from gcs.fly.monitor import Monitor
from gcs.fly.options import FlyOptions
from gcs.fly.separation import Thresholds
from gcs.fly.startup import no_setpoints
from gcs.fly.truth import TruthTracker, sample_truth
from gcs.link import VehicleLink
from gcs.link.retry import each

log = logging.getLogger(__name__)

#: Wall-clock cap on monitor ticks per second (a SITL at a speedup would otherwise ask for its
#: speedup times more, and starve MAVSDK's callback thread of the GIL).
MONITOR_MAX_HZ = 25.0


class FlightAborted(VehicleError):
    """The flight could not go on; the vehicles in the air were landed or held."""


def watch(ctx: FlightContext, actions: FlightActions, thresholds: Thresholds,
          rank: Sequence[int]) -> Monitor:
    """The flight's separation monitor (acting through ``actions``, ``rank``: each vehicle's
    priority rank), with the plans' intent unless ``use_intent`` is off; from now on the notes
    of ``ctx.log`` go to its log too."""
    monitor: Monitor | None = None

    def held(k: int) -> bool:
        return monitor is not None and k in monitor.held

    intent = (PlanIntent(ctx.plans.tracks, plan_time_s=ctx.clock.plan_time_s, held=held,
                         thresholds=thresholds,
                         bound=lambda: conformance_bound(ctx.links, ctx.plans.margins,
                                                         ctx.plans.timing_tolerance_s, ctx.opt),
                         clock_s=ctx.clock.clock_s)
              if ctx.opt.use_intent else None)
    monitor = Monitor(
        ctx.links, ctx.plans.origin, thresholds, ctx.fleet.age_s, ctx.clock.clock_s,
        actions=actions, intent=intent, policy=dict(ctx.opt.actions), rank=list(rank),
        resume_clear_s=ctx.opt.resume_clear_s)
    ctx.log.entries = monitor.log
    return monitor


def conformance_bound(links: Sequence[VehicleLink], margins: Margins,
                      timing_tolerance_s: float, opt: FlyOptions) -> ConformanceBound:
    """What counts as flying the plan, per vehicle: the plan's ``margins`` (m) and
    ``timing_tolerance_s`` (s) widened by each vehicle's reported position accuracy
    (:meth:`ConformanceBound.from_plan`); ``intent_cross_track_m`` / ``intent_timing_s`` fix
    the horizontal bound / the timing one instead."""
    b = ConformanceBound.from_plan(
        margins, timing_tolerance_s,
        accuracy_h_m=np.array([x.telemetry.state.pos_accuracy_h_m for x in links]),
        accuracy_v_m=np.array([x.telemetry.state.pos_accuracy_v_m for x in links]))
    if opt.intent_cross_track_m is None and opt.intent_timing_s is None:
        return b
    return dataclasses.replace(
        b, cross_track_h_m=opt.intent_cross_track_m or b.cross_track_h_m,
        timing_s=opt.intent_timing_s or b.timing_s)


async def fly(ctx: FlightContext, missions: FlightMissions, follower: TrajectoryFollower,
              departures: LateDepartures, actions: FlightActions, monitor: Monitor, *,
              truth: TruthTracker | None = None, on_tick: Callable | None = None) -> bool:
    """Follow the plans under ``monitor`` until all have finished (returns True) or the
    deadline (False); a failure raises its task group's exception group (the caller reads
    it with :func:`the_error`)."""
    completed = False
    async with asyncio.TaskGroup() as tg:
        actions.tg = tg
        loops = [tg.create_task(monitor.run(on_tick=on_tick, max_rate_hz=MONITOR_MAX_HZ)),
                 tg.create_task(conformance_loop(ctx, missions, follower,
                                                 lambda k: k in monitor.held))]
        if truth is not None:
            loops.append(tg.create_task(sample_truth(truth, ctx.links, ctx.clock.clock_s,
                                                     ctx.fleet.sleep)))
        for k in range(len(ctx.links)):
            if k in ctx.state.late:
                loops.append(tg.create_task(_own(ctx, follower, k, departures.depart(k))))
            elif ctx.state.following[k]:
                loops.append(tg.create_task(_own(ctx, follower, k, follower.follow(k))))
        # the pace may stretch the plan up to 1 / min_rate
        law = ctx.clock.pace.law
        stretch = 1.0 if law is None else 1.0 / law.min_rate
        try:
            await ctx.fleet.wait_for(
                lambda: all_done(ctx, missions), what="all vehicles finished",
                timeout_s=(ctx.plans.end_s * stretch + ctx.opt.finish_margin_s)
                / ctx.fleet.time_scale)
            completed = True
        except VehicleTimeout as e:
            ctx.log.say(f"deadline: {e}")
        finally:
            # The flight is over: commands still being retried are not wanted any more.
            for t in [*loops, *actions.pending]:
                t.cancel()
    actions.tg = None
    return completed


async def _own(ctx: FlightContext, follower: TrajectoryFollower, k: int,
               follow: Awaitable[None]) -> None:
    """Vehicle ``k``'s setpoint follower; a failure of its own (setpoints refused, no local
    frame) hands it to its uploaded mission, or lands it if that fails too, while the
    other vehicles go on."""
    link = ctx.links[k]
    try:
        await follow
    except GcsError as e:
        no_setpoints(ctx.log, k, e)
        try:
            await follower.to_mission(k)
        except GcsError as e2:
            ctx.log.say(f"{link.name}: {e2.problem}: landing it")
            ctx.log.note(k, f"mission could not take over ({e2}): landing")
            ctx.state.following[k] = False
            with contextlib.suppress(GcsError):
                await link.action.land()


def all_done(ctx: FlightContext, missions: FlightMissions) -> bool:
    """Every vehicle has finished its plan (and landed, with ``end`` = land); marks each
    record ``finished`` as it is."""
    out = True
    for k, link in enumerate(ctx.links):
        st = link.telemetry.state
        rec = ctx.records[k]
        if not rec.finished and not ctx.state.following[k]:
            fin = link.autopilot.mission_finished(st.mission_current, st.mission_total,
                                                  len(missions.items[k]))
            begun = k not in ctx.state.late or k in ctx.state.departed
            if fin or (not st.in_air and ctx.clock.clock_s() > 2.0 and begun):
                rec.finished = True
        landed = not st.in_air or not st.armed
        out = out and rec.finished and (landed or ctx.opt.end != "land")
    return out


async def land_all(links: Sequence[VehicleLink], *, end: str,
                   say: Callable[[str], None]) -> None:
    """Land (``end`` = ``"land"``) or return whatever is still in the air."""
    still = [x for x in links if x.telemetry.state.in_air and x.telemetry.state.link_alive]
    if not still:
        return
    say(f"sending {len(still)} vehicle(s) to {end}")

    async def down(link: VehicleLink) -> None:
        try:
            await (link.action.land() if end == "land" else link.action.return_to_launch())
        except GcsError as e:
            log.warning("%s", e)

    await each(still, down)


async def abort(links: Sequence[VehicleLink], e: GcsError, *, end: str,
                say: Callable[[str], None]) -> NoReturn:
    """Something failed with vehicles in the air: land those, then one line naming it."""
    up = [x for x in links if x.telemetry.state.in_air or x.telemetry.state.armed]
    if up:
        say(f"aborting ({e}): landing {', '.join(x.name for x in up)}")
        await land_all(links, end=end, say=say)
    raise FlightAborted(e.vehicle or "fleet",
                        f"{e.problem} (flight aborted, vehicles in the air landed)") from e


async def restore_params(links: Sequence[VehicleLink]) -> None:
    """Every vehicle's changed parameters back, bounded in time, never raising."""
    try:
        async with asyncio.timeout(10.0):
            await each(links, lambda x: x.param.restore())
    except (GcsError, TimeoutError) as e:
        log.warning("restoring parameters: %s", e)


def the_error(e: GcsError | ExceptionGroup) -> GcsError:
    """The failure ``e`` stands for: itself, or the first error of an exception group (nested
    or not) of GcsErrors. A group holding anything else is a fault of gcs: it is raised."""
    if isinstance(e, GcsError):
        return e
    gcs_errors, others = e.split(GcsError)
    if others is not None or gcs_errors is None:
        raise e
    first: BaseException = gcs_errors
    while isinstance(first, BaseExceptionGroup):
        first = first.exceptions[0]
    assert isinstance(first, GcsError)
    return first
