"""The simulated autopilot's mission: the stored items and flying them one by one.

:class:`MissionExecutor` keeps the uploaded mission, fence and rally items, the current item
and the mission speed, and in mission mode turns the current item into a velocity command for
the airframe: a navigation item is flown in :class:`ItemPhase` steps (go there, descend for a
land item, hold for the item's time), DO_ items take effect at once. Waypoints with no hold time
are flown through at the speed the turn onto the next leg allows (see
:meth:`MissionExecutor.pass_speed_m_s`); speed changes along a leg are jerk-limited as the
autopilots plan them (:meth:`MissionExecutor._leg_speed_m_s`; PX4 slows on its conservative
envelope, passes a waypoint no faster than it could stop on the next leg, speeds up at a share
of its acceleration limit and keeps its corner speed while it turns onto a leg, as real PX4 SIH
did). That is PX4's flavour; ArduCopter's waypoints follow the moving target of its
own waypoint navigation instead (:class:`~gcs.sim.wpnav.WaypointNav`: each leg its own
rest-to-rest S-curve, overlapped at pass-through waypoints, the law
:mod:`gcs.core.scurve` gives the planner). Pure: the autopilot calls
:meth:`MissionExecutor.step` with an explicit ``dt_s``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from gcs.autopilot import MAV_CMD, MAV_FRAME, MAV_MISSION_TYPE
from gcs.autopilot.px4 import MPC_ACC_UP_MAX_M_S2
from gcs.core.motion import PX4_SPEEDUP_SHARE, px4_brake_reach_m_s, reach_m_s
from gcs.sim.events import Event, EventKind
from gcs.sim.mission import NAV_COMMANDS, MissionItem, item_target_enu_m
from gcs.sim.wpnav import WaypointNav

if TYPE_CHECKING:
    from gcs.sim.autopilot import SimAutopilot

Command = tuple[np.ndarray, float | None]  # (velocity ENU m/s, yaw rad or None)

#: Navigation items after which the vehicle is still going up or on (liftoff is wanted).
_FLYING_ITEMS = NAV_COMMANDS - {MAV_CMD.NAV_LAND, MAV_CMD.NAV_RETURN_TO_LAUNCH}


class ItemPhase(enum.Enum):
    """Where the executor is in the current item."""

    START = enum.auto()  # not begun: its target is worked out on the next step
    GO = enum.auto()  # flying to the item's position
    DESCEND = enum.auto()  # NAV_LAND: over the point, going down
    HOLD = enum.auto()  # at the point, waiting out the item's hold time


class MissionExecutor:
    """Mission storage and execution for one :class:`~gcs.sim.autopilot.SimAutopilot`."""

    def __init__(self, ap: SimAutopilot):
        self.ap = ap
        self.missions: dict[int, list[MissionItem]] = {
            MAV_MISSION_TYPE.MISSION: [], MAV_MISSION_TYPE.FENCE: [], MAV_MISSION_TYPE.RALLY: [],
        }
        self.current = 0
        self.finished = False
        #: Speed set by DO_CHANGE_SPEED (item or command), m/s; None: the cruise speed.
        self.speed_m_s: float | None = None
        self.phase = ItemPhase.START
        self._timer_s = 0.0
        self._target: np.ndarray | None = None
        self._start = np.zeros(3)
        #: The leg's jerk-limited horizontal speed command (m/s) and its rate (m/s²).
        self._v_cmd_m_s = 0.0
        self._a_cmd_m_s2 = 0.0
        #: Left of the autopilot's mission start latency, s.
        self._starting_s = 0.0
        #: PX4: the speed a leg began with, kept while turning onto it (m/s; inf: free).
        self._lock_m_s = math.inf
        #: ArduCopter's waypoint navigation (None: PX4's flavour).
        self.nav = WaypointNav(ap) if ap.firmware.name == "ardupilot" else None

    @property
    def items(self) -> list[MissionItem]:
        return self.missions[MAV_MISSION_TYPE.MISSION]

    # --- storage -------------------------------------------------------------------------------
    def store(self, mission_type: int, items: list[MissionItem]) -> None:
        """Replace the stored items of one type (after a completed upload)."""
        if mission_type != MAV_MISSION_TYPE.MISSION:
            self.missions[mission_type] = list(items)
            return
        # Kept as the autopilot keeps them (ArduPilot: whole centimetres, whole-second delays).
        items = [self.ap.firmware.quantise(it) for it in items]
        if self.ap.firmware.home_at_seq0 and items:
            # ArduPilot keeps home in item 0 and overwrites whatever was uploaded there.
            items = [self.home_item(), *items[1:]]
        self.missions[mission_type] = list(items)
        self.current = 0
        self.finished = False
        self.phase = ItemPhase.START
        self.speed_m_s = None
        self.ap.emit(Event(EventKind.CURRENT))

    def home_item(self) -> MissionItem:
        """Home as ArduPilot reports it in item 0: frame 0 (GLOBAL, AMSL), even over
        MISSION_ITEM_INT."""
        lat, lon, alt = self.ap.geodetic(self.ap.home_enu_m)
        return MissionItem(
            0, MAV_FRAME.GLOBAL, MAV_CMD.NAV_WAYPOINT, 0, 1,
            0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), alt,
        )  # fmt: skip

    def for_download(self, mission_type: int) -> list[MissionItem]:
        """Items as a download returns them (ArduPilot: home in item 0)."""
        items = self.missions[mission_type]
        if mission_type == MAV_MISSION_TYPE.MISSION and self.ap.firmware.home_at_seq0:
            return [self.home_item(), *items[1:]]
        return items

    # --- progress ------------------------------------------------------------------------------
    def refusal(self) -> str | None:
        """Why the mission cannot start now (None: it can)."""
        if not self.items or (self.ap.firmware.home_at_seq0 and len(self.items) < 2):
            return "no mission available"
        return None

    def set_current(self, seq: int) -> None:
        self.current = seq
        self.ap.emit(Event(EventKind.CURRENT))

    def jump_to(self, seq: int) -> bool:
        """MISSION_SET_CURRENT: restart at ``seq``; False if out of range."""
        if not 0 <= seq < max(len(self.items), 1):
            return False
        self.set_current(seq)
        self.finished = False
        self.phase = ItemPhase.START
        return True

    def begin(self, first: int | None) -> bool:
        """Prepare to fly from ``first`` (or where it stands); False if it is out of range."""
        if first is not None:
            if not 0 <= first < len(self.items):
                return False
            self.set_current(first)
        elif self.finished:
            self.set_current(0)
        if self.current < self.ap.firmware.first_mission_seq:
            self.set_current(self.ap.firmware.first_mission_seq)
        self.finished = False
        self.phase = ItemPhase.START
        # real PX4 SIH got going ~0.5 s later than its mission model has it
        self._starting_s = float(self.ap.firmware.mission_start_latency_s)
        return True

    def wants_liftoff(self) -> bool:
        """The current item takes the vehicle (back) into the air."""
        items = self.items
        return (not self.finished and 0 <= self.current < len(items)
                and items[self.current].command in _FLYING_ITEMS)

    # --- flying ---------------------------------------------------------------------------------
    def step(self, dt_s: float) -> Command:
        """The velocity command for this step in mission mode."""
        ap = self.ap
        items = self.items
        pos = ap.body.pos_enu_m
        if self.finished or not 0 <= self.current < len(items):
            if not self.finished and items:
                self._finish()
            if ap.body.landed:
                return np.zeros(3), None
            if ap.target_enu_m is None:
                ap.target_enu_m = ap.stopping_point()
            return ap.fly_to(ap.target_enu_m), None
        if self._starting_s > 0:
            self._starting_s -= dt_s
            if ap.target_enu_m is None:
                ap.target_enu_m = ap.stopping_point()
            return ap.fly_to(ap.target_enu_m), None
        item = items[self.current]
        if self.phase is ItemPhase.START:
            self._begin_item(item, pos)
        cmd = item.command
        if cmd == MAV_CMD.DO_CHANGE_SPEED and item.param2 > 0:
            self.set_speed(min(item.param2, ap.settings.speed_h_m_s))
        if cmd not in NAV_COMMANDS:  # DO_/CONDITION_ items: take effect at once
            if self.nav is not None:
                # ArduPilot runs them as the next navigation item starts, in the same loop
                self._complete(pos)
                return self.step(dt_s)
            return self._complete(pos)
        return self._NAV[cmd](self, item, pos, dt_s) if cmd in self._NAV else (
            self._waypoint(item, pos, dt_s))

    def _begin_item(self, item: MissionItem, pos: np.ndarray) -> None:
        cmd = item.command
        self.phase = ItemPhase.GO
        self._timer_s = 0.0
        self._target = item_target_enu_m(item, self.ap.origin, pos)
        self._start = pos.copy()
        self._v_cmd_m_s = float(np.hypot(*self.ap.body.vel_enu_m_s[:2]))
        # (a leg from a standstill has nothing to turn from)
        self._lock_m_s = self._v_cmd_m_s if self._v_cmd_m_s > 1.0 else math.inf
        self._a_cmd_m_s2 = 0.0
        if cmd == MAV_CMD.NAV_TAKEOFF:
            self._target[:2] = pos[:2]
        if cmd == MAV_CMD.NAV_LAND and item.x == 0 and item.y == 0:
            self._target[2] = pos[2]
        if cmd in (MAV_CMD.NAV_DELAY, MAV_CMD.NAV_RETURN_TO_LAUNCH):
            self._target = self.ap.stopping_point()
        if cmd == MAV_CMD.NAV_RETURN_TO_LAUNCH:
            self.ap.rtl.start()
        if self.nav is not None and cmd == MAV_CMD.NAV_WAYPOINT:
            self.nav.set_destination(self._target, self._speed)
            after = self._next_leg(item)
            if after is not None:
                self.nav.set_next(*after)

    def set_speed(self, speed_m_s: float) -> None:
        """DO_CHANGE_SPEED (item or command): the horizontal speed from now on, m/s."""
        self.speed_m_s = speed_m_s
        if self.nav is not None:
            self.nav.set_speed(speed_m_s)

    def _next_leg(self, item: MissionItem) -> tuple[np.ndarray, float] | None:
        """ArduCopter's next leg after a waypoint it passes through (no hold, a waypoint
        next): its end (ENU m) and speed (the DO_CHANGE_SPEED before it, m/s); None: stop."""
        if item.param1 > 0:
            return None
        speed = self._speed
        for nxt in self.items[self.current + 1:]:
            if nxt.command == MAV_CMD.DO_CHANGE_SPEED:
                if nxt.param2 > 0:
                    speed = min(nxt.param2, self.ap.settings.speed_h_m_s)
                continue
            if nxt.command != MAV_CMD.NAV_WAYPOINT:
                return None
            assert self._target is not None
            return item_target_enu_m(nxt, self.ap.origin, self._target), speed
        return None

    @property
    def _speed(self) -> float:
        return self.speed_m_s or self.ap.settings.cruise_h_m_s

    def _takeoff(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        assert self._target is not None
        if pos[2] >= self._target[2] - self.ap.settings.alt_acceptance_m:
            return self._complete(pos)
        return self.ap.climb_to(self._target, self._speed), None

    def _delay(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        assert self._target is not None
        self._timer_s += dt_s
        if self._timer_s >= max(item.param1, 0.0):
            return self._complete(pos)
        return self.ap.fly_to(self._target), None

    def _return(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        ap = self.ap
        if ap.body.landed and ap.rtl.landing:
            return self._complete(pos)
        if ap.body.landed:
            return np.zeros(3), None
        return ap.rtl.velocity()

    def _land(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        ap = self.ap
        target = self._target
        assert target is not None
        if self.phase is ItemPhase.GO:
            if float(np.hypot(*(target[:2] - pos[:2]))) <= 0.5:
                self.phase = ItemPhase.DESCEND
                ap.target_enu_m = target.copy()
            else:
                level = np.array([target[0], target[1], pos[2]])
                return ap.fly_to(level, self._speed), ap.yaw_towards(target)
        if ap.body.landed:
            return self._complete(pos)
        return ap.land_velocity(), None

    def _waypoint(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        """Waypoint-like items: go there, then hold for the item's time."""
        ap = self.ap
        s = ap.settings
        target = self._target
        assert target is not None
        cmd = item.command
        if self.nav is not None and cmd == MAV_CMD.NAV_WAYPOINT:
            return self._wpnav_waypoint(item, pos, dt_s)
        if self.phase is ItemPhase.GO:
            radius = s.acceptance_radius_m
            if cmd == MAV_CMD.NAV_WAYPOINT and item.param2 > 0:
                radius = item.param2
            hold_s = item.param1 if cmd in (MAV_CMD.NAV_WAYPOINT, MAV_CMD.NAV_LOITER_TIME) else 0.0
            if cmd == MAV_CMD.NAV_LOITER_UNLIM:
                hold_s = math.inf
            d_h = float(np.hypot(*(target[:2] - pos[:2])))
            pass_speed = 0.0 if hold_s > 0 else self.pass_speed_m_s(target, self._speed, radius)
            inside = d_h <= radius and abs(target[2] - pos[2]) <= max(s.alt_acceptance_m, 0.3)
            if inside and pass_speed <= 0 and ap.firmware.reaches_waypoint_at_rest:
                # ArduCopter: a stop is reached when its S-curve has ended there
                inside = float(np.hypot(*ap.body.vel_enu_m_s[:2])) <= 1.0
            if inside:
                if hold_s <= 0:
                    return self._complete(pos)
                self.phase = ItemPhase.HOLD
                self._timer_s = hold_s
            else:
                speed = self._leg_speed_m_s(target, pos, pass_speed, dt_s)
                vel = ap.fly_to(target, speed, pass_speed, pass_at_m=radius)
                if self._px4 and target[2] > pos[2] and s.jerk_m_s3 > 0:
                    # PX4 climbs on its slow-down envelope too (MPC_ACC_UP_MAX, MPC_JERK_AUTO)
                    vel[2] = min(vel[2], float(px4_brake_reach_m_s(
                        0.0, target[2] - pos[2], MPC_ACC_UP_MAX_M_S2,
                        2.0 * MPC_ACC_UP_MAX_M_S2 / s.jerk_m_s3)))
                return vel, ap.yaw_towards(target)
        return self._hold(target, pos, dt_s)

    def _wpnav_waypoint(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        """ArduCopter's NAV_WAYPOINT: follow the waypoint navigation's target until it counts
        the waypoint reached, then hold for the item's delay."""
        ap, nav = self.ap, self.nav
        target = self._target
        assert nav is not None and target is not None
        if self.phase is ItemPhase.GO:
            vel, reached = nav.step(dt_s)
            if not reached:
                return vel, ap.yaw_towards(target)
            if item.param1 <= 0:
                self._complete(pos)
                return vel, None  # passing through: the next leg's target goes on
            self.phase = ItemPhase.HOLD
            self._timer_s = item.param1
        if self.phase is ItemPhase.HOLD:
            nav.hold()
        return self._hold(target, pos, dt_s)

    def _hold(self, target: np.ndarray, pos: np.ndarray, dt_s: float) -> Command:
        """At a waypoint, holding out its time (HOLD phase); nothing to do otherwise."""
        if self.phase is ItemPhase.HOLD:
            self._timer_s -= dt_s
            if self._timer_s <= 0:
                return self._complete(pos)
            return self.ap.fly_to(target, self._speed), None
        return np.zeros(3), None

    _NAV: ClassVar[dict[int, Callable[..., Command]]] = {
        MAV_CMD.NAV_TAKEOFF: _takeoff,
        MAV_CMD.NAV_DELAY: _delay,
        MAV_CMD.NAV_RETURN_TO_LAUNCH: _return,
        MAV_CMD.NAV_LAND: _land,
    }

    def _leg_speed_m_s(self, target: np.ndarray, pos: np.ndarray, end_m_s: float,
                       dt_s: float) -> float:
        """The leg's horizontal speed command now, with jerk-limited speed changes.

        Both autopilots plan a leg's speed with a jerk limit (PX4: MPC_JERK_AUTO with
        MPC_ACC_HOR; ArduCopter: S-curves from WPNAV_JERK and WPNAV_ACCEL): a change by
        ``dv`` takes ``dv / a + a / j`` seconds, not ``dv / a``. Speeding up (to the mission
        speed, or after a DO_CHANGE_SPEED) ramps the command's rate at the jerk limit; slowing
        down into the leg's end follows the speed from which a jerk-limited change still
        reaches the end speed in the distance left, measured where the vehicle really is.
        """
        s = self.ap.settings
        a, j = s.accel_h_m_s2, s.jerk_m_s3
        cruise = self._speed
        if a <= 0 or j <= 0:
            return cruise
        left = float(np.hypot(*(target - pos)[:2]))
        if self._px4:
            goal, a = self._px4_goal_m_s(cruise, end_m_s, left, a, j)
            if self._lock_m_s < math.inf:
                if self._px4_turning(target, pos, left):
                    goal = min(goal, self._lock_m_s)
                else:
                    self._lock_m_s = math.inf  # pointing along the leg: free to speed up
        else:
            goal = min(cruise, reach_m_s(end_m_s, left, a, j))
        v, acc = self._v_cmd_m_s, self._a_cmd_m_s2
        dv = goal - v
        if dv <= 0:
            # slowing down: the envelope is already jerk-limited
            v, acc = goal, 0.0
        else:
            want = min(a, math.sqrt(2.0 * j * dv))  # ends the change with no rate left
            acc = min(acc + j * dt_s, want) if acc < want else want
            v = min(v + acc * dt_s, goal)
        self._v_cmd_m_s, self._a_cmd_m_s2 = v, acc
        return max(v, 0.05)

    @property
    def _px4(self) -> bool:
        return self.ap.firmware.name == "px4"

    def _px4_turning(self, target: np.ndarray, pos: np.ndarray, left_m: float) -> bool:
        """PX4's PositionSmoothing::_isTurning: flying more than ~11° off the direction to
        the waypoint (cos < 0.98) at over 0.2 m/s, outside its acceptance radius. Meanwhile
        it keeps the speed it had when the leg began (a leg after a corner starts at the
        corner speed until the vehicle points along it: real PX4 SIH held ~4 m/s for 1.5 s
        after a 34° turn)."""
        vel = self.ap.body.vel_enu_m_s[:2]
        speed = float(np.hypot(*vel))
        if speed <= 1.0 or left_m <= self.ap.settings.acceptance_radius_m:
            return False
        to = (target - pos)[:2]
        return float(vel @ to) / (speed * left_m) < 0.98

    @staticmethod
    def _px4_goal_m_s(cruise_m_s: float, end_m_s: float, left_m: float, a_m_s2: float,
                      j_m_s3: float) -> tuple[float, float]:
        """PX4's leg speed now and the acceleration it speeds up with (see
        :mod:`gcs.core.motion`'s PX4 notes): its conservative slow-down envelope
        (``computeMaxSpeedFromDistance``: v^2 + (4 a^2 / j) v = 2 a d + v_end^2, never below
        v_end) and :data:`~gcs.core.motion.PX4_SPEEDUP_SHARE` of MPC_ACC_HOR."""
        allowed = float(px4_brake_reach_m_s(end_m_s, left_m, a_m_s2, 2.0 * a_m_s2 / j_m_s3))
        return min(cruise_m_s, allowed), PX4_SPEEDUP_SHARE * a_m_s2

    def pass_speed_m_s(self, target: np.ndarray, speed_m_s: float,
                       radius_m: float | None = None) -> float:
        """Speed to fly through the current waypoint at (0: stop there).

        A waypoint with no hold time followed by another waypoint is flown through (PX4: its
        acceptance radius; ArduPilot: a "fast waypoint", delay 0, cornered within
        WPNAV_RADIUS). The corner speed is PX4's ``computeMaxSpeedInWaypoint``: the tangential
        speed on the circle inscribed in the corner of opening angle alpha between the legs,
        touching both at ``radius_m`` from the waypoint, at the autopilot's share of the
        horizontal acceleration limit (PX4: MPC_XY_TRAJ_P = 0.5 of MPC_ACC_HOR,
        :attr:`~gcs.autopilot.Autopilot.corner_accel_fraction`):
        ``sqrt(share * a * r * tan(alpha / 2))`` (unlimited on a straight line, 0 for a
        reversal), and never more than the leg's speed. ArduCopter's S-curves corner by jerk
        and acceleration alike; the same formula stands in for them.
        """
        prev = self._start
        s = self.ap.settings
        radius = s.acceptance_radius_m if radius_m is None else radius_m
        for nxt in self.items[self.current + 1:]:
            if nxt.command == MAV_CMD.DO_CHANGE_SPEED and nxt.param2 > 0:
                speed_m_s = min(speed_m_s, nxt.param2)
                continue
            if nxt.command != MAV_CMD.NAV_WAYPOINT:
                return 0.0
            after = item_target_enu_m(nxt, self.ap.origin, target)
            a, b = (target - prev)[:2], (after - target)[:2]
            na, nb = float(np.hypot(*a)), float(np.hypot(*b))
            if na < 0.5 or nb < 0.5:
                return 0.0
            cos_turn = float(np.clip(a @ b / (na * nb), -1.0, 1.0))
            half_opening = 0.5 * (math.pi - math.acos(cos_turn))
            share = self.ap.firmware.corner_accel_fraction
            corner = math.inf if half_opening >= math.pi / 2 - 1e-6 else math.sqrt(
                max(0.0, share * s.accel_h_m_s2 * radius * math.tan(half_opening)))
            if self._px4 and s.jerk_m_s3 > 0:
                # PX4 plans to stop at the waypoint after: no faster than it could on the leg
                corner = min(corner, float(px4_brake_reach_m_s(
                    0.0, nb, s.accel_h_m_s2, 2.0 * s.accel_h_m_s2 / s.jerk_m_s3)))
            return min(speed_m_s, corner)
        return 0.0

    def _complete(self, pos: np.ndarray) -> Command:
        ap = self.ap
        seq = self.current
        ap.emit(Event(EventKind.REACHED, seq=seq))
        self.phase = ItemPhase.START
        if seq + 1 >= len(self.items):
            self._finish()
        else:
            self.set_current(seq + 1)
        ap.target_enu_m = pos.copy() if ap.in_air else None
        return (ap.fly_to(pos) if ap.in_air else np.zeros(3)), None

    def _finish(self) -> None:
        ap = self.ap
        self.finished = True
        ap.text("Mission finished" + (", loitering" if ap.in_air else ""))
        ap.target_enu_m = ap.stopping_point()
        ap.emit(Event(EventKind.CURRENT))
