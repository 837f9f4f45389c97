"""Setpoint following through MAVSDK's Offboard plugin: :class:`MavsdkOffboard`.

MAVSDK Offboard serves both autopilots: it maps its Offboard mode to ArduCopter's GUIDED and
sends SET_POSITION_TARGET_LOCAL_NED (position + velocity feed-forward, + acceleration), which
both PX4 offboard and ArduCopter GUIDED follow.
"""

from __future__ import annotations

import asyncio
import math

from gcs.core.trajectory import GeodeticOrigin, geodetic_to_enu
from gcs.errors import VehicleError
from gcs.link.facets import Geo, Ned, Offboard
from gcs.link.mavsdk.commander import Commander
from gcs.link.mavsdk.telemetry import MavsdkTelemetry


class MavsdkOffboard(Offboard):
    """Streams setpoints in the vehicle's local NED frame, whose geodetic origin
    ``telemetry`` estimates (``offboard``: ``OffboardAsync``)."""

    def __init__(self, cmd: Commander, telemetry: MavsdkTelemetry, offboard):
        self.cmd = cmd
        self.telemetry = telemetry
        self.plugin = offboard

    def _setpoint(self, geo: Geo, vel_ned_m_s: Ned, origin: GeodeticOrigin):
        from mavsdk.plugins.offboard import PositionNedYaw, VelocityNedYaw

        lat, lon, alt = geo
        e, n, u = (float(x) for x in geodetic_to_enu(lat, lon, alt, origin))
        heading = self.telemetry.state.heading_deg
        yaw = heading if math.isfinite(heading) else 0.0
        return (PositionNedYaw(n, e, -u, yaw), VelocityNedYaw(*map(float, vel_ned_m_s), yaw))

    async def start(self, geo: Geo, vel_ned_m_s: Ned, accel_ned_m_s2: Ned | None = None) -> None:
        # Setpoints go in the vehicle's local NED frame: its origin must be known first.
        try:
            async with asyncio.timeout(5.0):
                while self.telemetry.local_origin() is None:  # noqa: ASYNC110 - by telemetry
                    await asyncio.sleep(0.1)
        except TimeoutError:
            raise VehicleError(self.cmd.name, "no local position: cannot follow setpoints "
                                              "(use --follow mission)") from None
        # Offboard needs a setpoint stream before it is started.
        for _ in range(3):
            await self.send(geo, vel_ned_m_s, accel_ned_m_s2)
            await asyncio.sleep(0.05)
        await self.cmd("start offboard", self.plugin.start, attempts=3, delay_s=0.3)

    async def send(self, geo: Geo, vel_ned_m_s: Ned, accel_ned_m_s2: Ned | None = None) -> None:
        origin = self.telemetry.local_origin()
        if origin is None:
            raise VehicleError(self.cmd.name, "setpoint: local frame origin not known")
        pos, vel = self._setpoint(geo, vel_ned_m_s, origin)
        if accel_ned_m_s2 is None:
            await self.plugin.set_position_velocity_ned(pos, vel)
            return
        from mavsdk.plugins.offboard import AccelerationNed

        # SET_POSITION_TARGET_LOCAL_NED with position, velocity and acceleration: PX4 offboard
        # and ArduCopter GUIDED (pos-vel-accel target) both take the acceleration feed-forward.
        await self.plugin.set_position_velocity_acceleration_ned(
            pos, vel, AccelerationNed(*map(float, accel_ned_m_s2)))

    async def stop(self) -> None:
        await self.cmd("stop offboard", self.plugin.stop, attempts=2)
