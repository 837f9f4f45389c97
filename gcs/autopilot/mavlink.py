"""MAVLink enums as Python IntEnums, built from pymavlink's generated dialect.

``MAV_CMD.NAV_WAYPOINT``, ``MAV_FRAME.GLOBAL_RELATIVE_ALT``, ``MAV_RESULT.ACCEPTED`` ...: each
enum is made from the dialect's own table (``pymavlink.dialects.v20.ardupilotmega.enums``, which
includes the common set), so no MAVLink number is written by hand anywhere in gcs. Member names
drop the enum's prefix (``MAV_CMD_NAV_WAYPOINT`` -> ``MAV_CMD.NAV_WAYPOINT``).
"""

from __future__ import annotations

import enum
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as dialect

__all__ = [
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
    "dialect",
]


def _int_enum(name: str, prefix: str | None = None) -> Any:
    # Typed Any: the members come from the dialect at import time, which a type checker
    # cannot see (tests/autopilot checks the names gcs uses exist).
    prefix = (name if prefix is None else prefix) + "_"
    members = {
        entry.name.removeprefix(prefix): value
        for value, entry in dialect.enums[name].items()
        if not entry.name.endswith("_ENUM_END")
    }
    return enum.IntEnum(name, members)


MAV_CMD = _int_enum("MAV_CMD")
MAV_FRAME = _int_enum("MAV_FRAME")
MAV_RESULT = _int_enum("MAV_RESULT")
MAV_MISSION_RESULT = _int_enum("MAV_MISSION_RESULT", "MAV_MISSION")
MAV_MISSION_TYPE = _int_enum("MAV_MISSION_TYPE")
MAV_MODE_FLAG = _int_enum("MAV_MODE_FLAG")
MAV_AUTOPILOT = _int_enum("MAV_AUTOPILOT")
MAV_TYPE = _int_enum("MAV_TYPE")
MAV_STATE = _int_enum("MAV_STATE")
MAV_LANDED_STATE = _int_enum("MAV_LANDED_STATE")
MAV_SEVERITY = _int_enum("MAV_SEVERITY")
MAV_PARAM_TYPE = _int_enum("MAV_PARAM_TYPE")
POSITION_TARGET_TYPEMASK = _int_enum("POSITION_TARGET_TYPEMASK")
#: ArduPilot Copter's flight-mode numbers (HEARTBEAT ``custom_mode``).
COPTER_MODE = _int_enum("COPTER_MODE")
