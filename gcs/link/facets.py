"""The facets of a vehicle link, one small interface per capability (as MAVSDK's plugins are).

A :class:`~gcs.link.interface.VehicleLink` carries one of each; a part of gcs that only streams
setpoints receives an :class:`Offboard`, one that uploads missions a :class:`Mission`, and a
test replaces one facet by a fault double (:mod:`gcs.link.faulty`) while the rest stay real::

    Telemetry      the latest state, position listeners
    Action         arm, takeoff, land, return to launch, hold, goto, speed
    Mission        upload, read back, current item, start, pause
    Param          read, setpoint-loss parameters, put back what gcs changed
    Offboard       streamed position setpoints (PX4 offboard, ArduCopter GUIDED)
    ManualControl  pilot input (position control)

Positions are geodetic (lat_deg, lon_deg, alt_amsl_m) and velocities and accelerations NED;
each implementation converts them to its vehicle's frame.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Sequence

from gcs.export.mission import MissionItem
from gcs.link.state import VehicleState

#: A position setpoint: (lat_deg, lon_deg, alt_amsl_m).
Geo = Sequence[float]
#: A velocity (m/s) or acceleration (m/s²) in north, east, down.
Ned = Sequence[float]


class Telemetry:
    """The vehicle's latest state, kept up to date by its link, and position listeners.

    Listeners added with :meth:`on_position` are called with the state (synchronously, in the
    loop) after every position update.
    """

    def __init__(self, state: VehicleState | None = None) -> None:
        self.state = state if state is not None else VehicleState()
        self._position_listeners: list[Callable[[VehicleState], None]] = []

    def on_position(self, fn: Callable[[VehicleState], None]) -> Callable[[], None]:
        """Call ``fn(state)`` after each position update; returns a function that removes it."""
        self._position_listeners.append(fn)

        def remove() -> None:
            if fn in self._position_listeners:
                self._position_listeners.remove(fn)

        return remove

    def notify_position(self) -> None:
        """Tell the listeners that the position was updated (the link calls it)."""
        for fn in list(self._position_listeners):
            fn(self.state)


class Action(abc.ABC):
    """Commands that change what the vehicle does."""

    @abc.abstractmethod
    async def prepare_to_arm(self) -> None:
        """Leave a mode the vehicle cannot become armable in
        (:attr:`gcs.autopilot.Autopilot.unready_modes`), before waiting for its health."""

    @abc.abstractmethod
    async def arm(self) -> None: ...
    @abc.abstractmethod
    async def takeoff(self, alt_m: float) -> None:
        """Take off to ``alt_m`` metres above home."""
    @abc.abstractmethod
    async def land(self) -> None: ...
    @abc.abstractmethod
    async def return_to_launch(self) -> None: ...
    @abc.abstractmethod
    async def hold(self) -> None: ...
    @abc.abstractmethod
    async def goto(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None: ...
    @abc.abstractmethod
    async def set_speed(self, speed_m_s: float) -> None:
        """Change the current mission / goto speed (DO_CHANGE_SPEED)."""


class Mission(abc.ABC):
    """The vehicle's mission: raw items as gcs exports them."""

    @abc.abstractmethod
    async def upload(self, items: list[MissionItem]) -> None: ...
    @abc.abstractmethod
    async def download(self) -> list[MissionItem]:
        """The mission exactly as the vehicle hands it back."""
    @abc.abstractmethod
    async def set_current_item(self, seq: int) -> None: ...
    @abc.abstractmethod
    async def start(self) -> None: ...
    @abc.abstractmethod
    async def pause(self) -> None: ...


class Param(abc.ABC):
    """The vehicle's parameters, in the autopilot's own names and units."""

    @abc.abstractmethod
    async def read(self, name: str) -> float | None:
        """A parameter's value; None if the vehicle has no such parameter or it cannot be
        read."""

    @abc.abstractmethod
    async def configure_setpoint_loss(self) -> None:
        """Set what the autopilot does when setpoints stop
        (:meth:`gcs.autopilot.Autopilot.setpoint_loss_params`)."""

    @abc.abstractmethod
    async def restore(self) -> None:
        """Put back the parameters gcs changed on the vehicle (best effort)."""


class Offboard(abc.ABC):
    """Streamed position setpoints with velocity (and acceleration) feed-forward."""

    #: The vehicle can follow setpoints; False: the flight flies its mission instead.
    supported: bool = True

    @abc.abstractmethod
    async def start(self, geo: Geo, vel_ned_m_s: Ned, accel_ned_m_s2: Ned | None = None) -> None:
        """Enter setpoint following, holding the first setpoint given."""

    @abc.abstractmethod
    async def send(self, geo: Geo, vel_ned_m_s: Ned, accel_ned_m_s2: Ned | None = None) -> None:
        """One setpoint: position ``geo``, velocity feed-forward (north, east, down m/s) and,
        unless None, acceleration feed-forward (north, east, down m/s²)."""

    @abc.abstractmethod
    async def stop(self) -> None:
        """Leave setpoint following (the vehicle holds where it is)."""


class ManualControl(abc.ABC):
    """Pilot input, as a joystick gives it."""

    @abc.abstractmethod
    async def start(self) -> None:
        """Enter position control (after a short stream of neutral input)."""

    @abc.abstractmethod
    async def input(self, x: float, y: float, z: float, r: float) -> None:
        """One input: pitch ``x``, roll ``y``, throttle ``z`` (0..1, 0.5 holds), yaw ``r``."""
