"""Commands through MAVSDK's Action plugin: :class:`MavsdkAction`."""

from __future__ import annotations

import asyncio

from gcs.autopilot import MAV_CMD, Autopilot, Mode
from gcs.link.facets import Action
from gcs.link.mavsdk.commander import Commander
from gcs.link.retry import SETTLING_RESULTS


class MavsdkAction(Action):
    """Arm, takeoff, land, hold, goto, speed on one vehicle (``action``: ``ActionAsync``)."""

    def __init__(self, cmd: Commander, autopilot: Autopilot, action):
        self.cmd = cmd
        self.autopilot = autopilot
        self.plugin = action

    async def prepare_to_arm(self) -> None:
        state = self.cmd.telemetry.state
        if state.mode in self.autopilot.unready_modes and not state.armed:
            self.cmd.event(f"in {state.mode} on the ground: switching to Hold so it can arm")
            await self.hold()

    async def arm(self) -> None:
        armable = self.autopilot.armable_modes
        mode = self.cmd.telemetry.state.mode
        if armable is not None and mode not in armable:
            self.cmd.event(f"mode {mode} is not armable: switching to GUIDED")
            # MAVSDK has no "set GUIDED" call: send MAV_CMD_DO_SET_MODE (custom mode) directly.
            await self.cmd.command_long(MAV_CMD.DO_SET_MODE,
                                        *self.autopilot.set_mode_params(Mode.GUIDED),
                                        what="set mode GUIDED")
            await asyncio.sleep(0.3)
        # FAILED / TEMPORARILY_REJECTED: pre-arm checks still settling (EKF, GPS).
        await self.cmd("arm", self.plugin.arm, attempts=8, transient=SETTLING_RESULTS,
                       delay_s=1.0)

    async def takeoff(self, alt_m: float) -> None:
        await self.cmd("set takeoff altitude",
                       lambda: self.plugin.set_takeoff_altitude(float(alt_m)))
        await self.cmd("takeoff", self.plugin.takeoff, attempts=5, transient=SETTLING_RESULTS,
                       delay_s=1.0)

    async def land(self) -> None:
        await self.cmd("land", self.plugin.land)

    async def return_to_launch(self) -> None:
        await self.cmd("return to launch", self.plugin.return_to_launch)

    async def hold(self) -> None:
        await self.cmd("hold", self.plugin.hold)

    async def goto(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None:
        await self.cmd("goto", lambda: self.plugin.goto_location(
            float(lat_deg), float(lon_deg), float(alt_amsl_m), float("nan")))

    async def set_speed(self, speed_m_s: float) -> None:
        await self.cmd("change speed", lambda: self.plugin.set_current_speed(float(speed_m_s)),
                       attempts=2)
