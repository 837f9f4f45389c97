"""A vehicle through MAVSDK 4.x (``mavsdk.asyncio``): :class:`MavsdkLink`, its facets on one
discovered ``System``."""

from __future__ import annotations

from gcs.autopilot import Autopilot
from gcs.link.interface import VehicleLink
from gcs.link.mavsdk.action import MavsdkAction
from gcs.link.mavsdk.commander import Commander
from gcs.link.mavsdk.manual_control import MavsdkManualControl
from gcs.link.mavsdk.mission import MavsdkMission
from gcs.link.mavsdk.offboard import MavsdkOffboard
from gcs.link.mavsdk.param import MavsdkParam
from gcs.link.mavsdk.telemetry import MavsdkTelemetry


class MavsdkLink(VehicleLink):
    """A vehicle through MAVSDK 4.x plugins on one discovered ``System``.

    Parameters
    ----------
    system : mavsdk.asyncio.System
    name : str
    system_id : int
    autopilot : Autopilot
    endpoint : int
        Index of the fleet endpoint the vehicle was found on (for per-endpoint tlogs).
    command_timeout_s : float
        Deadline of one command attempt, wall seconds.
    time_scale : float
        Vehicle seconds per wall second (heartbeat timeouts are in vehicle seconds).
    """

    telemetry: MavsdkTelemetry

    def __init__(self, system, name: str, system_id: int, autopilot: Autopilot, *,
                 endpoint: int = 0, command_timeout_s: float = 5.0, time_scale: float = 1.0):
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.param import ParamAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        self.system = system
        self.name = name
        self.system_id = system_id
        self.autopilot = autopilot
        self.endpoint = endpoint
        # Plugins created early: cached getters return NaN until a plugin has had a message.
        direct = MavlinkDirectAsync(system)
        mission = MissionRawAsync(system)
        self.telemetry = MavsdkTelemetry(name, autopilot, TelemetryAsync(system), mission,
                                         direct, time_scale=time_scale)
        cmd = Commander(name, system_id, self.telemetry, direct,
                        command_timeout_s=command_timeout_s)
        self.action = MavsdkAction(cmd, autopilot, ActionAsync(system))
        self.mission = MavsdkMission(cmd, autopilot, mission)
        self.param = param = MavsdkParam(cmd, autopilot, ParamAsync(system))
        self.offboard = MavsdkOffboard(cmd, self.telemetry, OffboardAsync(system))
        self.manual_control = MavsdkManualControl(cmd, autopilot, param,
                                                  ManualControlAsync(system))

    async def run(self, heartbeat_timeout_s: float = 2.5) -> None:
        await self.telemetry.run(heartbeat_timeout_s)
