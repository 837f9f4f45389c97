"""The simulated autopilot's mission: flying the stored items one by one.

:class:`MissionExecutor` keeps the current item's progress and the mission speed, and in
mission mode turns the current item into a velocity command for the airframe: a navigation
item is flown in :class:`ItemPhase` steps (go there, descend for a land item, hold for the
item's time), DO_ items take effect at once. The items themselves are a
:class:`~gcs.sim.store.MissionStore`'s; how a leg to a waypoint-like item is flown is the
autopilot's own (:mod:`gcs.sim.legs`: PX4's flight task, ArduCopter's waypoint navigation).
It works on the vehicle's body (:class:`~gcs.sim.vehicle.VehicleBody`) and return to launch.
Pure: the autopilot calls :meth:`MissionExecutor.step` with an explicit ``dt_s``.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from gcs.autopilot import MAV_CMD, MAV_MISSION_TYPE
from gcs.sim.events import Event, EventKind
from gcs.sim.guidance import ReturnToLaunch
from gcs.sim.legs import leg_flight_for
from gcs.sim.mission import NAV_COMMANDS, MissionItem, item_target_enu_m
from gcs.sim.store import MissionStore
from gcs.sim.vehicle import VehicleBody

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
    """Mission execution for one vehicle (see the module docstring)."""

    def __init__(self, vehicle: VehicleBody, rtl: ReturnToLaunch):
        self.vehicle = vehicle
        self.rtl = rtl
        self.store = MissionStore(vehicle)
        self.flight = leg_flight_for(vehicle)
        #: Speed set by DO_CHANGE_SPEED (item or command), m/s; None: the cruise speed.
        self.speed_m_s: float | None = None
        self.phase = ItemPhase.START
        self._timer_s = 0.0
        self._target: np.ndarray | None = None
        #: Left of the autopilot's mission start latency, s.
        self._starting_s = 0.0

    @property
    def tracks_target(self) -> bool:
        """The legs are flown on a moving target of the autopilot's own (ArduCopter)."""
        return self.flight.tracks_target

    def replace(self, mission_type: int, items: list[MissionItem]) -> None:
        """Replace the stored items of one type (after a completed upload; [] clears them)."""
        self.store.replace(mission_type, items)
        if mission_type == MAV_MISSION_TYPE.MISSION:
            self.phase = ItemPhase.START
            self.speed_m_s = None

    # --- progress ------------------------------------------------------------------------------
    def jump_to(self, seq: int) -> bool:
        """MISSION_SET_CURRENT: restart at ``seq``; False if out of range."""
        if not 0 <= seq < max(len(self.store.items), 1):
            return False
        self.store.set_current(seq)
        self.store.finished = False
        self.phase = ItemPhase.START
        return True

    def begin(self, first: int | None) -> bool:
        """Prepare to fly from ``first`` (or where it stands); False if it is out of range."""
        store, fw = self.store, self.vehicle.firmware
        if first is not None:
            if not 0 <= first < len(store.items):
                return False
            store.set_current(first)
        elif store.finished:
            store.set_current(0)
        if store.current < fw.first_mission_seq:
            store.set_current(fw.first_mission_seq)
        store.finished = False
        self.phase = ItemPhase.START
        # real PX4 SIH got going ~0.5 s later than its mission model has it
        self._starting_s = float(fw.mission_start_latency_s)
        return True

    def wants_liftoff(self) -> bool:
        """The current item takes the vehicle (back) into the air."""
        store = self.store
        items = store.items
        return (not store.finished and 0 <= store.current < len(items)
                and items[store.current].command in _FLYING_ITEMS)

    # --- flying ---------------------------------------------------------------------------------
    def step(self, dt_s: float) -> Command:
        """The velocity command for this step in mission mode."""
        v, store = self.vehicle, self.store
        items = store.items
        pos = v.body.pos_enu_m
        if store.finished or not 0 <= store.current < len(items):
            if not store.finished and items:
                self._finish()
            if v.body.landed:
                return np.zeros(3), None
            if v.target_enu_m is None:
                v.target_enu_m = v.stopping_point()
            return v.fly_to(v.target_enu_m), None
        if self._starting_s > 0:
            self._starting_s -= dt_s
            if v.target_enu_m is None:
                v.target_enu_m = v.stopping_point()
            return v.fly_to(v.target_enu_m), None
        item = items[store.current]
        if self.phase is ItemPhase.START:
            self._begin_item(item, pos)
        cmd = item.command
        if cmd == MAV_CMD.DO_CHANGE_SPEED and item.param2 > 0:
            self.set_speed(min(item.param2, v.settings.speed_h_m_s))
        if cmd not in NAV_COMMANDS:  # DO_/CONDITION_ items: take effect at once
            if self.flight.do_items_with_next:
                # ArduPilot runs them as the next navigation item starts, in the same loop
                self._complete(pos)
                return self.step(dt_s)
            return self._complete(pos)
        return self._NAV[cmd](self, item, pos, dt_s) if cmd in self._NAV else (
            self._waypoint(item, pos, dt_s))

    def _begin_item(self, item: MissionItem, pos: np.ndarray) -> None:
        v = self.vehicle
        cmd = item.command
        self.phase = ItemPhase.GO
        self._timer_s = 0.0
        target = item_target_enu_m(item, v.origin, pos)
        if cmd == MAV_CMD.NAV_TAKEOFF:
            target[:2] = pos[:2]
        if cmd == MAV_CMD.NAV_LAND and item.x == 0 and item.y == 0:
            target[2] = pos[2]
        if cmd in (MAV_CMD.NAV_DELAY, MAV_CMD.NAV_RETURN_TO_LAUNCH):
            target = v.stopping_point()
        if cmd == MAV_CMD.NAV_RETURN_TO_LAUNCH:
            self.rtl.start()
        self._target = target
        self.flight.begin(item, pos.copy(), target, self.store.items[self.store.current + 1:],
                          self._speed)

    def set_speed(self, speed_m_s: float) -> None:
        """DO_CHANGE_SPEED (item or command): the horizontal speed from now on, m/s."""
        self.speed_m_s = speed_m_s
        self.flight.set_speed(speed_m_s)

    @property
    def _speed(self) -> float:
        return self.speed_m_s or self.vehicle.settings.cruise_h_m_s

    def _takeoff(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        assert self._target is not None
        if pos[2] >= self._target[2] - self.vehicle.settings.alt_acceptance_m:
            return self._complete(pos)
        return self.vehicle.climb_to(self._target, self._speed), None

    def _delay(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        assert self._target is not None
        self._timer_s += dt_s
        if self._timer_s >= max(item.param1, 0.0):
            return self._complete(pos)
        return self.vehicle.fly_to(self._target), None

    def _return(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        if self.vehicle.body.landed and self.rtl.landing:
            return self._complete(pos)
        if self.vehicle.body.landed:
            return np.zeros(3), None
        return self.rtl.velocity()

    def _land(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        v = self.vehicle
        target = self._target
        assert target is not None
        if self.phase is ItemPhase.GO:
            if float(np.hypot(*(target[:2] - pos[:2]))) <= 0.5:
                self.phase = ItemPhase.DESCEND
                v.target_enu_m = target.copy()
            else:
                level = np.array([target[0], target[1], pos[2]])
                return v.fly_to(level, self._speed), v.yaw_towards(target)
        if v.body.landed:
            return self._complete(pos)
        return v.land_velocity(), None

    def _waypoint(self, item: MissionItem, pos: np.ndarray, dt_s: float) -> Command:
        """Waypoint-like items: go there (the autopilot's leg flight), then hold for the
        item's time."""
        target = self._target
        assert target is not None
        if self.phase is ItemPhase.GO:
            command, reached = self.flight.fly(item, pos, dt_s, self._speed)
            if not reached:
                assert command is not None
                return command
            hold_s = _hold_s(item)
            if hold_s <= 0:
                done = self._complete(pos)
                return done if command is None else command  # passing through: it goes on
            self.phase = ItemPhase.HOLD
            self._timer_s = hold_s
        if self.phase is ItemPhase.HOLD:
            self.flight.hold()
            self._timer_s -= dt_s
            if self._timer_s <= 0:
                return self._complete(pos)
            return self.vehicle.fly_to(target, self._speed), None
        return np.zeros(3), None

    _NAV: ClassVar[dict[int, Callable[..., Command]]] = {
        MAV_CMD.NAV_TAKEOFF: _takeoff,
        MAV_CMD.NAV_DELAY: _delay,
        MAV_CMD.NAV_RETURN_TO_LAUNCH: _return,
        MAV_CMD.NAV_LAND: _land,
    }

    def _complete(self, pos: np.ndarray) -> Command:
        v, store = self.vehicle, self.store
        seq = store.current
        v.emit(Event(EventKind.REACHED, seq=seq))
        self.phase = ItemPhase.START
        if seq + 1 >= len(store.items):
            self._finish()
        else:
            store.set_current(seq + 1)
        v.target_enu_m = pos.copy() if v.in_air else None
        return (v.fly_to(pos) if v.in_air else np.zeros(3)), None

    def _finish(self) -> None:
        v = self.vehicle
        self.store.finished = True
        v.text("Mission finished" + (", loitering" if v.in_air else ""))
        v.target_enu_m = v.stopping_point()
        v.emit(Event(EventKind.CURRENT))


def _hold_s(item: MissionItem) -> float:
    """How long the vehicle holds at a waypoint-like item once there, s."""
    if item.command == MAV_CMD.NAV_LOITER_UNLIM:
        return float("inf")
    if item.command in (MAV_CMD.NAV_WAYPOINT, MAV_CMD.NAV_LOITER_TIME):
        return float(item.param1)
    return 0.0
