"""The phases of a flight from arming to the common start: take off, start.

- :func:`takeoff`: arm and take off all over their first points; wait until airborne (a vehicle
  whose plan waits on the ground takes off when it departs, in both modes:
  :mod:`gcs.fly.departure`);
- :func:`start`: one common instant becomes t = 0 of the plan's shared clock; setpoints or
  missions start together (missions of autopilots slow to get going a little before).
"""

from __future__ import annotations

import asyncio
import time

from gcs.core.limits import is_airborne
from gcs.errors import GcsError, VehicleError
from gcs.fly.context import FlightContext, FlightLog, FlightMissions
from gcs.fly.departure import LIFTOFF_M, LateDepartures
from gcs.fly.follow import TrajectoryFollower
from gcs.fly.gotostart import layers
from gcs.link import VehicleLink
from gcs.link.retry import each

#: The startup times (wall s) of one vehicle, from arming to takeoff altitude.
STARTUP_STEPS = ("arm_s", "takeoff_cmd_s", "liftoff_s", "climb_s")


async def takeoff(ctx: FlightContext, missions: FlightMissions,
                  follower: TrajectoryFollower) -> float:
    """Arm and take off every vehicle but the late departures; wait until all are airborne at
    takeoff height; returns how long that took from the first arm command, wall s."""
    say = ctx.log.say
    say("arming and taking off")
    late = ctx.state.late
    alts = (layers(missions.takeoff_alt_m, ctx.plans.separation.v_m) if ctx.opt.goto_start
            else [follower.start_alt_m(k) for k in range(len(ctx.links))])
    now = [x for k, x in enumerate(ctx.links) if k not in late]
    if late:
        say("on the ground until their plans depart: "
            + ", ".join(ctx.links[k].name for k in sorted(late)))

    loop = asyncio.get_running_loop()
    t_arm = loop.time()
    await each(now, lambda link: _up(ctx, link, alts[ctx.links.index(link)]))
    timeout_s = ctx.opt.airborne_timeout_s / ctx.fleet.time_scale
    await ctx.fleet.wait_for(
        lambda: all(is_airborne(x.telemetry.state.in_air, x.telemetry.state.rel_alt_m, alts[k])
                    for k, x in enumerate(ctx.links) if k not in late),
        what="all vehicles airborne at takeoff altitude", timeout_s=timeout_s)
    arm_to_all_airborne_s = round(loop.time() - t_arm, 2)
    slow = max(now, key=lambda x: sum(ctx.records[ctx.links.index(x)].startup.get(p, 0.0)
                                      for p in STARTUP_STEPS), default=None)
    if slow is not None:
        t = ctx.records[ctx.links.index(slow)].startup
        say(f"arm -> all airborne {arm_to_all_airborne_s:g} s; slowest "
            f"{slow.name}: arm {t.get('arm_s')} s, takeoff command "
            f"{t.get('takeoff_cmd_s')} s, lift-off {t.get('liftoff_s')} s, climb "
            f"{t.get('climb_s')} s")
    # Let the climb settle: the takeoff mode holds once at altitude.
    await ctx.fleet.sleep(1.0)
    say("all airborne: common start")
    return arm_to_all_airborne_s


async def _up(ctx: FlightContext, link: VehicleLink, alt_m: float) -> None:
    """Arm ``link``'s vehicle, take it off to ``alt_m`` above home and wait until it is there;
    its record's startup times and its takeoff latency say how long each step took."""
    loop = asyncio.get_running_loop()
    k = ctx.links.index(link)
    fleet = ctx.fleet
    times = ctx.records[k].startup
    timeout_s = ctx.opt.airborne_timeout_s / fleet.time_scale
    w0 = loop.time()
    await link.action.arm()
    w1 = loop.time()
    times["arm_s"] = round(w1 - w0, 2)
    t0 = fleet.now_s()
    await link.action.takeoff(alt_m)
    w2 = loop.time()
    times["takeoff_cmd_s"] = round(w2 - w1, 2)
    # what a late departure's takeoff must lead its plan by (TrajectoryFollower)
    await fleet.wait_for(
        lambda: link.telemetry.state.in_air
        and link.telemetry.state.rel_alt_m >= min(LIFTOFF_M, 0.5 * alt_m),
        what=f"{link.name} off the ground", vehicle=link.name, timeout_s=timeout_s)
    ctx.state.takeoff_latency_s[k] = fleet.now_s() - t0
    w3 = loop.time()
    times["liftoff_s"] = round(w3 - w2, 2)
    await fleet.wait_for(
        lambda: is_airborne(link.telemetry.state.in_air, link.telemetry.state.rel_alt_m, alt_m),
        what=f"{link.name} at takeoff altitude", vehicle=link.name, timeout_s=timeout_s)
    times["climb_s"] = round(loop.time() - w3, 2)


async def start(ctx: FlightContext, missions: FlightMissions, follower: TrajectoryFollower,
                departures: LateDepartures) -> float:
    """t = 0 of the shared clock: setpoints or missions start together; returns the wall
    clock's time (Unix s) of t = 0."""
    links, state = ctx.links, ctx.state
    want = ctx.opt.follow == "trajectory"
    state.following[:] = [want and link.offboard.supported for link in links]
    for k, rec in enumerate(ctx.records):
        rec.follow = "trajectory" if state.following[k] else "mission"
    mission_links = [x for k, x in enumerate(links) if not state.following[k]]
    await each(mission_links, lambda x: x.mission.set_current_item(
        missions.missions[links.index(x)].start_seq))
    # late departures that must arm or take off before t = 0 (the others hover meanwhile)
    await departures.pre_start(state.late)
    early = await _start_missions_early(ctx)
    ctx.clock.start()
    start_unix_s = time.time()

    following = [x for k, x in enumerate(links) if state.following[k]]
    await each(following, lambda x: x.param.configure_setpoint_loss())

    async def go(link: VehicleLink) -> None:
        k = links.index(link)
        if k in early:
            return  # started ahead of t = 0
        if k in state.late:
            return  # it takes off when its plan departs (LateDepartures.depart)
        if state.following[k]:
            try:
                await link.offboard.start(*follower.setpoint_now(k))
                return
            except VehicleError as e:
                # that vehicle alone flies its uploaded mission; the others follow
                no_setpoints(ctx.log, k, e)
                state.following[k] = False
                ctx.records[k].follow = "mission"
                await link.mission.set_current_item(missions.missions[k].start_seq)
        await link.mission.start()

    await each(links, go)
    return start_unix_s


async def _start_missions_early(ctx: FlightContext) -> set[int]:
    """Start the missions of autopilots that take a while to get going
    (:attr:`~gcs.autopilot.Autopilot.mission_start_latency_s`) that much before t = 0, so
    that they leave their start points when their plans do; returns those vehicles."""
    links, state, fleet = ctx.links, ctx.state, ctx.fleet
    lead = {k: float(x.autopilot.mission_start_latency_s)
            for k, x in enumerate(links)
            if not state.following[k] and k not in state.late}
    lead = {k: v for k, v in lead.items() if v > 0}
    if not lead:
        return set()
    t0 = fleet.now_s() + max(lead.values())  # the common start to come

    async def one(k: int) -> None:
        await fleet.sleep(max(t0 - lead[k] - fleet.now_s(), 0.0))
        await links[k].mission.start()

    async with asyncio.TaskGroup() as tg:
        for k in lead:
            tg.create_task(one(k))
    await fleet.sleep(max(t0 - fleet.now_s(), 0.0))
    return set(lead)


def no_setpoints(log: FlightLog, k: int, e: GcsError) -> None:
    """Say once, and note in the report, why vehicle ``k`` flies its mission instead."""
    log.say(f"{log.name(k)}: {e.problem}: flying its mission instead")
    log.note(k, f"cannot follow setpoints ({e.problem})")
