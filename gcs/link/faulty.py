"""A test double wrapping a real link that fails or delays chosen commands on purpose."""

from __future__ import annotations

import asyncio

from gcs.link.interface import VehicleLink


class FaultyLink(VehicleLink):
    """Wraps a link: fails chosen commands on purpose.

    ``fail[name] = exc`` raises ``exc`` the next time command ``name`` (a method name, e.g.
    ``"download_mission"``) is called; ``delay[name] = seconds`` delays it. Everything else is
    passed to the wrapped link.
    """

    def __init__(self, inner: VehicleLink):
        self.inner = inner
        self.fail: dict[str, BaseException] = {}
        self.delay: dict[str, float] = {}

    def __getattr__(self, name):
        return getattr(self.inner, name)

    @property
    def state(self):  # type: ignore[override]
        return self.inner.state

    def on_position(self, fn):
        return self.inner.on_position(fn)

    async def _call(self, method: str, *args):
        if method in self.delay:
            await asyncio.sleep(self.delay.pop(method))
        if method in self.fail:
            raise self.fail.pop(method)
        return await getattr(self.inner, method)(*args)

    async def run(self, heartbeat_timeout_s: float = 2.5) -> None:
        await self.inner.run(heartbeat_timeout_s)

    async def arm(self): return await self._call("arm")
    async def takeoff(self, alt_m): return await self._call("takeoff", alt_m)
    async def land(self): return await self._call("land")
    async def return_to_launch(self): return await self._call("return_to_launch")
    async def hold(self): return await self._call("hold")
    async def goto(self, *a): return await self._call("goto", *a)
    async def set_speed(self, s): return await self._call("set_speed", s)
    async def upload_mission(self, items): return await self._call("upload_mission", items)
    async def download_mission(self): return await self._call("download_mission")
    async def set_current_item(self, seq): return await self._call("set_current_item", seq)
    async def start_mission(self): return await self._call("start_mission")
    async def pause_mission(self): return await self._call("pause_mission")
    async def start_manual(self): return await self._call("start_manual")
    async def manual_input(self, *a): return await self._call("manual_input", *a)
    async def prepare_to_arm(self): return await self._call("prepare_to_arm")
    async def configure_setpoint_loss(self): return await self._call("configure_setpoint_loss")
    async def start_setpoints(self, *a): return await self._call("start_setpoints", *a)
    async def send_setpoint(self, *a): return await self._call("send_setpoint", *a)
    async def stop_setpoints(self): return await self._call("stop_setpoints")

    @property
    def supports_setpoints(self):  # type: ignore[override]
        return self.inner.supports_setpoints
