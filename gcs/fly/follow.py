"""The trajectory follower: ``gcs fly --follow trajectory``, one vehicle at a time.

gcs plays each vehicle's planned 4D trajectory as position + velocity setpoints at
``FlyOptions.setpoint_hz`` on the shared plan clock (PX4 offboard, ArduPilot GUIDED, through the
link's setpoint calls). :class:`TrajectoryFollower` holds what that takes:

- :meth:`~TrajectoryFollower.setpoint`: the plan's position and velocity at a plan time (held
  vehicles get zero velocity, an escape's offset moves the point, never below takeoff height
  over the pad before the plan is airborne);
- setpoints run at the fleet pace (:mod:`gcs.fly.pace`): velocity times its rate r,
  acceleration times r²;
- :meth:`~TrajectoryFollower.follow`: the setpoint loop until the plan's final descent (and,
  for a vehicle that fell behind, until it is over that point), then land (or return);
- :meth:`~TrajectoryFollower.fall_back`: a vehicle whose link drops is left to its autopilot's
  setpoint-loss failsafe and, once the link is back, flies the rest of its uploaded mission
  from the leg it should be on.

A vehicle whose plan waits on the ground after t = 0 takes off when it departs
(:mod:`gcs.fly.departure`), then is followed. The plan-shape helpers (:func:`first_air_s`,
:func:`air_end_s`, :func:`depart_s`) are pure.
"""

from __future__ import annotations

import asyncio
import logging

import numpy as np

from gcs.autopilot import MAV_CMD
from gcs.core.trajectory import Trajectory, enu_to_geodetic
from gcs.errors import GcsError
from gcs.fly.context import FlightContext, FlightMissions

log = logging.getLogger(__name__)

#: Wall-clock cap on setpoints per second (a SITL at a speedup would otherwise ask for its
#: speedup times more, and starve MAVSDK's callback thread of the GIL).
SETPOINT_MAX_WALL_HZ = 50.0
#: A plan still this low above its pad is on the ground (not yet departed), m.
GROUND_M = 0.2
#: Half-width of the centred differences giving the setpoints' velocity and acceleration, s: at
#: least the half-second between the points of a planned flight (chords within 0.1 m of the
#: motion), so a polyline's corners do not come out as acceleration spikes.
DIFF_S = 0.5
#: Bounds of the acceleration feed-forward, horizontal / vertical, m/s² (the planned flights stay
#: within the vehicle profile's 2.5-3 m/s²; a plan with sharp corners would otherwise ask for
#: spikes no autopilot's input shaping lets through).
ACCEL_FF_MAX_H_M_S2 = 3.0
ACCEL_FF_MAX_V_M_S2 = 2.0
#: A vehicle still further than this (m, horizontally) from where its plan's airborne part ends
#: when its plan time gets there keeps that point as its setpoint until it is there, then lands
#: (a late vehicle would otherwise land short of its pad).
ARRIVE_M = 1.5
#: ... for at most this long (vehicle s); then it lands where it is.
ARRIVE_TIMEOUT_S = 30.0
#: Least vertical width of the smooth join from takeoff height into the plan's climb, m.
JOIN_M = 1.0
#: The join asks for at most this fraction of the plan's own vertical acceleration (the
#: vehicle profile's, which the plan was timed with), so the autopilot has some left to correct.
JOIN_ACCEL_FRACTION = 0.7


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


def join_width_m(plan: Trajectory, floor_m: float) -> float:
    """Vertical half-width of the start join for a vehicle hovering at ``floor_m`` (ENU up, m).

    The join's setpoint accelerates the vehicle from rest to the plan's climb rate where the
    plan passes ``floor_m`` (v) over 2 w of the plan's climb: that takes v² / (2 w). ``w`` is
    chosen so this stays within :data:`JOIN_ACCEL_FRACTION` of the plan's own largest vertical
    acceleration (timed by the vehicle profile: ArduCopter climbs at WPNAV_ACCEL_Z = 1 m/s²),
    and at least :data:`JOIN_M` — but never more than the plan rises above ``floor_m`` (a
    plan that levels off at takeoff height gets 0: the setpoint is then the plan, never below
    ``floor_m``, as the join would otherwise hold it above the plan all along).
    """
    t, z = np.asarray(plan.t_s), np.asarray(plan.enu_m)[:, 2]
    room = float(z.max()) - floor_m
    if t.size < 3 or room <= 0.0:
        return 0.0
    return min(room, _join_width_m(t, z, floor_m))


def _join_width_m(t: np.ndarray, z: np.ndarray, floor_m: float) -> float:
    v = np.diff(z) / np.diff(t)
    k = int(np.argmax(z >= floor_m))
    v_c = float(v[max(k - 1, 0)])
    a = np.abs(np.diff(v)) / (0.5 * (t[2:] - t[:-2]))
    a_max = float(a[: max(k + 1, 1)].max()) if a.size else 0.0
    if v_c <= 0.0 or a_max <= 0.0:
        return JOIN_M
    return max(JOIN_M, v_c * v_c / (2.0 * JOIN_ACCEL_FRACTION * a_max))


def _join_end_s(plan: Trajectory, floor_m: float, width_m: float) -> float:
    """Plan time until which the start join applies: when the plan first reaches
    ``floor_m`` + ``width_m`` (its end if it never does: then it is held at the floor)."""
    up = np.flatnonzero(np.asarray(plan.enu_m)[:, 2] >= floor_m + width_m)
    return float(plan.t_s[up[0]]) if up.size else plan.end_s


def depart_s(plan: Trajectory) -> float:
    """Plan time at which the plan leaves the ground (0: at once), s."""
    up = np.flatnonzero(_height_above_pad_m(plan) > GROUND_M)
    return float(plan.t_s[max(up[0] - 1, 0)]) if up.size else 0.0


class TrajectoryFollower:
    """Setpoints from the plans of a flight (see module docstring).

    Parameters
    ----------
    ctx : FlightContext
    missions : FlightMissions
        The missions as uploaded (their takeoff heights, the fall back's items).
    """

    def __init__(self, ctx: FlightContext, missions: FlightMissions):
        self.ctx = ctx
        self.missions = missions
        self._joins: dict[int, tuple[float, float, float]] = {}

    def follows(self, k: int) -> bool:
        """Vehicle ``k`` will follow its plan with setpoints from the common start."""
        f = self.ctx
        return (f.opt.follow == "trajectory" and f.links[k].offboard.supported
                and not f.opt.goto_start)

    def start_alt_m(self, k: int) -> float:
        """Height above its pad vehicle ``k`` takes off to before the common start, m.

        Its mission takes off to the plan's first height (so the mission's first leg starts
        there), which can be a high altitude layer. A vehicle following a plan that was timed for
        its profile (``gcs plan`` records the profile in report.json) only goes to
        ``--takeoff-alt-m`` and climbs with its plan from there, so it is not metres above its
        plan while the plan climbs from the ground. A plan without a profile may climb faster
        than the vehicle can: that vehicle goes to its mission's height, as in mission mode
        (below its plan, it would be at other vehicles' heights for longer than planned).
        """
        f = self.ctx
        own = self.missions.takeoff_alt_m[k]
        if not self.follows(k) or f.plans.profiles[k] is None:
            return own
        return min(own, f.opt.takeoff_alt_m)

    def first_air_s(self, k: int) -> float:
        return first_air_s(self.ctx.plans.tracks[k], self.start_alt_m(k))

    def air_end_s(self, k: int) -> float:
        return air_end_s(self.ctx.plans.tracks[k], self.start_alt_m(k))

    def lead_s(self, k: int) -> float:
        """How far ahead of the plan clock vehicle ``k``'s setpoints are sent, s.

        The plan clock runs on the vehicle's time as last heard (one link latency old) and a
        setpoint arrives one latency later; an autopilot that holds the sent position until the
        next setpoint (PX4) flies, on average, a setpoint half a send period old.
        """
        f = self.ctx
        link = f.links[k]
        lead = 2.0 * max(link.telemetry.state.latency_s, 0.0)
        if link.autopilot.holds_setpoint:
            lead += 0.5 * self.period_s()
        return lead

    def period_s(self) -> float:
        """Vehicle seconds between two setpoints of one vehicle."""
        f = self.ctx
        return max(1.0 / f.opt.setpoint_hz, f.fleet.time_scale / SETPOINT_MAX_WALL_HZ)

    def reference_enu_m(self, k: int, t_s) -> np.ndarray:
        """Where vehicle ``k`` is sent at plan time(s) ``t_s``: its plan, held at its ends,
        joined smoothly from its takeoff height at the start (ENU m, shape of
        :meth:`Trajectory.position_at`).

        The vehicle hovers at its takeoff height at t = 0 while the plan climbs from the
        ground; the setpoint stays there until the plan comes within the join's width
        (:func:`join_width_m`) below it, then blends into the plan (continuous position and
        velocity, bounded acceleration), which it meets that much above takeoff height.
        """
        f = self.ctx
        plan = f.plans.tracks[k]
        t = np.clip(np.asarray(t_s, float), plan.start_s, plan.end_s)
        pos = np.array(plan.position_at(t), float)
        floor, w, joined = self._join(k)
        z = pos[..., 2]
        d = z - floor
        if w > 0.0:
            blend = floor + (d + w) ** 2 / (4.0 * w)
            smooth = np.where(d >= w, z, np.where(d <= -w, floor, blend))
        else:
            smooth = np.maximum(z, floor)
        pos[..., 2] = np.where(t <= joined, smooth, z)
        return pos

    def _join(self, k: int) -> tuple[float, float, float]:
        """(floor ENU up m, half-width m, end plan time s) of vehicle ``k``'s start join."""
        if k not in self._joins:
            plan = self.ctx.plans.tracks[k]
            floor = float(plan.enu_m[0][2]) + self.start_alt_m(k)
            w = join_width_m(plan, floor)
            self._joins[k] = (floor, w, _join_end_s(plan, floor, w))
        return self._joins[k]

    def setpoint(self, k: int, t_s: float):
        """Geodetic position, NED velocity and NED acceleration of vehicle ``k``'s setpoint at
        plan time ``t_s`` (the follower adds :meth:`lead_s` itself).

        Velocity and acceleration are centred differences of :meth:`reference_enu_m` over
        ±:data:`DIFF_S` (the plans are densely sampled flights, so this is their own velocity
        and acceleration, with no lag), the acceleration bounded by :data:`ACCEL_FF_MAX_H_M_S2`
        / :data:`ACCEL_FF_MAX_V_M_S2`. A held vehicle gets its frozen point with zero velocity
        and acceleration; an escape moves the point by its offset.
        """
        f = self.ctx
        h = DIFF_S
        before, here, after = self.reference_enu_m(k, np.array([t_s - h, t_s, t_s + h]))
        if f.clock.held(k):
            vel, acc = np.zeros(3), np.zeros(3)
        else:
            # plan seconds run at the fleet pace's rate r (gcs.fly.pace): d/dt = r d/d(plan t)
            r = f.clock.pace.rate
            vel = r * (after - before) / (2.0 * h)
            acc = r * r * (after - 2.0 * here + before) / (h * h)
            a_h = float(np.hypot(acc[0], acc[1]))
            if a_h > ACCEL_FF_MAX_H_M_S2:
                acc[:2] *= ACCEL_FF_MAX_H_M_S2 / a_h
            acc[2] = float(np.clip(acc[2], -ACCEL_FF_MAX_V_M_S2, ACCEL_FF_MAX_V_M_S2))
        pos = here
        if k in f.state.escape_offset:
            pos = pos + f.state.escape_offset[k]
        lat, lon, alt = enu_to_geodetic(pos, f.plans.origin)
        return ((float(lat), float(lon), float(alt)),
                (float(vel[1]), float(vel[0]), float(-vel[2])),
                (float(acc[1]), float(acc[0]), float(-acc[2])))

    def setpoint_now(self, k: int):
        """:meth:`setpoint` for now on vehicle ``k``'s plan clock, sent :meth:`lead_s` ahead
        (not while it is held: its plan time stands still)."""
        t = self.ctx.clock.plan_time_s(k)
        if not self.ctx.clock.held(k):
            t += self.lead_s(k) * self.ctx.clock.pace.rate
        return self.setpoint(k, t)

    async def follow(self, k: int) -> None:
        """Play vehicle ``k``'s plan as setpoints; fall back to its mission if the link drops."""
        f = self.ctx
        link = f.links[k]
        end = self.air_end_s(k)
        while f.clock.plan_time_s(k) < end:
            if not link.telemetry.state.link_alive:
                await self.fall_back(k)
                return
            await self._send(k, *self.setpoint_now(k))
        await self._arrive(k, end)
        f.records[k].finished = True
        f.log.say(f"{link.name}: plan flown, {f.opt.end}")
        await (link.action.land() if f.opt.end == "land" else link.action.return_to_launch())

    async def _arrive(self, k: int, end_s: float) -> None:
        """Hold the plan's last airborne point until vehicle ``k`` is over it (bounded).

        The plan's clock ended its flight; a vehicle that fell behind (a slow takeoff, a leg
        faster than it flies) is still on its way, and landing there would put it down short of
        its pad. Its setpoint stays the end point (no velocity) until it is within
        :data:`ARRIVE_M` horizontally, or :data:`ARRIVE_TIMEOUT_S` have passed.
        """
        f = self.ctx
        link = f.links[k]
        target = f.plans.tracks[k].position_at(end_s)

        def off_m() -> float:
            return float(np.hypot(*(f.position(k)[:2] - target[:2])))

        if off_m() <= ARRIVE_M:
            return
        f.log.note(k, f"{off_m():.1f} m short of its plan's end at the plan's time: "
                      "flying there before it lands")
        geo, _, _ = self.setpoint(k, end_s)
        t0 = f.fleet.now_s()
        while (link.telemetry.state.link_alive and off_m() > ARRIVE_M
               and f.fleet.now_s() - t0 < ARRIVE_TIMEOUT_S):
            await self._send(k, geo, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    async def _send(self, k: int, *setpoint) -> None:
        """Send one setpoint to vehicle ``k`` (bounded; a lost one is logged, the next period
        sends another), then wait a send period."""
        link = self.ctx.links[k]
        try:
            async with asyncio.timeout(1.0):
                await link.offboard.send(*setpoint)
        except (TimeoutError, GcsError) as e:
            log.info("vehicle %s: setpoint not sent: %s", link.name, e)
        await self.ctx.fleet.sleep(self.period_s())

    async def fall_back(self, k: int) -> None:
        """Link lost while following: once it is back, fly the rest of the uploaded mission."""
        f = self.ctx
        link = f.links[k]
        f.log.note(k, "link lost while following setpoints: the autopilot's "
                      f"setpoint-loss failsafe acts ({link.autopilot.setpoint_loss}); "
                      "the mission takes over when the link is back")
        await f.fleet.wait_for(lambda: link.telemetry.state.link_alive,
                               what=f"{link.name} link back",
                               timeout_s=(f.plans.end_s + f.opt.finish_margin_s)
                               / f.fleet.time_scale, vehicle=link.name)
        await self.to_mission(k)

    async def to_mission(self, k: int) -> None:
        """Vehicle ``k`` stops following setpoints and flies the rest of its uploaded mission,
        from the leg its plan is on now."""
        f = self.ctx
        link = f.links[k]
        t = f.clock.plan_time_s(k)
        seq = self.seq_at(k, t)
        f.state.following[k] = False
        f.records[k].follow = "mission"
        f.records[k].fell_back_at_s = round(f.clock.clock_s(), 2)
        await link.mission.set_current_item(seq)
        await link.mission.start()
        f.log.note(k, f"flying its mission from item {seq} (plan time {t:.1f} s)")

    def seq_at(self, k: int, t_s: float) -> int:
        """Mission item to resume at for plan time ``t_s``: the speed item before the next
        waypoint."""
        m = self.missions.missions[k]
        wp_seqs = [it.seq for it in m.items[m.start_seq:]
                   if it.command == MAV_CMD.NAV_WAYPOINT]
        for seq, arrive_s in zip(wp_seqs, self.missions.waypoint_t_s[k], strict=False):
            if arrive_s > t_s:
                return max(m.start_seq, seq - 1)
        return len(m.items) - 1
