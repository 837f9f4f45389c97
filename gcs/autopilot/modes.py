"""Flight behaviours common to both autopilots; each autopilot names and encodes them its way.

:class:`Mode` is what a vehicle *does* (hold, fly the mission, follow setpoints ...). The
:class:`~gcs.autopilot.base.Autopilot` subclasses map a mode to the HEARTBEAT ``custom_mode``
they put on the wire and back, and to the name their ground stations show.
"""

from __future__ import annotations

import enum


class Mode(enum.Enum):
    """Behaviours a multicopter autopilot can be in."""

    MANUAL = "MANUAL"  # sticks, no position hold (modelled like ALTCTL without altitude hold)
    STABILIZED = "STABILIZED"
    ALTCTL = "ALTCTL"  # sticks: horizontal velocity, altitude held when centred
    POSCTL = "POSCTL"  # sticks: velocity setpoints, position held when centred
    TAKEOFF = "TAKEOFF"  # climb to the takeoff altitude, then hold (PX4: AUTO.TAKEOFF)
    HOLD = "HOLD"  # hold a position (PX4 AUTO.LOITER, ArduPilot LOITER/BRAKE)
    GUIDED = "GUIDED"  # ArduPilot GUIDED: hold / go to a commanded point / follow setpoints
    MISSION = "MISSION"
    RTL = "RTL"
    LAND = "LAND"
    OFFBOARD = "OFFBOARD"  # PX4 OFFBOARD: follow streamed setpoints
    READY = "READY"  # PX4 AUTO.READY: idle auto mode


#: Modes flown from the pilot's sticks.
MANUAL_MODES = frozenset({Mode.MANUAL, Mode.STABILIZED, Mode.ALTCTL, Mode.POSCTL})
#: Modes with the AUTO flag in HEARTBEAT base_mode.
AUTO_MODES = frozenset({Mode.MISSION, Mode.RTL, Mode.LAND, Mode.TAKEOFF, Mode.HOLD, Mode.READY})
