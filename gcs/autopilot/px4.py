"""PX4 multicopter: modes as main/sub mode, float32 mission storage, OFFBOARD setpoints.

PX4 packs its mode into HEARTBEAT ``custom_mode`` as MAVSDK's ``px4_custom_mode`` union reads
it: the main mode in bits 16..23, the AUTO sub mode in bits 24..31. Mission items are stored
with float32 params and altitude and integer lat/lon, so a read-back returns them as sent up to
float32 rounding. Offboard needs setpoints streaming (> 2 Hz) before the switch; when they
stop for ``COM_OF_LOSS_T`` seconds PX4 does ``COM_OBL_RC_ACT``.
"""

from __future__ import annotations

import enum
import math
from typing import ClassVar

from gcs.autopilot.base import Autopilot, Param, ParamNames
from gcs.autopilot.mavlink import MAV_AUTOPILOT, MAV_MODE_FLAG, MAV_RESULT
from gcs.autopilot.modes import Mode
from gcs.core.leglimits import PX4_XY_TRAJ_P, px4_brake_reach_m_s
from gcs.core.profile import VehicleProfile


class Px4Main(enum.IntEnum):
    """PX4_CUSTOM_MAIN_MODE."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class Px4Auto(enum.IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class OffboardLossAction(enum.IntEnum):
    """``COM_OBL_RC_ACT``: what PX4 does when offboard setpoints stop."""

    POSITION = 0
    ALTITUDE = 1
    STABILIZED = 2
    RETURN = 3
    LAND = 4
    HOLD = 5
    TERMINATE = 6
    DISARM = 7


_ENCODE: dict[Mode, tuple[Px4Main, int]] = {
    Mode.MANUAL: (Px4Main.MANUAL, 0),
    Mode.STABILIZED: (Px4Main.STABILIZED, 0),
    Mode.ALTCTL: (Px4Main.ALTCTL, 0),
    Mode.POSCTL: (Px4Main.POSCTL, 0),
    Mode.OFFBOARD: (Px4Main.OFFBOARD, 0),
    Mode.READY: (Px4Main.AUTO, Px4Auto.READY),
    Mode.TAKEOFF: (Px4Main.AUTO, Px4Auto.TAKEOFF),
    Mode.HOLD: (Px4Main.AUTO, Px4Auto.LOITER),
    Mode.GUIDED: (Px4Main.AUTO, Px4Auto.LOITER),  # PX4 has no GUIDED: a goto holds in LOITER
    Mode.MISSION: (Px4Main.AUTO, Px4Auto.MISSION),
    Mode.RTL: (Px4Main.AUTO, Px4Auto.RTL),
    Mode.LAND: (Px4Main.AUTO, Px4Auto.LAND),
}
_DECODE: dict[tuple[int, int], Mode] = {
    (int(m), int(s) if m == Px4Main.AUTO else 0): mode
    for mode, (m, s) in _ENCODE.items() if mode is not Mode.GUIDED
}


class Px4(Autopilot):
    """PX4: seq 0 is the first item; a start right after upload is sometimes DENIED."""

    name = "px4"
    heartbeat_autopilot = MAV_AUTOPILOT.PX4
    home_at_seq0 = False
    #: Multicopter defaults (parameter definitions; NAV_ACC_RAD is 10 m there and 2 m in the
    #: multicopter defaults script). PX4 flies missions vertically at MPC_Z_V_AUTO_UP/DN, whose
    #: defaults equal MPC_Z_VEL_MAX_UP/DN.
    params: ClassVar[ParamNames] = ParamNames(
        speed_h_m_s=Param("MPC_XY_VEL_MAX"),            # 12 m/s
        cruise_h_m_s=Param("MPC_XY_CRUISE"),            # 5 m/s
        accel_h_m_s2=Param("MPC_ACC_HOR"),              # 3 m/s²
        accel_v_m_s2=Param("MPC_ACC_DOWN_MAX"),         # 3 m/s²
        jerk_m_s3=Param("MPC_JERK_AUTO"),               # 4 m/s³
        climb_m_s=Param("MPC_Z_VEL_MAX_UP"),            # 3 m/s
        descent_m_s=Param("MPC_Z_VEL_MAX_DN"),          # 1.5 m/s
        acceptance_radius_m=Param("NAV_ACC_RAD"),       # 2 m
        takeoff_speed_m_s=Param("MPC_TKO_SPEED"),       # 1.5 m/s
        landing_speed_m_s=Param("MPC_LAND_SPEED"),      # 0.7 m/s
        setpoint_timeout_s=Param("COM_OF_LOSS_T"),
        setpoint_loss_action=Param("COM_OBL_RC_ACT"),
    )
    setpoint_mode = Mode.OFFBOARD
    goto_mode = Mode.HOLD
    boot_mode = Mode.HOLD
    refused = MAV_RESULT.DENIED
    takeoff_alt_is_amsl = True
    takeoff_needs_guided = False
    holds_after_takeoff = True
    params_bytewise = True
    streams_home_position = True
    quiet_until_asked = False
    firmware_version = (1, 15, 0)
    #: Seconds without offboard setpoints before PX4's failsafe, and what it then does (both
    #: set by gcs: :meth:`setpoint_loss_params`).
    OFFBOARD_LOSS_S = 1.0
    OFFBOARD_LOSS_ACTION = OffboardLossAction.HOLD
    setpoint_loss = (
        f"PX4: after COM_OF_LOSS_T = {OFFBOARD_LOSS_S:g} s without setpoints, COM_OBL_RC_ACT = "
        f"{OFFBOARD_LOSS_ACTION.name.title()} (set by gcs)")
    #: Seen on PX4 SIH: after landing from offboard it stays in OFFBOARD, a mode it cannot
    #: arm in without setpoints, so its health never says armable. Hold is armable.
    unready_modes = frozenset({"OFFBOARD"})
    #: PX4 SIH x2 (v1.15, 1x), armed ahead: 1.2-5.6 s from TAKEOFF to 1 m up, median 2.6 s
    #: (7 late departures). Armed just before the command it took 3.8-6.8 s (spool-up).
    takeoff_latency_s = 2.6
    #: Real PX4 SIH x2 left the pad hold at the mission's start ~0.5 s later than the PX4
    #: mission model (gcs.core.motion) has it (truth log; the paper crossing's first waypoint).
    mission_start_latency_s = 0.5
    #: PX4 corners at MPC_XY_TRAJ_P (default 0.5) times MPC_ACC_HOR (PositionSmoothing /
    #: computeMaxSpeedInWaypoint): real PX4 SIH flew 5.0 m/s through a 14° turn planned at 7.1.
    corner_accel_fraction = PX4_XY_TRAJ_P
    mavsdk_mode_names: ClassVar[dict[str, str]] = {
        "HOLD": "AUTO.LOITER", "MISSION": "AUTO.MISSION", "RETURN_TO_LAUNCH": "AUTO.RTL",
        "LAND": "AUTO.LAND", "TAKEOFF": "AUTO.TAKEOFF", "POSCTL": "POSCTL", "ALTCTL": "ALTCTL",
    }
    # PX4 streams everything on its onboard link; asking anyway is harmless and sets the rate.
    stream_rates_hz: ClassVar[dict[str, float]] = {"position": 10.0, "velocity_ned": 10.0}

    def mission_climb_s(self, height_m: float, profile: VehicleProfile | None) -> float:
        """PX4 climbs to a mission waypoint at MPC_Z_V_AUTO_UP (the profile's climb speed),
        MPC_ACC_UP_MAX and MPC_JERK_AUTO, slowing on computeMaxSpeedFromDistance's envelope
        until within NAV_MC_ALT_RAD, after its :attr:`mission_start_latency_s`. Real PX4 SIH
        (two late departures): ~4.8-5 s from 1 m up until its 5.5 m pad hold could be released
        (the takeoff speed said 3.0 s)."""
        climb = profile.climb_m_s if profile is not None else 3.0
        jerk = profile.jerk_m_s3 if profile is not None else 4.0
        return self.mission_start_latency_s + _climb_s(
            max(height_m, 0.0), climb, MPC_ACC_UP_MAX_M_S2, jerk, NAV_MC_ALT_RAD_M)

    def setpoint_loss_params(self) -> dict[str, float | int]:
        p = self.params
        out: dict[str, float | int] = {p.setpoint_timeout_s.name: self.OFFBOARD_LOSS_S}
        if p.setpoint_loss_action is not None:
            out[p.setpoint_loss_action.name] = int(self.OFFBOARD_LOSS_ACTION)
        return out

    def custom_mode(self, mode: Mode) -> int:
        main, sub = _ENCODE[mode]
        return (int(main) << 16) | (int(sub) << 24)

    def mode_from_custom(self, custom_mode: int) -> Mode | None:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        return _DECODE.get((main, sub if main == Px4Main.AUTO else 0))

    def set_mode_params(self, mode: Mode) -> tuple[float, float, float]:
        main, sub = _ENCODE[mode]
        return float(MAV_MODE_FLAG.CUSTOM_MODE_ENABLED), float(main), float(sub)

    def decode_set_mode(self, base_mode: float, custom_main: float,
                        custom_sub: float) -> Mode | None:
        if not int(base_mode) & MAV_MODE_FLAG.CUSTOM_MODE_ENABLED:
            return None
        main, sub = int(custom_main), int(custom_sub)
        return _DECODE.get((main, sub if main == Px4Main.AUTO else 0))

    def mode_name(self, mode: Mode) -> str:
        main, sub = _ENCODE[mode]
        return f"AUTO.{Px4Auto(sub).name}" if main == Px4Main.AUTO else main.name


#: PX4 multicopter defaults the vertical mission climb uses (not in the vehicle profile).
MPC_ACC_UP_MAX_M_S2 = 4.0
NAV_MC_ALT_RAD_M = 0.8


def _climb_s(height_m: float, climb_m_s: float, accel_m_s2: float, jerk_m_s3: float,
             radius_m: float, dt_s: float = 0.01) -> float:
    """Time (s) PX4's vertical trajectory takes from rest to within ``radius_m`` of a point
    ``height_m`` above: speeding up jerk-limited toward its speed limit, the lower of
    ``climb_m_s`` and the slow-down envelope (stepped: the envelope has no closed form there)."""
    t = z = v = acc = 0.0
    delay = 2.0 * accel_m_s2 / jerk_m_s3
    while height_m - z > radius_m and t < 120.0:
        goal = min(climb_m_s, float(px4_brake_reach_m_s(0.0, height_m - z, accel_m_s2, delay)))
        if goal > v:
            acc = min(acc + jerk_m_s3 * dt_s, accel_m_s2, math.sqrt(2.0 * jerk_m_s3 * (goal - v)))
            v = min(v + acc * dt_s, goal)
        else:
            v, acc = goal, 0.0
        z += v * dt_s
        t += dt_s
    return t
