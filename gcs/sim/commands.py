"""COMMAND_LONG / COMMAND_INT of one simulated vehicle: a table from MAV_CMD to its handler.

Each handler reads the command's params the way the autopilot does, asks the
:class:`~gcs.sim.autopilot.SimAutopilot` (never writes into its state) and returns the
MAV_RESULT to ACK with, plus the message to send after the ACK if the command asks for one
(MESSAGE_INTERVAL, the requested message, HOME_POSITION). A command that is not in the table is
UNSUPPORTED.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from gcs.autopilot import MAV_CMD, MAV_FRAME, MAV_RESULT, Mode
from gcs.sim.autopilot import FORCE_MAGIC, SimAutopilot
from gcs.sim.mission import GLOBAL_FRAMES
from gcs.sim.streams import Streams
from gcs.sim.telemetry import Telemetry

#: Frames whose altitude is relative to home.
_RELATIVE = (MAV_FRAME.GLOBAL_RELATIVE_ALT, MAV_FRAME.GLOBAL_RELATIVE_ALT_INT)


@dataclass(frozen=True)
class Command:
    """One received command: its params (5/6 as degrees, NaN when unset) and frame."""

    command: int
    p: tuple[float, float, float, float, float, float, float]
    frame: int | None  # None for COMMAND_LONG

    @property
    def relative_alt(self) -> bool:
        return self.frame in _RELATIVE


class VehicleEndpoint(Protocol):
    """What a handler reaches of the vehicle's MAVLink endpoint: the autopilot it commands, the
    telemetry and stream rates it answers from, and the message encoder."""

    ap: SimAutopilot
    telemetry: Telemetry
    streams: Streams
    mav: Any


Reply = tuple[int, Any]  # (MAV_RESULT, message to send after the ACK or None)
Handler = Callable[[VehicleEndpoint, Command], Reply]


def _arm_disarm(ep: VehicleEndpoint, c: Command) -> Reply:
    force = abs(c.p[1] - FORCE_MAGIC) < 0.5
    return (ep.ap.arm(force=force) if c.p[0] >= 0.5 else ep.ap.disarm(force=force)), None


def _amsl(ep: VehicleEndpoint, c: Command, alt_m: float) -> float:
    """An altitude param as AMSL metres (a relative frame's is above home)."""
    if c.relative_alt and math.isfinite(alt_m):
        return alt_m + ep.ap.vehicle.origin.alt_m + float(ep.ap.vehicle.home_enu_m[2])
    return alt_m


def _takeoff(ep: VehicleEndpoint, c: Command) -> Reply:
    alt = c.p[6]
    if ep.ap.firmware.takeoff_alt_is_amsl:
        alt = _amsl(ep, c, alt)
    return ep.ap.takeoff(alt if math.isfinite(alt) else None), None


def _set_mode(ep: VehicleEndpoint, c: Command) -> Reply:
    mode = ep.ap.firmware.decode_set_mode(c.p[0], c.p[1], c.p[2])
    return (MAV_RESULT.DENIED if mode is None else ep.ap.set_mode(mode)), None


def _mission_start(ep: VehicleEndpoint, c: Command) -> Reply:
    return ep.ap.start_mission(int(c.p[0]) if c.p[0] > 0 else None), None


def _pause_continue(ep: VehicleEndpoint, c: Command) -> Reply:
    return (ep.ap.set_mode(Mode.HOLD) if c.p[0] < 0.5 else ep.ap.start_mission()), None


def _set_mission_current(ep: VehicleEndpoint, c: Command) -> Reply:
    ok = ep.ap.executor.jump_to(int(c.p[0]))
    return (MAV_RESULT.ACCEPTED if ok else MAV_RESULT.DENIED), ep.telemetry.mission_current()


def _reposition(ep: VehicleEndpoint, c: Command) -> Reply:
    alt = _amsl(ep, c, c.p[6])
    return ep.ap.reposition(c.p[4], c.p[5], alt, c.p[0] if c.p[0] > 0 else None), None


def _change_speed(ep: VehicleEndpoint, c: Command) -> Reply:
    return ep.ap.change_speed(c.p[1]), None


def _set_home(ep: VehicleEndpoint, c: Command) -> Reply:
    if c.p[0] >= 0.5:
        ep.ap.vehicle.set_home()
        return MAV_RESULT.ACCEPTED, ep.telemetry.home_position()
    lat, lon, alt = c.p[4], c.p[5], c.p[6]
    if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(alt)):
        return MAV_RESULT.FAILED, ep.telemetry.home_position()
    ep.ap.vehicle.set_home(ep.ap.vehicle.enu(lat, lon, alt))
    return MAV_RESULT.ACCEPTED, ep.telemetry.home_position()


def _set_message_interval(ep: VehicleEndpoint, c: Command) -> Reply:
    return ep.streams.set_interval(int(c.p[0]), c.p[1]), None


def _get_message_interval(ep: VehicleEndpoint, c: Command) -> Reply:
    us = ep.streams.interval_us(int(c.p[0]))
    if us is None:
        return MAV_RESULT.UNSUPPORTED, None
    return MAV_RESULT.ACCEPTED, ep.mav.message_interval_encode(int(c.p[0]), us)


def _request_message(ep: VehicleEndpoint, c: Command) -> Reply:
    builder = ep.telemetry.builders.get(int(c.p[0]))
    if builder is None:
        return MAV_RESULT.UNSUPPORTED, None
    return MAV_RESULT.ACCEPTED, builder()


def _land(ep: VehicleEndpoint, c: Command) -> Reply:
    return ep.ap.land(), None


def _return_to_launch(ep: VehicleEndpoint, c: Command) -> Reply:
    return ep.ap.return_to_launch(), None


def _hold(ep: VehicleEndpoint, c: Command) -> Reply:
    return ep.ap.set_mode(Mode.HOLD), None


def _capabilities(ep: VehicleEndpoint, c: Command) -> Reply:
    return MAV_RESULT.ACCEPTED, ep.telemetry.autopilot_version()


def _home_position(ep: VehicleEndpoint, c: Command) -> Reply:
    return MAV_RESULT.ACCEPTED, ep.telemetry.home_position()


COMMANDS: dict[int, Handler] = {
    MAV_CMD.COMPONENT_ARM_DISARM: _arm_disarm,
    MAV_CMD.NAV_TAKEOFF: _takeoff,
    MAV_CMD.NAV_LAND: _land,
    MAV_CMD.NAV_RETURN_TO_LAUNCH: _return_to_launch,
    MAV_CMD.NAV_LOITER_UNLIM: _hold,
    MAV_CMD.DO_SET_MODE: _set_mode,
    MAV_CMD.MISSION_START: _mission_start,
    MAV_CMD.DO_PAUSE_CONTINUE: _pause_continue,
    MAV_CMD.DO_SET_MISSION_CURRENT: _set_mission_current,
    MAV_CMD.DO_REPOSITION: _reposition,
    MAV_CMD.DO_CHANGE_SPEED: _change_speed,
    MAV_CMD.DO_SET_HOME: _set_home,
    MAV_CMD.SET_MESSAGE_INTERVAL: _set_message_interval,
    MAV_CMD.GET_MESSAGE_INTERVAL: _get_message_interval,
    MAV_CMD.REQUEST_MESSAGE: _request_message,
    MAV_CMD.REQUEST_AUTOPILOT_CAPABILITIES: _capabilities,
    MAV_CMD.GET_HOME_POSITION: _home_position,
}


def from_command_long(msg) -> Command:
    p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
    return Command(msg.command, p, None)


def from_command_int(msg) -> Command:
    """COMMAND_INT: x/y as degrees in global frames (0/0 there: unset, NaN)."""
    is_global = msg.frame in GLOBAL_FRAMES
    lat = msg.x / 1e7 if is_global else float(msg.x)
    lon = msg.y / 1e7 if is_global else float(msg.y)
    if msg.x == 0 and msg.y == 0 and is_global:
        lat = lon = math.nan
    return Command(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, lat, lon, msg.z),
                   msg.frame)


def run_command(ep: VehicleEndpoint, c: Command) -> Reply:
    """The reply to ``c``."""
    handler = COMMANDS.get(c.command)
    return (MAV_RESULT.UNSUPPORTED, None) if handler is None else handler(ep, c)
