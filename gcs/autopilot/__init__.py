"""Autopilot knowledge in one place: what differs between PX4 and ArduPilot Copter.

Export, fly and the simulator all ask an :class:`Autopilot` instead of comparing names::

    base.py       Autopilot: mission layout, stored precision (quantise), modes, parameters
    px4.py        Px4
    ardupilot.py  ArduPilot (Copter)
    modes.py      Mode: the behaviours both have, encoded by each its own way
    items.py      MissionItem: the raw mission item every stage shares
    mavlink.py    IntEnums from pymavlink's dialect (MAV_CMD.NAV_WAYPOINT, MAV_FRAME, ...)

Pure: no I/O, no asyncio, no MAVSDK.
"""

from __future__ import annotations

from gcs.autopilot.ardupilot import ArduPilot
from gcs.autopilot.base import Autopilot, Param, ParamNames
from gcs.autopilot.items import MissionItem
from gcs.autopilot.mavlink import (
    COPTER_MODE,
    MAV_AUTOPILOT,
    MAV_CMD,
    MAV_FRAME,
    MAV_LANDED_STATE,
    MAV_MISSION_RESULT,
    MAV_MISSION_TYPE,
    MAV_MODE_FLAG,
    MAV_PARAM_TYPE,
    MAV_RESULT,
    MAV_SEVERITY,
    MAV_STATE,
    MAV_TYPE,
    POSITION_TARGET_TYPEMASK,
)
from gcs.autopilot.modes import Mode
from gcs.autopilot.px4 import OffboardLossAction, Px4

PX4 = Px4()
ARDUPILOT = ArduPilot()
AUTOPILOTS: dict[str, Autopilot] = {a.name: a for a in (PX4, ARDUPILOT)}


def autopilot_for(name: str | Autopilot) -> Autopilot:
    """The :class:`Autopilot` called ``name`` (``"px4"`` or ``"ardupilot"``, any case).

    Raises
    ------
    ValueError
        For any other name (the message lists the known ones).
    """
    if isinstance(name, Autopilot):
        return name
    try:
        return AUTOPILOTS[str(name).lower()]
    except KeyError:
        raise ValueError(
            f"autopilot must be one of {', '.join(sorted(AUTOPILOTS))}, not {name!r}"
        ) from None


__all__ = [
    "ARDUPILOT",
    "AUTOPILOTS",
    "COPTER_MODE",
    "MAV_AUTOPILOT",
    "MAV_CMD",
    "MAV_FRAME",
    "MAV_LANDED_STATE",
    "MAV_MISSION_RESULT",
    "MAV_MISSION_TYPE",
    "MAV_MODE_FLAG",
    "MAV_PARAM_TYPE",
    "MAV_RESULT",
    "MAV_SEVERITY",
    "MAV_STATE",
    "MAV_TYPE",
    "POSITION_TARGET_TYPEMASK",
    "PX4",
    "ArduPilot",
    "Autopilot",
    "MissionItem",
    "Mode",
    "OffboardLossAction",
    "Param",
    "ParamNames",
    "Px4",
    "autopilot_for",
]
