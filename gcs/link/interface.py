"""The interface every vehicle link implements: :class:`VehicleLink`.

The rest of :mod:`gcs.fly` only talks to vehicles through it, so the same flight logic runs on
MAVSDK (:class:`~gcs.link.mavsdk_link.MavsdkLink`), on an in-process simulated vehicle in
virtual time, or behind the fault-injecting :class:`~gcs.link.faulty.FaultyLink`.
"""

from __future__ import annotations

import abc
import asyncio
import dataclasses
import logging
from collections.abc import Callable
from typing import Any

from gcs.autopilot import Autopilot
from gcs.errors import LinkLost
from gcs.export.mission import MissionItem
from gcs.link.state import VehicleState

log = logging.getLogger(__name__)


def mission_item_from(item: Any) -> MissionItem:
    """A :class:`MissionItem` from anything with its fields (e.g. a MAVSDK MissionRaw item)."""
    return MissionItem(**{f.name: getattr(item, f.name) for f in dataclasses.fields(MissionItem)})


class VehicleLink(abc.ABC):
    """One vehicle: state kept up to date by :meth:`run`, and commands.

    ``name`` identifies it in messages; ``autopilot`` is its :class:`Autopilot` adapter.
    Listeners added with :meth:`on_position` are called (synchronously, in the loop) after
    every position update. Setpoints (:meth:`start_setpoints`, :meth:`send_setpoint`) are
    geodetic positions with NED velocities; each link converts them to its vehicle's frame.
    """

    name: str
    system_id: int
    autopilot: Autopilot
    state: VehicleState

    def __init__(self) -> None:
        self._position_listeners: list[Callable[[VehicleLink], None]] = []

    def on_position(self, fn: Callable[[VehicleLink], None]) -> Callable[[], None]:
        """Call ``fn(link)`` after each position update; returns a function that removes it."""
        self._position_listeners.append(fn)

        def remove() -> None:
            if fn in self._position_listeners:
                self._position_listeners.remove(fn)

        return remove

    def _notify_position(self) -> None:
        for fn in list(self._position_listeners):
            fn(self)

    @abc.abstractmethod
    async def run(self, heartbeat_timeout_s: float) -> None:
        """Keep :attr:`state` current until cancelled."""

    @abc.abstractmethod
    async def arm(self) -> None: ...
    @abc.abstractmethod
    async def takeoff(self, alt_m: float) -> None: ...
    @abc.abstractmethod
    async def land(self) -> None: ...
    @abc.abstractmethod
    async def return_to_launch(self) -> None: ...
    @abc.abstractmethod
    async def hold(self) -> None: ...
    @abc.abstractmethod
    async def goto(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None: ...
    @abc.abstractmethod
    async def set_speed(self, speed_m_s: float) -> None: ...
    @abc.abstractmethod
    async def upload_mission(self, items: list[MissionItem]) -> None: ...
    @abc.abstractmethod
    async def download_mission(self) -> list[MissionItem]: ...
    @abc.abstractmethod
    async def set_current_item(self, seq: int) -> None: ...
    @abc.abstractmethod
    async def start_mission(self) -> None: ...
    @abc.abstractmethod
    async def pause_mission(self) -> None: ...
    @abc.abstractmethod
    async def start_manual(self) -> None: ...
    @abc.abstractmethod
    async def manual_input(self, x: float, y: float, z: float, r: float) -> None: ...

    # Trajectory following. Links that cannot follow setpoints leave these unimplemented
    # (the flight then flies the mission instead).
    supports_setpoints: bool = False

    async def prepare_to_arm(self) -> None:
        """Leave a mode the vehicle cannot become armable in (its adapter knows which); by
        default there is none."""
        return None

    async def configure_setpoint_loss(self) -> None:
        """Set what the autopilot does when setpoints stop (its adapter's parameters)."""
        raise NotImplementedError

    async def restore_params(self) -> None:
        """Put back the parameters gcs changed on the vehicle; by default it changed none."""
        return None

    async def read_param(self, name: str) -> float | None:
        """A parameter's value in the autopilot's units; None if the vehicle has no such
        parameter or it cannot be read (by default no parameter can)."""
        return None

    async def start_setpoints(self, geo, vel_ned_m_s, accel_ned_m_s2=None) -> None:
        """Enter offboard / guided setpoint following, holding the first setpoint given."""
        raise NotImplementedError

    async def send_setpoint(self, geo, vel_ned_m_s, accel_ned_m_s2=None) -> None:
        """One setpoint: position ``geo`` = (lat_deg, lon_deg, alt_amsl_m), velocity
        feed-forward (north, east, down m/s) and, unless None, acceleration feed-forward
        (north, east, down m/s²)."""
        raise NotImplementedError

    async def stop_setpoints(self) -> None:
        """Leave setpoint following (the vehicle holds where it is)."""
        raise NotImplementedError

    def event(self, text: str) -> None:
        self.state.events.append((asyncio.get_running_loop().time(), text))
        log.info("vehicle %s: %s", self.name, text)

    def require_alive(self, what: str) -> None:
        if not self.state.link_alive:
            raise LinkLost(self.name, f"{what}: no heartbeat")
