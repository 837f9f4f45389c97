"""Parameters through MAVSDK's Param plugin: :class:`MavsdkParam`."""

from __future__ import annotations

from gcs.autopilot import Autopilot
from gcs.errors import VehicleError
from gcs.link.facets import Param
from gcs.link.mavsdk.commander import Commander


class MavsdkParam(Param):
    """Read and set one vehicle's parameters, and put back what gcs changed
    (``param``: ``ParamAsync``)."""

    def __init__(self, cmd: Commander, autopilot: Autopilot, param):
        self.cmd = cmd
        self.autopilot = autopilot
        self.plugin = param
        #: What each parameter gcs changed was before its first change (:meth:`restore`).
        self._originals: dict[str, float | int] = {}

    async def _remember(self, name: str, get) -> None:
        """Read a parameter's value before gcs first changes it, so it can be put back."""
        if name in self._originals:
            return
        try:
            self._originals[name] = await self.cmd(
                f"read {name}", lambda: get(name), attempts=2, timeout_s=3.0)
        except VehicleError as e:
            self.cmd.event(f"could not read {name} before changing it ({e.problem}): "
                           "it stays changed after the flight")

    async def read(self, name: str) -> float | None:
        try:
            return float(await self.cmd(f"read {name}",
                                        lambda: self.plugin.get_param_float(name),
                                        attempts=1, timeout_s=2.0))
        except VehicleError:
            return None

    async def set_float(self, name: str, value: float) -> None:
        await self._remember(name, self.plugin.get_param_float)
        await self.cmd(f"set {name}", lambda: self.plugin.set_param_float(name, float(value)),
                       attempts=2, timeout_s=3.0)

    async def set_int(self, name: str, value: int) -> None:
        await self._remember(name, self.plugin.get_param_int)
        await self.cmd(f"set {name}", lambda: self.plugin.set_param_int(name, int(value)),
                       attempts=2, timeout_s=3.0)

    async def configure_setpoint_loss(self) -> None:
        for name, value in self.autopilot.setpoint_loss_params().items():
            try:
                if isinstance(value, int):
                    await self.set_int(name, value)
                else:
                    await self.set_float(name, value)
                self.cmd.event(f"{name} = {value}")
            except VehicleError as e:
                self.cmd.event(f"could not set {name} = {value}: {e.problem}")

    async def restore(self) -> None:
        """Put back every parameter gcs changed (setpoint-loss behaviour, manual-input GCS id),
        so the vehicle is left as the user had it; best effort, each failure an event."""
        originals, self._originals = self._originals, {}
        for name, value in originals.items():
            setter = (self.plugin.set_param_int if isinstance(value, int)
                      else self.plugin.set_param_float)
            try:
                await self.cmd(f"restore {name}",
                               lambda s=setter, n=name, v=value: s(n, v),  # type: ignore[misc]
                               attempts=2, timeout_s=3.0)
                self.cmd.event(f"{name} restored to {value}")
            except VehicleError as e:
                self.cmd.event(f"could not restore {name} to {value}: {e.problem}")
