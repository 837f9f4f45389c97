"""Mission items as the simulated vehicle stores them, and where each one sends the vehicle.

Items are kept the way MISSION_ITEM_INT carries them (x/y integer degrees * 1e7, z metres),
whatever message brought them; legacy float MISSION_ITEMs are converted on arrival and back on
download. :func:`item_target_enu_m` turns an item's position into the vehicle's local ENU frame.
Pure: no I/O, no clock.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.autopilot.items import MissionItem as PlanItem
from gcs.core.trajectory import GeodeticOrigin

#: Frames whose z is relative to home (terrain frames are taken as relative: the ground is flat).
RELATIVE_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
#: Frames whose z is AMSL.
ABSOLUTE_FRAMES = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}
#: Frames that carry latitude/longitude in x/y.
GLOBAL_FRAMES = RELATIVE_FRAMES | ABSOLUTE_FRAMES
#: Frames the simulator accepts in uploads (MISSION = no position, for DO_ commands).
SUPPORTED_FRAMES = GLOBAL_FRAMES | {mavlink.MAV_FRAME_MISSION, mavlink.MAV_FRAME_LOCAL_NED}

NAV_COMMANDS = {
    mavlink.MAV_CMD_NAV_WAYPOINT,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM,
    mavlink.MAV_CMD_NAV_LOITER_TIME,
    mavlink.MAV_CMD_NAV_LOITER_TURNS,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_DELAY,
    mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
}


@dataclass(frozen=True)
class MissionItem(PlanItem):
    """One stored mission item: gcs's MISSION_ITEM_INT fields plus the wire conversions."""

    @classmethod
    def from_int_message(cls, m) -> MissionItem:
        """From a decoded MISSION_ITEM_INT."""
        return cls(
            m.seq, m.frame, m.command, m.current, m.autocontinue,
            m.param1, m.param2, m.param3, m.param4, int(m.x), int(m.y), float(m.z),
            getattr(m, "mission_type", 0),
        )  # fmt: skip

    @classmethod
    def from_float_message(cls, m) -> MissionItem:
        """From a decoded legacy MISSION_ITEM (x/y degrees as floats, when the frame is global)."""
        is_global = m.frame in GLOBAL_FRAMES
        x = round(m.x * 1e7) if is_global else round(m.x)
        y = round(m.y * 1e7) if is_global else round(m.y)
        return cls(
            m.seq, to_int_frame(m.frame), m.command, m.current, m.autocontinue,
            m.param1, m.param2, m.param3, m.param4, x, y, float(m.z),
            getattr(m, "mission_type", 0),
        )  # fmt: skip

    def float_xy(self) -> tuple[float, float]:
        """x/y as the legacy MISSION_ITEM carries them (degrees for global frames)."""
        if self.frame in GLOBAL_FRAMES:
            return self.x / 1e7, self.y / 1e7
        return float(self.x), float(self.y)

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)


def to_int_frame(frame: int) -> int:
    """The *_INT spelling of a global frame (MAVSDK and PX4 store those)."""
    return {
        mavlink.MAV_FRAME_GLOBAL: mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }.get(frame, frame)


def item_problem(item: MissionItem) -> int | None:
    """MAV_MISSION_RESULT error for an item the vehicle cannot take, or None if it is fine."""
    if item.frame not in SUPPORTED_FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if item.command in NAV_COMMANDS and item.frame in GLOBAL_FRAMES:
        if not (-90e7 <= item.x <= 90e7):
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not (-180e7 <= item.y <= 180e7):
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
        if not np.isfinite(item.z):
            return mavlink.MAV_MISSION_INVALID_PARAM7
    return None


def item_target_enu_m(
    item: MissionItem, origin: GeodeticOrigin, current_enu_m: np.ndarray
) -> np.ndarray:
    """Where the item sends the vehicle, in the ENU frame of ``origin`` (the vehicle's home), m.

    Latitude and longitude 0/0 mean "here" (as for takeoff and land items); altitude comes from
    ``z`` by the item's frame (relative to home, or AMSL). Non-global frames keep the position.
    """
    here = np.asarray(current_enu_m, dtype=float)
    if item.frame not in GLOBAL_FRAMES:
        return here.copy()
    if item.frame in ABSOLUTE_FRAMES:
        up = item.z - origin.alt_m
    else:
        up = item.z
    if item.x == 0 and item.y == 0:
        return np.array([here[0], here[1], up])
    e, n, _u = origin.frame.to_enu(item.x / 1e7, item.y / 1e7, origin.alt_m)
    return np.array([float(e), float(n), up])
