"""Pilot input through MAVSDK's ManualControl plugin: :class:`MavsdkManualControl`."""

from __future__ import annotations

import asyncio

from gcs.autopilot import Autopilot
from gcs.errors import VehicleError
from gcs.link.facets import ManualControl
from gcs.link.mavsdk.commander import Commander
from gcs.link.mavsdk.param import MavsdkParam

#: MAVSDK's own system id as a ground station (its default).
GCS_SYSTEM_ID = 245


class MavsdkManualControl(ManualControl):
    """MANUAL_CONTROL input and position control (``manual``: ``ManualControlAsync``); sets
    the autopilot's GCS-id parameter through ``param`` where it only listens to one GCS."""

    def __init__(self, cmd: Commander, autopilot: Autopilot, param: MavsdkParam, manual):
        self.cmd = cmd
        self.autopilot = autopilot
        self.param = param
        self.plugin = manual

    async def _accept_input(self) -> None:
        """Make the vehicle accept this ground station's MANUAL_CONTROL (set the parameter
        naming the one GCS it listens to, where the autopilot has one)."""
        names = self.autopilot.gcs_sysid_params
        for name in names:
            try:
                await self.param.set_int(name, GCS_SYSTEM_ID)
            except VehicleError:
                continue
            self.cmd.event(f"{name} = {GCS_SYSTEM_ID}: manual input from gcs accepted")
            return
        if names:
            self.cmd.event(f"could not set the GCS system id parameter: the vehicle may ignore "
                           f"manual input from gcs (set {names[0]} to {GCS_SYSTEM_ID})")

    async def start(self) -> None:
        await self._accept_input()
        # Position control needs a stream of inputs first (else the autopilot refuses).
        for _ in range(5):
            await self.input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.05)
        await self.cmd("start position control", self.plugin.start_position_control)

    async def input(self, x: float, y: float, z: float, r: float) -> None:
        await self.plugin.set_manual_control_input(float(x), float(y), float(z), float(r))
