"""Streamed position / velocity setpoints: PX4 OFFBOARD and ArduPilot GUIDED.

:class:`SetpointFollower` keeps the latest SET_POSITION_TARGET_* setpoint and its age, and
says whether the stream is alive. Pure, explicit time.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gcs.sim.autopilot import SimAutopilot

Command = tuple[np.ndarray, float | None]


class SetpointFollower:
    """The latest setpoint of one vehicle."""

    def __init__(self, ap: SimAutopilot):
        self.ap = ap
        self.position_enu_m: np.ndarray | None = None
        self.velocity_enu_m_s: np.ndarray | None = None
        self.accel_enu_m_s2: np.ndarray | None = None
        self.t_s = -math.inf

    def set(self, *, velocity_enu_m_s=None, position_enu_m=None, accel_enu_m_s2=None) -> None:
        self.t_s = self.ap.t_s
        self.accel_enu_m_s2 = None if accel_enu_m_s2 is None else np.asarray(
            accel_enu_m_s2, dtype=float)
        self.velocity_enu_m_s = None if velocity_enu_m_s is None else np.asarray(
            velocity_enu_m_s, dtype=float)
        self.position_enu_m = None if position_enu_m is None else np.asarray(
            position_enu_m, dtype=float)

    @property
    def streaming(self) -> bool:
        """Setpoints arrive often enough to switch to / stay in the setpoint mode."""
        return self.ap.t_s - self.t_s <= 0.5 * self.ap.manual_timeout_s

    def velocity(self) -> Command:
        if self.position_enu_m is not None:
            return self.ap.fly_to(self.position_enu_m), None
        vel = self.velocity_enu_m_s
        return (vel if vel is not None else np.zeros(3)), None


def _masked(mask: int, bits: int) -> bool:
    return mask & bits == bits


def from_local_ned(ap: SimAutopilot, msg) -> None:
    """SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED, the home frame) into ``ap``."""
    mask = msg.type_mask
    pos = None if _masked(mask, 0b111) else np.array([msg.y, msg.x, -msg.z])
    vel = None if _masked(mask, 0b111000) else np.array([msg.vy, msg.vx, -msg.vz])
    ap.offboard_setpoint(velocity_enu_m_s=vel, position_enu_m=pos)


def from_global_int(ap: SimAutopilot, msg) -> None:
    """SET_POSITION_TARGET_GLOBAL_INT into ``ap`` (relative frames: altitude above home)."""
    from gcs.sim.mission import RELATIVE_FRAMES

    mask = msg.type_mask
    if _masked(mask, 0b111):
        ap.offboard_setpoint(velocity_enu_m_s=np.array([msg.vy, msg.vx, -msg.vz]))
        return
    alt = msg.alt
    if msg.coordinate_frame in RELATIVE_FRAMES:
        alt = alt + ap.origin.alt_m + ap.home_enu_m[2]
    ap.offboard_setpoint(position_enu_m=ap.enu(msg.lat_int / 1e7, msg.lon_int / 1e7, alt))
