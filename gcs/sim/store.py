"""The simulated autopilot's stored mission, fence and rally items, and the current item.

:class:`MissionStore` keeps the items as the autopilot keeps them (ArduPilot: whole
centimetres, whole-second delays, home in item 0) and the current sequence number; flying them
is :class:`gcs.sim.executor.MissionExecutor`'s. Pure.
"""

from __future__ import annotations

from gcs.autopilot import MAV_CMD, MAV_FRAME, MAV_MISSION_TYPE
from gcs.sim.events import Event, EventKind
from gcs.sim.mission import MissionItem
from gcs.sim.vehicle import VehicleBody


class MissionStore:
    """Mission storage for one vehicle (:class:`~gcs.sim.vehicle.VehicleBody`)."""

    def __init__(self, vehicle: VehicleBody):
        self.vehicle = vehicle
        self.missions: dict[int, list[MissionItem]] = {
            MAV_MISSION_TYPE.MISSION: [], MAV_MISSION_TYPE.FENCE: [], MAV_MISSION_TYPE.RALLY: [],
        }
        self.current = 0
        self.finished = False

    @property
    def items(self) -> list[MissionItem]:
        return self.missions[MAV_MISSION_TYPE.MISSION]

    def replace(self, mission_type: int, items: list[MissionItem]) -> None:
        """Replace the stored items of one type (after a completed upload; [] clears them)."""
        if mission_type != MAV_MISSION_TYPE.MISSION:
            self.missions[mission_type] = list(items)
            return
        fw = self.vehicle.firmware
        # Kept as the autopilot keeps them (ArduPilot: whole centimetres, whole-second delays).
        items = [fw.quantise(it) for it in items]
        if fw.home_at_seq0 and items:
            # ArduPilot keeps home in item 0 and overwrites whatever was uploaded there.
            items = [self.home_item(), *items[1:]]
        self.missions[mission_type] = list(items)
        self.current = 0
        self.finished = False
        self.vehicle.emit(Event(EventKind.CURRENT))

    def home_item(self) -> MissionItem:
        """Home as ArduPilot reports it in item 0: frame 0 (GLOBAL, AMSL), even over
        MISSION_ITEM_INT."""
        lat, lon, alt = self.vehicle.geodetic(self.vehicle.home_enu_m)
        return MissionItem(
            0, MAV_FRAME.GLOBAL, MAV_CMD.NAV_WAYPOINT, 0, 1,
            0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), alt,
        )  # fmt: skip

    def for_download(self, mission_type: int) -> list[MissionItem]:
        """Items as a download returns them (ArduPilot: home in item 0)."""
        items = self.missions[mission_type]
        if mission_type == MAV_MISSION_TYPE.MISSION and self.vehicle.firmware.home_at_seq0:
            return [self.home_item(), *items[1:]]
        return items

    def refusal(self) -> str | None:
        """Why the mission cannot start now (None: it can)."""
        if not self.items or (self.vehicle.firmware.home_at_seq0 and len(self.items) < 2):
            return "no mission available"
        return None

    def set_current(self, seq: int) -> None:
        self.current = seq
        self.vehicle.emit(Event(EventKind.CURRENT))
