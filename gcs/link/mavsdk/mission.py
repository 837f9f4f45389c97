"""Missions through MAVSDK's MissionRaw plugin: :class:`MavsdkMission`."""

from __future__ import annotations

from gcs.autopilot import Autopilot
from gcs.export.mission import MissionItem
from gcs.link.facets import Mission
from gcs.link.interface import mission_item_from
from gcs.link.mavsdk.commander import Commander


class MavsdkMission(Mission):
    """Upload, read back and run one vehicle's mission (``mission``: ``MissionRawAsync``)."""

    def __init__(self, cmd: Commander, autopilot: Autopilot, mission):
        self.cmd = cmd
        self.autopilot = autopilot
        self.plugin = mission
        self.uploaded_count = 0

    async def upload(self, items: list[MissionItem]) -> None:
        from mavsdk.plugins.mission_raw import MissionItem as RawItem

        raw = [RawItem(**vars(self.autopilot.to_wire(it))) for it in items]
        await self.cmd("mission upload", lambda: self.plugin.upload_mission(raw),
                       attempts=2, timeout_s=max(10.0, 0.2 * len(raw)),
                       transient={"BUSY", "TIMEOUT"})
        self.uploaded_count = len(items)

    async def download(self) -> list[MissionItem]:
        got = await self.cmd("mission download", self.plugin.download_mission, attempts=2,
                             timeout_s=max(10.0, 0.2 * self.uploaded_count),
                             transient={"BUSY", "TIMEOUT"})
        return [mission_item_from(it) for it in got]

    async def set_current_item(self, seq: int) -> None:
        await self.cmd("set current item", lambda: self.plugin.set_current_mission_item(seq))

    async def start(self) -> None:
        # PX4 sometimes answers DENIED straight after an upload; a retry a second later works.
        await self.cmd("start mission", self.plugin.start_mission, attempts=5, delay_s=1.0)

    async def pause(self) -> None:
        await self.cmd("pause mission", self.plugin.pause_mission)
