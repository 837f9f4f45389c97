"""Fault doubles: a facet wrapped so that chosen commands fail or are delayed on purpose.

Each wraps one real facet of a link (``link.mission = FaultyMission(link.mission)``) and passes
every call on to it, except that ``fail[name] = exc`` raises ``exc`` the next time method
``name`` (e.g. ``"download"``) is called and ``delay[name] = seconds`` delays it. A test
subclasses one to change a single method (a tampered read-back, a refused takeoff).
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from typing import Any, Generic, TypeVar

from gcs.export.mission import MissionItem
from gcs.link.facets import Action, Geo, Mission, Ned, Offboard, Param

F = TypeVar("F")


class Faults(Generic[F]):
    """The wrapped facet ``inner`` and the faults to inject: ``fail[method] = exception``,
    ``delay[method] = seconds``."""

    def __init__(self, inner: F) -> None:
        self.inner = inner
        self.fail: dict[str, BaseException] = {}
        self.delay: dict[str, float] = {}

    async def call(self, method: str, fn: Callable[..., Awaitable[Any]], *args: Any) -> Any:
        """``fn(*args)`` after the delay and instead of the failure set for ``method``."""
        if method in self.delay:
            await asyncio.sleep(self.delay.pop(method))
        if method in self.fail:
            raise self.fail.pop(method)
        return await fn(*args)


class FaultyAction(Faults[Action], Action):
    """An :class:`~gcs.link.facets.Action` with faults."""

    async def prepare_to_arm(self) -> None:
        await self.call("prepare_to_arm", self.inner.prepare_to_arm)

    async def arm(self) -> None:
        await self.call("arm", self.inner.arm)

    async def takeoff(self, alt_m: float) -> None:
        await self.call("takeoff", self.inner.takeoff, alt_m)

    async def land(self) -> None:
        await self.call("land", self.inner.land)

    async def return_to_launch(self) -> None:
        await self.call("return_to_launch", self.inner.return_to_launch)

    async def hold(self) -> None:
        await self.call("hold", self.inner.hold)

    async def goto(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None:
        await self.call("goto", self.inner.goto, lat_deg, lon_deg, alt_amsl_m)

    async def set_speed(self, speed_m_s: float) -> None:
        await self.call("set_speed", self.inner.set_speed, speed_m_s)


class FaultyMission(Faults[Mission], Mission):
    """A :class:`~gcs.link.facets.Mission` with faults."""

    async def upload(self, items: list[MissionItem]) -> None:
        await self.call("upload", self.inner.upload, items)

    async def download(self) -> list[MissionItem]:
        return await self.call("download", self.inner.download)

    async def set_current_item(self, seq: int) -> None:
        await self.call("set_current_item", self.inner.set_current_item, seq)

    async def start(self) -> None:
        await self.call("start", self.inner.start)

    async def pause(self) -> None:
        await self.call("pause", self.inner.pause)


class FaultyParam(Faults[Param], Param):
    """A :class:`~gcs.link.facets.Param` with faults."""

    async def read(self, name: str) -> float | None:
        return await self.call("read", self.inner.read, name)

    async def configure_setpoint_loss(self) -> None:
        await self.call("configure_setpoint_loss", self.inner.configure_setpoint_loss)

    async def restore(self) -> None:
        await self.call("restore", self.inner.restore)


class FaultyOffboard(Faults[Offboard], Offboard):
    """An :class:`~gcs.link.facets.Offboard` with faults."""

    def __init__(self, inner: Offboard):
        super().__init__(inner)
        self.supported = inner.supported

    async def start(self, geo: Geo, vel_ned_m_s: Ned, accel_ned_m_s2: Ned | None = None) -> None:
        await self.call("start", self.inner.start, geo, vel_ned_m_s, accel_ned_m_s2)

    async def send(self, geo: Geo, vel_ned_m_s: Ned, accel_ned_m_s2: Ned | None = None) -> None:
        await self.call("send", self.inner.send, geo, vel_ned_m_s, accel_ned_m_s2)

    async def stop(self) -> None:
        await self.call("stop", self.inner.stop)
