"""The conformance loop of a flight: timing error per vehicle and, in mission mode, the timing
correction.

At ``FlyOptions.conformance_hz`` :func:`conformance_loop` samples every airborne vehicle of a
flight (:class:`~gcs.fly.context.FlightContext`): its telemetry track, its 4D error (distance
from the plan's position at the plan's clock, once the plan is airborne) and its conformance
(:func:`gcs.fly.conformance.conformance`: timing error and cross-track distance, which the
monitor's intent reads) — also after the plan's end, so a late vehicle's lateness is measured
until it has finished.

A vehicle flying its mission is kept on the plan's clock leg by leg (:class:`MissionTimer`):

- on a leg with a speed item, beyond the threshold of ``FlyOptions.speed_policy``, a speed
  command that makes up the error by the leg's end (within 3..6 s;
  :func:`gcs.fly.missionspeed.speed_correction`),
  and the leg's own speed back once it is on time; each is checked by its COMMAND_ACK and
  recorded only when ACCEPTED; none in the last ``horizon_s`` before a stop, where the
  autopilot's braking decides. The mission's own DO_CHANGE_SPEED resets the speed at every
  leg, so a new leg starts from its planned speed; a command answered after the vehicle moved
  on to another leg is sent again for that one;
- a hold ends at its planned departure on the (paced) plan clock — its waypoint's planned
  arrival plus the hold the autopilot keeps — not at the autopilot's count of the hold time:
  one that began late (the autopilots count a hold from arriving inside the acceptance
  radius; ArduCopter only once at rest) is ended then by setting the next waypoint current
  (the vehicle must be at the waypoint; see :meth:`MissionTimer._release`); one that would end
  early because the fleet pace slowed the plan clock is started again just before it ends,
  where the autopilot restarts an item set current again
  (:attr:`~gcs.autopilot.Autopilot.restarts_current_item`: ArduPilot; PX4 ignores it), then
  ended at its paced departure. The wait over the pad is timed so from the
  common start on, while the plan is still climbing;
- a pass-through waypoint the vehicle has flown past without the autopilot counting it reached
  is skipped: the loop sets the next waypoint current once the vehicle is :data:`MISSED_PAST_M`
  beyond the acceptance radius along the leg, or has been within that distance of the waypoint
  for :data:`MISSED_DWELL_S` (``hold_releases`` records it with ``late`` None).
  Real PX4 SIH dipped 0.9 m below a waypoint while accelerating through it at 7 m/s, outside
  NAV_MC_ALT_RAD (0.8 m): the waypoint was never reached and the vehicle crept on at ~1 m/s
  for 100 s with its mission stuck on that item.

Held vehicles (the monitor's) are sampled but not corrected. The largest timing error among the
vehicles flying their plans (airborne past their plan's first airborne point and not yet over
its landing spot or at its final descent, not held, not fallen back, not finished) steers the
fleet pace (:mod:`gcs.fly.pace`) at every tick; the speed correction aims at the paced plan
time (the leg's speed times the pace's rate), except for the vehicle the fleet is waiting for
(the latest, lagging beyond the pace's dead band), which flies its plan's own pace
(:func:`gcs.fly.pace.own_rate`) and so catches up while the others slow down.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable

import numpy as np

from gcs.core.trajectory import geodetic_to_enu
from gcs.errors import GcsError
from gcs.fly.conformance import conformance, pad_window_s
from gcs.fly.context import FlightContext, FlightMissions
from gcs.fly.follow import TrajectoryFollower
from gcs.fly.missionspeed import MissionLeg, mission_legs, scaled_speed_m_s, speed_correction

log = logging.getLogger(__name__)

#: A hold is ended this long (s) after its planned departure, not before (one that began on
#: time ends by itself then).
RELEASE_LATE_S = 0.1
#: ... and only with the vehicle this close to its waypoint (m, beyond the acceptance radius).
RELEASE_NEAR_M = 1.5
#: A pass-through waypoint is missed once the vehicle is this far (m) beyond its acceptance
#: radius along the leg with the waypoint still current.
MISSED_PAST_M = 1.5
#: ... or has been that close to it for this long (s): flying through takes well under that.
MISSED_DWELL_S = 4.0
#: A hold about to end (s before the autopilot's own end) that early is started again.
RESTART_AHEAD_S = 0.6
#: ... when its planned departure is still this much later (flight s) than that end.
RESTART_EARLY_S = 0.3

class MissionTimer:
    """The timing correction of one vehicle flying its mission (see the module docstring)."""

    def __init__(self, ctx: FlightContext, missions: FlightMissions, k: int):
        self.f = ctx
        self.k = k
        m = missions.missions[k]
        self.mission = m
        self.legs = mission_legs(m.items, m.start_seq, missions.waypoint_t_s[k])
        self.last_seq = m.items[-1].seq if m.items else 0
        self._enu_m: dict[int, np.ndarray] = {}  # waypoint positions, converted once
        self.correcting = False
        #: The speed the vehicle flies now as far as the loop knows (None: not known).
        self.speed_m_s: float | None = None
        self.seq = -1
        self.busy = False
        self.released: set[int] = set()
        #: When the vehicle came near the current pass-through waypoint (None: not yet).
        self.near_since_s: float | None = None
        #: When the vehicle was first at the current hold's waypoint (None: not yet).
        self.hold_t0_s: float | None = None
        #: Waypoints set current directly, past their leg's speed item (the loop sends it).
        self.jumped: set[int] = set()
        #: Planned departure (plan s) from each hold's waypoint: the mission's own timing (its
        #: arrival and the hold the autopilot keeps; ArduPilot's whole seconds are paid by the
        #: next leg's speed item, so the plan's own departure would not match that speed).
        #: The pad waypoint too where it has no hold on an autopilot that counts a stop reached
        #: only at rest: ArduCopter SITL, at it at the common start, took 1.9 s to settle and
        #: begin its first leg.
        self.pad_seq = (m.start_seq if ctx.links[k].autopilot.reaches_waypoint_at_rest
                        else -1)
        self.depart_s = {seq: leg.arrive_s + leg.hold_s for seq, leg in self.legs.items()
                         if leg.hold_s > 0 or seq == self.pad_seq}

    def step(self, tg: asyncio.TaskGroup, t_s: float, plan_t_s: float,
             timing_error_s: float, *, departed: bool = True) -> None:
        """One conformance tick: send what is needed (at most one command at a time); no
        speed command before the plan is ``departed`` (airborne: its timing error means
        nothing while it is still on the ground)."""
        f, k = self.f, self.k
        cur = f.links[k].telemetry.state.mission_current
        leg = self.legs.get(cur)
        if cur != self.seq:
            # a new item: the mission's own speed item has set the leg's planned speed
            self.seq = cur
            self.correcting = False
            self.near_since_s = None
            self.hold_t0_s = None
            self.speed_m_s = (leg.speed_m_s if leg is not None and leg.speed_m_s > 0
                              and cur not in self.jumped else None)
        if leg is None or self.busy:
            return
        if leg.seq in self.depart_s and self._release_due(leg, plan_t_s):
            self.released.add(leg.seq)
            tg.create_task(self._exclusive(self._release, leg, t_s, plan_t_s))
            return
        if leg.hold_s > 0 and self._restart_due(leg, t_s, plan_t_s):
            tg.create_task(self._exclusive(self._restart, leg, t_s, plan_t_s))
            return
        if leg.hold_s <= 0 and self._missed(leg, t_s):
            self.released.add(leg.seq)
            tg.create_task(self._exclusive(self._release, leg, t_s, None))
            return
        if not departed:
            if self.speed_m_s is None and cur in self.jumped and leg.speed_m_s > 0:
                # the speed item a release skipped (its leg starts before the plan is airborne)
                tg.create_task(self._exclusive(self._command, leg, leg.speed_m_s, t_s))
            return
        policy = f.opt.speed_policy
        if leg.speed_m_s <= 0 or (self._stops_at(leg)
                                  and leg.arrive_s - plan_t_s < policy.horizon_s):
            # no speed item; or slowing into a stop, which the autopilot's braking decides
            return
        # the fleet's rate, or its plan's own pace if the fleet is waiting for it
        rate = f.clock.pace.own_rate(k, timing_error_s)
        want = speed_correction(timing_error_s, leg, plan_t_s, policy,
                                correcting=self.correcting, rate=rate)
        self.correcting = want is not None
        # the paced plan clock asks for the leg's speed times its rate (above 1 while the
        # fleet gives back slow-down it no longer needs)
        target = scaled_speed_m_s(leg, rate, policy) if want is None else want
        known = self.speed_m_s
        # re-sent beyond 3 % (0.1 m/s): a vehicle left 0.15 m/s fast on a 1.4 m/s paced leg
        # (the earlier 0.15 m/s / 5 % dead band) ran 0.3 s early in 25 s, outside the
        # correction's threshold, and with the latest vehicle 0.8 s late the pair was 1.1 s
        # apart: beyond the plan's tolerance (tests/fly/test_fly_sim.py)
        if known is None or abs(target - known) > max(0.1, 0.03 * target):
            tg.create_task(self._exclusive(self._command, leg, target, t_s))

    def _stops_at(self, leg: MissionLeg) -> bool:
        """The leg ends at rest: a hold, or no waypoint after it (a landing)."""
        if leg.hold_s > 0:
            return True
        return not any(seq > leg.seq for seq in self.legs)

    def _waypoint_enu_m(self, seq: int) -> np.ndarray:
        """Item ``seq``'s position: its latitude/longitude, its altitude above the plan's home
        (ENU m in the flight's frame); the mission does not change in flight, so once each."""
        at = self._enu_m.get(seq)
        if at is None:
            f, k = self.f, self.k
            item = self.mission.items[seq]
            at = geodetic_to_enu(item.x / 1e7, item.y / 1e7, f.plans.origin.alt_m,
                                 f.plans.origin)
            at[2] = float(f.plans.tracks[k].enu_m[0][2]) + float(item.z)
            self._enu_m[seq] = at
        return at

    def _at(self, seq: int) -> bool:
        """The vehicle is at waypoint ``seq`` (within its radius + :data:`RELEASE_NEAR_M`)."""
        f, k = self.f, self.k
        d = f.position(k) - self._waypoint_enu_m(seq)
        radius = float(self.mission.items[seq].param2) or 2.0
        return bool(np.hypot(d[0], d[1]) <= radius + RELEASE_NEAR_M
                    and abs(d[2]) <= RELEASE_NEAR_M)

    def _release_due(self, leg: MissionLeg, plan_t_s: float) -> bool:
        if leg.seq in self.released or leg.seq >= self.last_seq:
            return False
        if plan_t_s < self.depart_s[leg.seq] + RELEASE_LATE_S:
            return False
        return self._at(leg.seq)

    def _restart_due(self, leg: MissionLeg, t_s: float, plan_t_s: float) -> bool:
        """The autopilot is about to end this hold well before its planned departure."""
        if (leg.seq in self.released or leg.seq >= self.last_seq
                or not self.f.links[self.k].autopilot.restarts_current_item):
            return False
        if self.hold_t0_s is None:
            if self._at(leg.seq):
                self.hold_t0_s = t_s  # the autopilot's count starts then, or (at rest) later
            return False
        ends_in = self.hold_t0_s + leg.hold_s - t_s
        departs_in = (self.depart_s[leg.seq] - plan_t_s) / max(self.f.clock.pace.rate, 0.1)
        return ends_in <= RESTART_AHEAD_S and departs_in > ends_in + RESTART_EARLY_S

    async def _exclusive(self, command, *args) -> None:
        """``await command(*args)`` with ``busy`` set, so that the loop sends this vehicle no
        other command meanwhile; one refused or unanswered is logged (the next tick decides
        again)."""
        self.busy = True
        try:
            await command(*args)
        except GcsError as e:
            log.info("%s", e)
        finally:
            self.busy = False

    async def _restart(self, leg: MissionLeg, t_s: float, plan_t_s: float) -> None:
        f, k = self.f, self.k
        await f.links[k].mission.set_current_item(leg.seq)
        self.hold_t0_s = t_s
        f.log.note(k, f"hold at item {leg.seq} started again: it would end "
                      f"{self.depart_s[leg.seq] - plan_t_s:.1f} plan s before its "
                      "planned departure")

    def _missed(self, leg: MissionLeg, t_s: float) -> bool:
        """The vehicle is past pass-through waypoint ``leg`` along its leg (see the module
        docstring) and another waypoint follows."""
        if leg.seq in self.released or not any(seq > leg.seq for seq in self.legs):
            return False
        before = [seq for seq in self.legs if seq < leg.seq]
        if not before:
            return False
        f, k = self.f, self.k
        at = self._waypoint_enu_m(leg.seq)
        u = (at - self._waypoint_enu_m(max(before)))[:2]
        n = float(np.hypot(u[0], u[1]))
        if n < 1.0:
            return False
        radius = float(self.mission.items[leg.seq].param2) or 2.0
        d = (f.position(k) - at)[:2]
        if float(np.hypot(d[0], d[1])) <= radius + MISSED_PAST_M:
            if self.near_since_s is None:
                self.near_since_s = t_s
            if t_s - self.near_since_s >= MISSED_DWELL_S:
                return True
        return float(d @ u) / n > radius + MISSED_PAST_M

    async def _release(self, leg: MissionLeg, t_s: float, plan_t_s: float | None) -> None:
        """The next waypoint current: a hold ended (``plan_t_s``: when) or a missed waypoint
        skipped (None).

        Not the leg's speed item before it: PX4 runs a DO_ item at once and reports the next
        one current, so the request was never seen answered and was sent again (MAVSDK, gcs's
        retry) — real PX4 SIH went back to that leg's start every second, flying to and fro for
        100 s. The speed item so skipped is sent by the loop as the leg's speed command.
        """
        f, k = self.f, self.k
        later = [seq for seq in self.legs if seq > leg.seq]
        target = min(later) if later else leg.seq + 1
        self.jumped.add(target)
        await f.links[k].mission.set_current_item(target)
        late = None if plan_t_s is None else round(plan_t_s - self.depart_s[leg.seq], 2)
        f.records[k].hold_releases.append((round(t_s, 2), leg.seq, late))
        if plan_t_s is None:
            f.log.note(k, f"waypoint {leg.seq} flown past without being reached: "
                          "skipped to the next item")

    async def _command(self, leg: MissionLeg, speed_m_s: float, t_s: float) -> None:
        f, k = self.f, self.k
        await f.links[k].action.set_speed(speed_m_s)  # raises unless ACCEPTED
        f.records[k].speed_commands.append((round(t_s, 2), round(speed_m_s, 2)))
        # answered after the vehicle moved on: that leg's own speed item was overridden
        same = f.links[k].telemetry.state.mission_current == leg.seq == self.seq
        self.speed_m_s = speed_m_s if same else None


def paces(plan_t_s: float, found_t_s: float, *, first_air_s: float, last_s: float,
          fell_back: bool) -> bool:
    """Whether a vehicle's timing error is a lag the fleet pace waits for: its plan departed
    (``plan_t_s``, plan s, past ``first_air_s``), not fallen back, and where it really is along
    its plan (``found_t_s``, :func:`gcs.fly.conformance.conformance`'s ``planned_t_s``) not yet
    at ``last_s`` -- its landing spot (:func:`gcs.fly.conformance.pad_window_s`) or its final
    descent. Over its landing spot it descends at its autopilot's rate, not the plan's: a slow
    final stop (ArduCopter's) added ~3 s of slow-down."""
    return first_air_s <= plan_t_s and not fell_back and found_t_s < last_s


async def conformance_loop(ctx: FlightContext, missions: FlightMissions,
                           follower: TrajectoryFollower, held: Callable[[int], bool]) -> None:
    """Run until cancelled (see the module docstring); ``held(k)``: the monitor holds vehicle
    ``k`` (sampled, not corrected)."""
    f = ctx
    opt = f.opt
    timers: dict[int, MissionTimer] = {}  # vehicles flying their missions
    # over its landing spot a vehicle gives the pace no lag (paces)
    landing_s = [pad_window_s(p)[1] for p in f.plans.tracks]
    async with asyncio.TaskGroup() as tg:
        while True:
            await f.fleet.sleep(1.0 / opt.conformance_hz)
            t = f.clock.clock_s()
            lags: list[float] = []  # timing errors of the vehicles flying their plans (pace)
            for k, link in enumerate(f.links):
                st = link.telemetry.state
                rec = f.records[k]
                if not (st.has_position and st.in_air) or rec.finished:
                    continue
                p = f.position(k)
                rec.track.append((round(t, 3), *map(float, p)))
                if held(k):
                    continue
                plan_t = f.clock.plan_time_s(k)
                first_air = follower.first_air_s(k)
                if first_air <= plan_t:
                    rec.error_4d_m.append(round(float(np.linalg.norm(
                        p - f.plans.tracks[k].position_at(plan_t))), 3))
                c = conformance(f.plans.tracks[k], p, plan_t)
                rec.timing_error_s.append(
                    (round(t, 2), round(c.timing_error_s, 3), round(c.cross_track_m, 3)))
                if paces(plan_t, c.planned_t_s, first_air_s=first_air,
                         last_s=min(follower.air_end_s(k), landing_s[k]),
                         fell_back=rec.fell_back_at_s is not None):
                    lags.append(c.timing_error_s)
                if f.state.following[k] or not opt.correct_timing:
                    continue
                if k not in timers:  # (also a vehicle fallen back from following to it)
                    timers[k] = MissionTimer(f, missions, k)
                # (the wait over the pad is timed while the plan is still climbing)
                timers[k].step(tg, t, plan_t, c.timing_error_s, departed=first_air <= plan_t)
            f.clock.pace.steer(t, max(lags) if lags else None)
