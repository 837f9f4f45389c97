"""The trajectory follower: ``gcs fly --follow trajectory``, one vehicle at a time.

gcs plays each vehicle's planned 4D trajectory as position + velocity setpoints at
``FlyOptions.setpoint_hz`` on the shared plan clock (PX4 offboard, ArduPilot GUIDED, through the
link's setpoint calls). :class:`TrajectoryFollower` holds what that takes:

- :meth:`~TrajectoryFollower.setpoint`: the plan's position and velocity at a plan time (held
  vehicles get zero velocity, an escape's offset moves the point, never below takeoff height
  over the pad before the plan is airborne);
- late departures: a vehicle whose plan waits on the ground after t = 0 stays there and is
  told to take off its takeoff latency before its plan departs (measured on the vehicles that
  took off at the common start, else its autopilot's ``takeoff_latency_s``), armed
  :data:`ARM_LEAD_S` before that (:meth:`~TrajectoryFollower.depart_late`);
- :meth:`~TrajectoryFollower.follow`: the setpoint loop until the plan's final descent, then,
  once the vehicle is at the plan's last airborne point (or a deadline), land (or return);
- setpoint velocities are the plan's times the fleet pace's rate (:mod:`gcs.fly.pace`);
- :meth:`~TrajectoryFollower.fall_back`: a vehicle whose link drops is left to its autopilot's
  setpoint-loss failsafe and, once the link is back, flies the rest of its uploaded mission
  from the leg it should be on.

The plan-shape helpers (:func:`first_air_s`, :func:`air_end_s`, :func:`depart_s`) are pure.
"""

from __future__ import annotations

import asyncio
import logging
from typing import TYPE_CHECKING

import numpy as np

from gcs.autopilot import MAV_CMD
from gcs.core.trajectory import Trajectory, enu_to_geodetic
from gcs.errors import GcsError

if TYPE_CHECKING:
    from gcs.fly.fly import Flight

log = logging.getLogger(__name__)

#: Wall-clock cap on setpoints per second (a SITL at a speedup would otherwise ask for its
#: speedup times more, and starve MAVSDK's callback thread of the GIL).
SETPOINT_MAX_WALL_HZ = 50.0
#: A plan still this low above its pad is on the ground (not yet departed), m.
GROUND_M = 0.2
#: A planned wait on the ground longer than this makes the vehicle take off when its plan
#: departs rather than with the others (trajectory mode), s: a shorter one the climb absorbs.
LATE_DEPART_S = 1.0
#: A late-departing vehicle arms this long before its plan departs, s.
ARM_LEAD_S = 2.0
#: Height above its pad at which a late-departing vehicle's setpoints take over, m.
LIFTOFF_M = 1.0
#: At its plan's end a vehicle is landed once this close to the plan's last airborne point
#: (horizontally and vertically), m ...
END_NEAR_M = 1.5
#: ... or this long (vehicle s) after its plan's clock reached that point.
END_DEADLINE_S = 15.0


def _height_above_pad_m(plan: Trajectory) -> np.ndarray:
    return np.asarray(plan.enu_m)[:, 2] - plan.enu_m[0][2]


def first_air_s(plan: Trajectory, takeoff_alt_m: float) -> float:
    """Plan time of the plan's first point at (about) takeoff height above its pad, s."""
    up = np.flatnonzero(_height_above_pad_m(plan) >= takeoff_alt_m - 0.5)
    return float(plan.t_s[up[0]]) if up.size else plan.end_s


def air_end_s(plan: Trajectory, takeoff_alt_m: float) -> float:
    """Plan time of the last point before the plan's final descent, s."""
    up = np.flatnonzero(_height_above_pad_m(plan) >= 0.5 * takeoff_alt_m)
    return float(plan.t_s[up[-1]]) if up.size else plan.end_s


def depart_s(plan: Trajectory) -> float:
    """Plan time at which the plan leaves the ground (0: at once), s."""
    up = np.flatnonzero(_height_above_pad_m(plan) > GROUND_M)
    return float(plan.t_s[max(up[0] - 1, 0)]) if up.size else 0.0


class TrajectoryFollower:
    """Setpoints from the plans of a :class:`~gcs.fly.fly.Flight` (see module docstring)."""

    def __init__(self, flight: Flight):
        self.flight = flight

    def first_air_s(self, k: int) -> float:
        return first_air_s(self.flight.plans[k], self.flight.takeoff_alt_m[k])

    def setpoint(self, k: int, t_s: float):
        """Geodetic position and NED velocity of vehicle ``k``'s plan at plan time ``t_s``."""
        f = self.flight
        plan = f.plans[k]
        t = float(np.clip(t_s, plan.start_s, plan.end_s))
        pos = np.asarray(plan.position_at(t), float).copy()
        held = k in f.actions.held_at
        seg = np.searchsorted(plan.t_s, t, side="right") - 1
        # the plan's velocity at the fleet pace's rate (plan seconds per flight second)
        vel = np.zeros(3) if held or t_s >= plan.end_s else \
            np.asarray(plan.segment_velocity_m_s()[min(seg, len(plan) - 2)], float) \
            * f.pace.rate
        # The takeoff already climbed: never below takeoff height over the pad.
        floor = float(plan.enu_m[0][2]) + f.takeoff_alt_m[k]
        if pos[2] < floor and t <= self.first_air_s(k):
            pos[2], vel[2] = floor, 0.0
        if k in f.actions.escape_offset:
            pos = pos + f.actions.escape_offset[k]
        lat, lon, alt = enu_to_geodetic(pos, f.origin)
        return (float(lat), float(lon), float(alt)), (float(vel[1]), float(vel[0]),
                                                      float(-vel[2]))

    def late_departures(self) -> set[int]:
        """Vehicles whose plan waits on the ground after t = 0 (a planned departure delay).

        The planner separates such a vehicle from the others passing over or next to its pad by
        keeping it on the ground; hovering there at takeoff height instead could put it inside
        their cylinders. In trajectory mode it therefore takes off when its plan departs. A
        mission has its wait as a hold over the pad (``gcs.export.mission``), so mission mode
        (and a vehicle without setpoints, or ``goto_start``) takes off with the others."""
        f = self.flight
        if f.opt.follow != "trajectory" or f.opt.goto_start:
            return set()
        return {k for k, link in enumerate(f.links)
                if link.supports_setpoints and depart_s(f.plans[k]) > LATE_DEPART_S}

    async def depart_late(self, k: int) -> None:
        """Vehicle ``k`` waits on the ground until its plan departs, takes off, then follows."""
        f = self.flight
        link = f.links[k]
        depart = depart_s(f.plans[k])
        # The takeoff is commanded early by the time it takes to leave the ground (spool-up,
        # the takeoff mode's ramp), so that the vehicle is off its pad when its plan departs.
        lead = self.takeoff_lead_s(k)
        go = max(depart - lead, 0.0)
        # armed a little ahead: arming and spooling up take time the plan's climb does not have
        await f.fleet.wait_for(lambda: f.plan_time_s(k) >= go - ARM_LEAD_S,
                               what=f"{link.name} arming time",
                               timeout_s=(f.end_s + f.opt.finish_margin_s)
                               / f.fleet.time_scale, vehicle=link.name)
        await link.arm()
        await f.fleet.wait_for(lambda: f.plan_time_s(k) >= go,
                               what=f"{link.name} departure time",
                               timeout_s=(ARM_LEAD_S + 1.0) / max(f.pace.rate, 0.1),
                               vehicle=link.name)
        f.say(f"{link.name}: departs (plan t = {depart:.1f} s, takeoff {lead:.1f} s early)")
        await link.takeoff(f.takeoff_alt_m[k])
        # The setpoints take over as soon as it is off the ground: the takeoff mode's own
        # climb (and the wait for it to settle) would leave it seconds behind its plan.
        await f.fleet.wait_for(
            lambda: link.state.in_air and link.state.rel_alt_m >= LIFTOFF_M,
            what=f"{link.name} off the ground",
            timeout_s=f.opt.airborne_timeout_s / f.fleet.time_scale, vehicle=link.name)
        geo, vel = self.setpoint(k, f.plan_time_s(k))
        await link.start_setpoints(geo, vel)
        await self.follow(k)

    def takeoff_lead_s(self, k: int) -> float:
        """How long before its departure vehicle ``k`` is told to take off, s: the median
        takeoff latency measured on the vehicles that took off at the common start
        (``Flight.takeoff_latency_s``), else its autopilot's ``takeoff_latency_s``."""
        f = self.flight
        seen = list(f.takeoff_latency_s.values())
        if seen:
            return float(np.median(seen))
        return float(f.links[k].autopilot.firmware.takeoff_latency_s)

    async def follow(self, k: int) -> None:
        """Play vehicle ``k``'s plan as setpoints; fall back to its mission if the link drops.

        At the plan's last airborne point the setpoint stays there until the vehicle is within
        :data:`END_NEAR_M` of it (or :data:`END_DEADLINE_S` has passed), so a late vehicle
        lands where its plan ends, not where it happens to be when its plan's clock ends."""
        f = self.flight
        link = f.links[k]
        end = air_end_s(f.plans[k], f.takeoff_alt_m[k])
        ended_at: float | None = None
        while True:
            t_plan = f.plan_time_s(k)
            if t_plan >= end:
                ended_at = f.clock_s() if ended_at is None else ended_at
                if self.at_end(k, end) or f.clock_s() - ended_at >= END_DEADLINE_S:
                    break
            if not link.state.link_alive:
                await self.fall_back(k)
                return
            geo, vel = self.setpoint(k, min(t_plan, end))
            if ended_at is not None:
                vel = (0.0, 0.0, 0.0)
            try:
                async with asyncio.timeout(1.0):
                    await link.send_setpoint(geo, vel)
            except (TimeoutError, GcsError) as e:
                log.info("vehicle %s: setpoint not sent: %s", link.name, e)
            await f.fleet.sleep(max(1.0 / f.opt.setpoint_hz,
                                    f.fleet.time_scale / SETPOINT_MAX_WALL_HZ))
        if ended_at is not None and f.clock_s() - ended_at > 0.5:
            f.record_note(k, f"reached its plan's end {f.clock_s() - ended_at:.1f} s after its "
                             "plan did" + ("" if self.at_end(k, end) else
                                           f" (not within {END_NEAR_M:g} m: deadline)"))
        f.records[k].finished = True
        f.say(f"{link.name}: plan flown, {f.opt.end}")
        await (link.land() if f.opt.end == "land" else link.return_to_launch())

    async def fall_back(self, k: int) -> None:
        """Link lost while following: once it is back, fly the rest of the uploaded mission."""
        f = self.flight
        link = f.links[k]
        f.record_note(k, "link lost while following setpoints: the autopilot's "
                         f"setpoint-loss failsafe acts ({link.autopilot.setpoint_loss}); "
                         "the mission takes over when the link is back")
        await f.fleet.wait_for(lambda: link.state.link_alive, what=f"{link.name} link back",
                               timeout_s=(f.end_s + f.opt.finish_margin_s)
                               / f.fleet.time_scale, vehicle=link.name)
        t = f.plan_time_s(k)
        seq = self.seq_at(k, t)
        f.following[k] = False
        f.records[k].follow = "mission"
        f.records[k].fell_back_at_s = round(f.clock_s(), 2)
        await link.set_current_item(seq)
        await link.start_mission()
        f.record_note(k, f"flying its mission from item {seq} (plan time {t:.1f} s)")

    def at_end(self, k: int, end_s: float) -> bool:
        """Vehicle ``k`` is within :data:`END_NEAR_M` of its plan's point at ``end_s``."""
        f = self.flight
        d = f.position(k) - np.asarray(f.plans[k].position_at(end_s), float)
        return bool(np.hypot(d[0], d[1]) <= END_NEAR_M and abs(d[2]) <= END_NEAR_M)

    def seq_at(self, k: int, t_s: float) -> int:
        """Mission item to resume at for plan time ``t_s``: the speed item before the next
        waypoint."""
        m = self.flight.missions[k]
        wp_seqs = [it.seq for it in m.items[m.start_seq:]
                   if it.command == MAV_CMD.NAV_WAYPOINT]
        for seq, arrive_s in zip(wp_seqs, self.flight.waypoint_t_s[k], strict=False):
            if arrive_s > t_s:
                return max(m.start_seq, seq - 1)
        return len(m.items) - 1
