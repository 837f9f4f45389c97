"""Late departures: vehicles whose plan waits on the ground after the common start.

A vehicle whose plan waits on the ground after t = 0 (both modes) stays there and is told to
take off its takeoff latency before its plan departs (measured on the late departures before it,
else its autopilot's ``takeoff_latency_s``, never more than was measured at the common start:
:func:`takeoff_lead_s`), armed :data:`ARM_LEAD_S` before that (:meth:`LateDepartures.depart`);
where that falls before t = 0 the common start waits for it (:meth:`LateDepartures.pre_start`);
in mission mode its mission starts once it is off the ground, timed to reach the mission's hold
over the pad when that hold ends (on ArduCopter a mission whose hold ends by then takes off with
the others). Once off the ground it is followed (:mod:`gcs.fly.follow`) or flies its mission.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterable

import numpy as np

from gcs.fly.context import FlightContext, FlightMissions
from gcs.fly.follow import TrajectoryFollower, depart_s

#: A planned wait on the ground longer than this makes the vehicle take off when its plan
#: departs rather than with the others (trajectory mode), s: a shorter one the climb absorbs.
LATE_DEPART_S = 1.0
#: A late-departing vehicle arms this long before its plan departs, s.
ARM_LEAD_S = 2.0
#: Height above its pad at which a late-departing vehicle's setpoints take over, m.
LIFTOFF_M = 1.0


def takeoff_lead_s(armed_ahead_s: Iterable[float], at_start_s: Iterable[float],
                   default_s: float) -> float:
    """The takeoff lead of a late departure (armed :data:`ARM_LEAD_S` ahead), s.

    ``armed_ahead_s``: takeoff latencies measured on the late departures before it (armed
    ahead, as it is); ``at_start_s``: those of the vehicles that took off at the common start,
    armed just before the takeoff command, so their spool-up is in the figure (PX4 SIH: 3.8-6.8 s
    there, 1.2-5.6 s armed ahead); ``default_s``: the autopilot's armed-ahead figure
    (:attr:`~gcs.autopilot.Autopilot.takeoff_latency_s`). The median of the armed-ahead
    measurements is preferred, else the default; the common-start median caps it. A vehicle
    that takes off late stands on its pad a little longer, which the plan counts as standing;
    one that takes off early hovers over its pad where the plan has it standing.
    """
    armed = sorted(float(x) for x in armed_ahead_s)
    start = sorted(float(x) for x in at_start_s)
    lead = float(np.median(armed)) if armed else float(default_s)
    return min(lead, float(np.median(start))) if start else lead


class LateDepartures:
    """The late departures of a flight (see the module docstring).

    Parameters
    ----------
    ctx : FlightContext
    missions : FlightMissions
    follower : TrajectoryFollower
        Follows a vehicle once it is off the ground (and says which will).
    """

    def __init__(self, ctx: FlightContext, missions: FlightMissions,
                 follower: TrajectoryFollower):
        self.ctx = ctx
        self.missions = missions
        self.follower = follower
        #: Late departures armed / told to take off (vehicle s) before the common start, or
        #: told to take off since.
        self._armed: set[int] = set()
        self._took_off: dict[int, float] = {}

    def due(self) -> set[int]:
        """Vehicles whose plan waits on the ground after t = 0 (a planned departure delay).

        The planner separates such a vehicle from the others passing over or next to its pad by
        keeping it on the ground (next to an adjacent pad only the margin the ground leaves is
        kept, :mod:`gcs.deconflict.margins`); hovering there at takeoff height instead could put
        it inside their cylinders. So it takes off when its plan departs, in both modes (in
        mission mode its mission then starts at once; the hold over the pad the mission has for
        the wait is released at the planned departure by the conformance loop). Not with
        ``goto_start``: those vehicles are already in the air."""
        f = self.ctx
        if f.opt.goto_start:
            return set()
        return {k for k in range(len(f.links)) if self._leaves_pad_s(k) > LATE_DEPART_S}

    def _pad_hold_end_s(self, k: int) -> float:
        """Plan time at which vehicle ``k``'s mission leaves its hold over the pad at the
        takeoff height (its first leg starts there, from rest on ArduCopter), s."""
        m = self.missions.missions[k]
        return float(self.missions.waypoint_t_s[k][0]) + float(m.items[m.start_seq].param1)

    def _leaves_pad_s(self, k: int) -> float:
        """Plan time until which vehicle ``k`` may stay on its pad, s.

        Until its plan leaves the ground; flying its mission on an autopilot that reaches a
        stop only at rest (ArduCopter), no later than the mission's hold over the pad ends
        either: its first leg starts from rest there, at the takeoff height, at that time. A
        plan whose climb-out slants off the pad leaves the ground after that hold (paper
        crossing: uav2 at 1.7 s, its mission's first leg from 0 s), so such a vehicle takes
        off with the others; timed by its plan's lift-off it left the pad 4.4 s late on
        ArduCopter SITL (a vertical climb of 5 m, then the leg). PX4 passes a hold-free
        waypoint on the fly: its late departures keep the plan's lift-off.
        """
        f = self.ctx
        up = depart_s(f.plans.tracks[k])
        if not self.follower.follows(k) and f.links[k].autopilot.reaches_waypoint_at_rest:
            return min(up, self._pad_hold_end_s(k))
        return up

    def _go_s(self, k: int) -> tuple[float, float, float]:
        """(departure, takeoff lead, plan time of the takeoff command) of late vehicle ``k``, s
        (the command may fall before t = 0: :meth:`pre_start`).

        Following setpoints, the vehicle joins its plan 1 m up: it must be off the ground when
        its plan leaves it. Flying its mission, it must first climb to the mission's hold over
        the pad at the takeoff height and leave it when that hold ends (the mission's own
        timing: its first leg starts there): the lead adds that climb
        (:meth:`~gcs.autopilot.Autopilot.mission_climb_s`: PX4 SIH took 4.8 s from 1 m to
        5.5 m where the takeoff speed said 3.0 s, and left its pad hold 2.2 s late; ArduCopter
        SITL, timed to 1 m up at its plan's lift-off, 2.2 s after its mission's pad hold
        ended, left it 3.8 s late). Arriving early the hold keeps it (the conformance loop
        restarts an ArduCopter hold and ends it at its planned departure); a little late, the
        loop ends it on the climb once within reach of the hold's waypoint.
        """
        f = self.ctx
        plan = f.plans.tracks[k]
        lead = self.takeoff_lead_s(k)
        if f.state.following[k]:
            depart = depart_s(plan)
        else:
            depart = self._pad_hold_end_s(k)
            alt = self.missions.takeoff_alt_m[k]
            firmware = f.links[k].autopilot
            climb = firmware.mission_climb_s(alt - LIFTOFF_M, f.plans.profiles[k])
            # but off the ground no earlier than the plan's own climb allows, or than that
            # climb at the takeoff speed would be (late on the pad is safe, early over it is
            # not: the plan counts it standing there while others pass)
            allowed = max(depart - depart_s(plan),
                          firmware.takeoff_climb_s(alt - LIFTOFF_M, f.plans.profiles[k]))
            lead += min(climb, allowed)
            if firmware.reaches_waypoint_at_rest:
                # and off the ground no later than its plan (the simulator's ten pads: a late
                # departure on its pad while its plan climbed brought a warning)
                lead = max(lead, depart - depart_s(plan) + self.takeoff_lead_s(k))
        return depart, lead, depart - lead

    async def pre_start(self, late) -> None:
        """Hold the common start until the late departures that must arm (:data:`ARM_LEAD_S`
        ahead) or take off (their takeoff lead ahead) before t = 0 have done so.

        A plan departing 1.4 s after the common start on ArduCopter SITL (2.6 s from takeoff
        command to 1 m up, ~2 s to arm) otherwise arms and takes off at t = 0 and starts 3.6 s
        behind its plan. The vehicles already in the air hover at their start points meanwhile.
        """
        f = self.ctx
        go = {k: self._go_s(k)[2] for k in late}
        early = min((g - ARM_LEAD_S for g in go.values()), default=0.0)
        if early >= 0.0:
            return
        t0 = f.fleet.now_s() - early  # the common start to come, vehicle s

        async def until(t_s: float) -> None:
            await f.fleet.sleep(max(t_s - f.fleet.now_s(), 0.0))

        async def one(k: int) -> None:
            if go[k] - ARM_LEAD_S >= 0.0:
                return
            link = f.links[k]
            await until(t0 + go[k] - ARM_LEAD_S)
            await link.action.arm()
            self._armed.add(k)
            if go[k] < 0.0:
                await until(t0 + go[k])
                await self._take_off(k)

        f.log.say("holding the common start "
                  f"{-early:.1f} s for {', '.join(f.links[k].name for k in sorted(go))} to depart")
        async with asyncio.TaskGroup() as tg:
            for k in go:
                tg.create_task(one(k))
        await until(t0)
        # on the clock the caller zeroes now (later than t0 when a takeoff command took long
        # to be accepted: a retried one)
        zero = f.fleet.now_s()
        self._took_off = {k: t - zero for k, t in self._took_off.items()}

    async def _take_off(self, k: int) -> None:
        f = self.ctx
        depart, lead, _ = self._go_s(k)
        f.log.say(f"{f.links[k].name}: departs (plan t = {depart:.1f} s, "
                  f"takeoff {lead:.1f} s early)")
        self._took_off[k] = f.fleet.now_s()
        await f.links[k].action.takeoff(self.follower.start_alt_m(k))

    async def depart(self, k: int) -> None:
        """Vehicle ``k`` waits on the ground until its plan departs, takes off, then follows
        (setpoints, or its mission)."""
        f = self.ctx
        link = f.links[k]
        # The takeoff is commanded early by the time it takes to leave the ground (spool-up,
        # the takeoff mode's ramp), so that the vehicle is off its pad when its plan departs.
        go = max(self._go_s(k)[2], 0.0)
        if k not in self._armed:
            # armed a little ahead: arming and spooling up take time the plan's climb has not
            await f.fleet.wait_for(lambda: f.clock.plan_time_s(k) >= go - ARM_LEAD_S,
                                   what=f"{link.name} arming time",
                                   timeout_s=(f.plans.end_s + f.opt.finish_margin_s)
                                   / f.fleet.time_scale, vehicle=link.name)
            await link.action.arm()
        if k not in self._took_off:
            await f.fleet.wait_for(lambda: f.clock.plan_time_s(k) >= go,
                                   what=f"{link.name} departure time",
                                   timeout_s=(ARM_LEAD_S + 1.0) / max(f.clock.pace.rate, 0.1),
                                   vehicle=link.name)
            await self._take_off(k)
        # The setpoints take over as soon as it is off the ground: the takeoff mode's own
        # climb (and the wait for it to settle) would leave it seconds behind its plan.
        await f.fleet.wait_for(
            lambda: link.telemetry.state.in_air and link.telemetry.state.rel_alt_m >= LIFTOFF_M,
            what=f"{link.name} off the ground",
            timeout_s=f.opt.airborne_timeout_s / f.fleet.time_scale, vehicle=link.name)
        # measured, it leads the later departures' takeoffs (and is in the report)
        latency = f.fleet.now_s() - self._took_off[k]
        f.state.takeoff_latency_armed_s.setdefault(k, latency)
        f.log.note(k, f"off the ground {latency:.1f} s after its takeoff command "
                      f"(plan t = {f.clock.plan_time_s(k):.1f} s, "
                      f"departs {self._go_s(k)[0]:.1f} s)")
        f.state.departed.add(k)
        if not f.state.following[k]:
            await link.mission.start()  # current item = start_seq was set at the common start
            return
        await link.offboard.start(*self.follower.setpoint_now(k))
        await self.follower.follow(k)

    def takeoff_lead_s(self, k: int) -> float:
        """How long before its departure vehicle ``k`` is told to take off, s
        (:func:`takeoff_lead_s` of the latencies measured so far)."""
        f = self.ctx
        return takeoff_lead_s(f.state.takeoff_latency_armed_s.values(),
                              f.state.takeoff_latency_s.values(),
                              f.links[k].autopilot.takeoff_latency_s)
