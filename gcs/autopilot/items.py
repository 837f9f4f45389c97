"""The raw mission item every stage shares (the fields of MISSION_ITEM_INT / MAVSDK MissionRaw).

Export encodes plans into these, fly uploads and compares them, the simulator stores and flies
them; each autopilot's :meth:`~gcs.autopilot.base.Autopilot.quantise` says what it keeps of one.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MissionItem:
    """One raw MAVLink mission item.

    ``x``/``y`` are latitude/longitude in degrees * 1e7 (int), ``z`` metres (relative to home
    for the relative-altitude frames, AMSL for the global ones). Unused params are 0, except
    yaw (param4) of navigation items on PX4, which is NaN ("keep the current heading").
    """

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0
