"""What the simulated autopilot tells its link to send, and the ground truth it keeps.

The flight logic does no I/O: it queues :class:`Event` values, and the MAVLink endpoint (or the
in-process link) turns each into messages. :class:`TrueState` is the exact state of a vehicle,
for truth files and tests.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from gcs.autopilot import MAV_SEVERITY


class EventKind(enum.StrEnum):
    """What happened."""

    TEXT = "text"  # a STATUSTEXT (severity, text)
    REACHED = "reached"  # MISSION_ITEM_REACHED (seq)
    CURRENT = "current"  # the current mission item changed
    HOME = "home"  # home moved
    MODE = "mode"  # mode or armed state changed
    LANDED = "landed"  # landed state changed


@dataclass(frozen=True)
class Event:
    """Something the link should tell the ground station about now."""

    kind: EventKind
    seq: int = 0
    severity: int = MAV_SEVERITY.INFO
    text: str = ""


@dataclass(frozen=True)
class TrueState:
    """Ground truth of one simulated vehicle.

    ``enu_m`` is in the frame of the vehicle's first home; ``alt_m`` is AMSL.
    """

    t_s: float
    system_id: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    enu_m: np.ndarray
    velocity_enu_m_s: np.ndarray
    mode: str
    armed: bool
    in_air: bool
    battery_remaining: float
