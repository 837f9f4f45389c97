"""ArduPilot Copter: home in mission item 0, centimetre altitudes, GUIDED setpoints.

What AP_Mission keeps of an uploaded item (``mavlink_int_to_mission_cmd`` and back): lat/lon
as the int32 1e-7 degrees sent; altitude as int32 *centimetres*, converted with
``packet.z * 100.0f`` (float32, truncated towards zero) and read back as ``alt * 0.01f`` — so
3.099 m comes back as 3.0899999 m; NAV_WAYPOINT keeps only param1 (the delay, a uint16: whole
seconds), NAV_TAKEOFF only param1, NAV_LAND param1 and the sign of param4 (read back as +-1),
DO_CHANGE_SPEED param1 as a uint8 and params 2-3 as float32. Items without a location come back
in frame 0 with x = y = z = 0; items with one in frame 3 (relative) or 0 (AMSL).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import ClassVar

import numpy as np

from gcs.autopilot.base import Autopilot, ItemT, Param, ParamNames, f32
from gcs.autopilot.mavlink import (
    COPTER_MODE,
    MAV_AUTOPILOT,
    MAV_CMD,
    MAV_FRAME,
    MAV_MODE_FLAG,
    MAV_RESULT,
)
from gcs.autopilot.modes import Mode
from gcs.core import scurve
from gcs.core.profile import VehicleProfile

_ENCODE: dict[Mode, int] = {
    Mode.MANUAL: COPTER_MODE.STABILIZE,
    Mode.STABILIZED: COPTER_MODE.STABILIZE,
    Mode.ALTCTL: COPTER_MODE.ALT_HOLD,
    Mode.POSCTL: COPTER_MODE.POSHOLD,
    Mode.HOLD: COPTER_MODE.LOITER,
    Mode.GUIDED: COPTER_MODE.GUIDED,
    Mode.TAKEOFF: COPTER_MODE.GUIDED,
    Mode.OFFBOARD: COPTER_MODE.GUIDED,
    Mode.READY: COPTER_MODE.GUIDED,
    Mode.MISSION: COPTER_MODE.AUTO,
    Mode.RTL: COPTER_MODE.RTL,
    Mode.LAND: COPTER_MODE.LAND,
}
_DECODE: dict[int, Mode] = {
    COPTER_MODE.STABILIZE: Mode.STABILIZED,
    COPTER_MODE.ACRO: Mode.STABILIZED,
    COPTER_MODE.ALT_HOLD: Mode.ALTCTL,
    COPTER_MODE.AUTO: Mode.MISSION,
    COPTER_MODE.GUIDED: Mode.GUIDED,
    COPTER_MODE.LOITER: Mode.HOLD,
    COPTER_MODE.RTL: Mode.RTL,
    COPTER_MODE.SMART_RTL: Mode.RTL,
    COPTER_MODE.LAND: Mode.LAND,
    COPTER_MODE.BRAKE: Mode.HOLD,
    COPTER_MODE.POSHOLD: Mode.POSCTL,
}

#: Commands AP_Mission stores with a location (``AP_Mission::stored_in_location``), of those
#: gcs uses or the simulator flies.
_WITH_LOCATION = frozenset({
    MAV_CMD.NAV_WAYPOINT, MAV_CMD.NAV_LOITER_UNLIM, MAV_CMD.NAV_LOITER_TURNS,
    MAV_CMD.NAV_LOITER_TIME, MAV_CMD.NAV_LAND, MAV_CMD.NAV_TAKEOFF,
    MAV_CMD.NAV_CONTINUE_AND_CHANGE_ALT, MAV_CMD.NAV_LOITER_TO_ALT, MAV_CMD.NAV_SPLINE_WAYPOINT,
    MAV_CMD.NAV_GUIDED_ENABLE, MAV_CMD.DO_SET_HOME, MAV_CMD.DO_LAND_START,
    MAV_CMD.DO_SET_ROI_LOCATION, MAV_CMD.DO_SET_ROI,
})
_RELATIVE = frozenset({
    MAV_FRAME.GLOBAL_RELATIVE_ALT, MAV_FRAME.GLOBAL_RELATIVE_ALT_INT,
    MAV_FRAME.GLOBAL_TERRAIN_ALT, MAV_FRAME.GLOBAL_TERRAIN_ALT_INT,
})


def _uint(v: float, bits: int) -> float:
    """A float param stored in an unsigned integer field (C conversion: truncation)."""
    if not math.isfinite(v) or v <= 0:
        return 0.0
    return float(min(int(v), (1 << bits) - 1))


def _centimetres(z_m: float) -> float:
    """``z`` through AP_Mission's int32 centimetres: ``(int)(z * 100.0f) * 0.01f``."""
    cm = int(np.float32(z_m) * np.float32(100.0))  # int() truncates towards zero, as C does
    return float(np.float32(cm) * np.float32(0.01))


def _cm(name: str, renamed_si: str) -> Param:
    """A centimetre-based parameter and its SI successor of ArduCopter 4.7."""
    return Param(name, 0.01, renamed=Param(renamed_si))


class ArduPilot(Autopilot):
    """ArduPilot Copter: seq 0 is home, nothing streamed until asked, progress via
    MISSION_CURRENT."""

    name = "ardupilot"
    heartbeat_autopilot = MAV_AUTOPILOT.ARDUPILOTMEGA
    home_at_seq0 = True
    nav_yaw_deg = 0.0
    z_resolution_m = 0.01
    hold_resolution_s = 1.0  # AP_Mission keeps the delay in a uint16 of seconds
    #: AC_WPNav / Copter defaults. Before 4.7 in cm, cm/s, cm/s² (WPNAV_JERK already m/s³);
    #: ArduCopter 4.7 renamed them WPNAV_* -> WP_* (and LAND_SPEED -> LAND_SPD_MS) in SI units.
    params: ClassVar[ParamNames] = ParamNames(
        speed_h_m_s=_cm("WPNAV_SPEED", "WP_SPD"),               # 1000 cm/s = 10 m/s
        cruise_h_m_s=_cm("WPNAV_SPEED", "WP_SPD"),
        accel_h_m_s2=_cm("WPNAV_ACCEL", "WP_ACC"),              # 250 cm/s² = 2.5 m/s²
        accel_v_m_s2=_cm("WPNAV_ACCEL_Z", "WP_ACC_Z"),          # 100 cm/s² = 1 m/s²
        jerk_m_s3=Param("WPNAV_JERK", renamed=Param("WP_JERK")),  # 1 m/s³
        climb_m_s=_cm("WPNAV_SPEED_UP", "WP_SPD_UP"),           # 250 cm/s = 2.5 m/s
        descent_m_s=_cm("WPNAV_SPEED_DN", "WP_SPD_DN"),         # 150 cm/s = 1.5 m/s
        acceptance_radius_m=_cm("WPNAV_RADIUS", "WP_RADIUS_M"),  # 200 cm = 2 m
        # Auto takeoff climbs at the waypoint climb speed.
        takeoff_speed_m_s=_cm("WPNAV_SPEED_UP", "WP_SPD_UP"),
        landing_speed_m_s=_cm("LAND_SPEED", "LAND_SPD_MS"),      # 50 cm/s = 0.5 m/s
        setpoint_timeout_s=Param("GUID_TIMEOUT"),
    )
    setpoint_mode = Mode.GUIDED
    goto_mode = Mode.GUIDED
    boot_mode = Mode.STABILIZED
    refused = MAV_RESULT.FAILED
    takeoff_alt_is_amsl = False
    takeoff_needs_guided = True
    holds_after_takeoff = False
    reaches_waypoint_at_rest = True
    restarts_current_item = True  # AP_Mission::set_current_cmd restarts the command
    unarmable_modes = frozenset({Mode.RTL, Mode.LAND})
    params_bytewise = False
    streams_home_position = False
    quiet_until_asked = True
    firmware_version = (4, 5, 0)
    #: GUIDED stops a velocity/acceleration target after GUID_TIMEOUT s; a position target is
    #: flown to and held. gcs sends position + velocity, so the vehicle stops where it was sent.
    GUIDED_TIMEOUT_S = 1.0
    setpoint_loss = (
        f"ArduCopter GUIDED: the last position target is flown to and held; its velocity "
        f"feed-forward stops after GUID_TIMEOUT = {GUIDED_TIMEOUT_S:g} s (set by gcs)")
    holds_setpoint = False
    #: The one GCS system id whose MANUAL_CONTROL / RC override ArduCopter accepts (4.7 name
    #: first, then the older one); default 255, MAVSDK's own id is 245.
    gcs_sysid_params = ("MAV_GCS_SYSID", "SYSID_MYGCS")
    #: ArduCopter SITL (4.5, 1x), armed 2 s ahead: 2.6 s from the takeoff command to 1 m up
    #: (the 2 s estimate from MOT_SPOOL_TIME and WPNAV_SPEED_UP left a late departure behind).
    takeoff_latency_s = 2.6
    mavsdk_mode_names: ClassVar[dict[str, str]] = {
        "HOLD": "BRAKE/LOITER", "MISSION": "AUTO", "RETURN_TO_LAUNCH": "RTL", "LAND": "LAND",
        "TAKEOFF": "GUIDED", "OFFBOARD": "GUIDED", "POSCTL": "POSHOLD", "ALTCTL": "ALT_HOLD",
    }
    stream_rates_hz: ClassVar[dict[str, float]] = {
        "position": 10.0, "velocity_ned": 10.0, "home": 1.0, "in_air": 2.0, "battery": 1.0,
        "gps_info": 1.0, "health": 1.0,
        # LOCAL_POSITION_NED: the frame setpoints are sent in (ArduCopter SITL started without
        # stream-rate parameters sends none until asked, so trajectory mode had no frame).
        "position_velocity_ned": 10.0,
    }
    #: Seen on ArduCopter SITL: it stays in LAND after a mission's NAV_LAND, and MAVSDK's hold
    #: puts it in BRAKE; neither is armable.
    armable_modes: ClassVar[frozenset[str] | None] = frozenset(
        {"GUIDED", "STABILIZED", "STABILIZE", "ALT_HOLD", "POSHOLD", "LOITER"})
    _readback_ignored: ClassVar[dict[int, frozenset[str]]] = {
        MAV_CMD.NAV_WAYPOINT: frozenset({"param2", "param3", "param4"}),
        MAV_CMD.NAV_TAKEOFF: frozenset({"param2", "param3", "param4"}),
        MAV_CMD.NAV_LAND: frozenset({"param1", "param2", "param3", "param4"}),
        MAV_CMD.NAV_RETURN_TO_LAUNCH: frozenset({"frame"}),
        MAV_CMD.DO_CHANGE_SPEED: frozenset({"frame"}),
    }

    def mission_climb_s(self, height_m: float, profile: VehicleProfile | None) -> float:
        """ArduCopter flies the climb from where its mission starts to its first waypoint as a
        leg of its own: a rest-to-rest S-curve at WPNAV_SPEED_UP, WPNAV_ACCEL_Z and WPNAV_JERK
        (:mod:`gcs.core.scurve`: 5.9 s for 5 m). ArduCopter SITL, 1 m up and climbing when its
        mission started, took 3.8-4.1 s to a 5.5-6 m pad hold where the takeoff speed said
        2 s (it left the hold 2.2 s late); early, the hold keeps it."""
        if profile is None or height_m <= 0.0:
            return super().mission_climb_s(height_m, profile)
        leg = scurve.curves([height_m], [profile.climb_m_s], [profile.accel_v_m_s2],
                            [profile.jerk_m_s3], 2.0 * scurve.INPUT_TC_S)
        return float(leg.duration_s[0])

    def quantise(self, item: ItemT) -> ItemT:
        cmd = item.command
        p1, p2, p3, p4 = (f32(item.param1), f32(item.param2), f32(item.param3),
                          f32(item.param4))
        if cmd in (MAV_CMD.NAV_WAYPOINT, MAV_CMD.NAV_TAKEOFF, MAV_CMD.NAV_SPLINE_WAYPOINT):
            p1, p2, p3, p4 = _uint(p1, 16), 0.0, 0.0, 0.0
        elif cmd == MAV_CMD.NAV_LAND:
            p1, p2, p3 = _uint(p1, 16), 0.0, 0.0
            p4 = -1.0 if (math.isfinite(p4) and p4 < 0) else 1.0
        elif cmd == MAV_CMD.NAV_LOITER_TIME:
            p1, p2 = _uint(p1, 16), 0.0
            p3, p4 = (-1.0 if p3 < 0 else 1.0), (1.0 if p4 > 0 else 0.0)
        elif cmd == MAV_CMD.NAV_RETURN_TO_LAUNCH:
            p1 = p2 = p3 = p4 = 0.0
        elif cmd == MAV_CMD.DO_CHANGE_SPEED:
            p1, p4 = _uint(p1, 8), 0.0
        if cmd in _WITH_LOCATION:
            frame = (MAV_FRAME.GLOBAL_RELATIVE_ALT if item.frame in _RELATIVE
                     else MAV_FRAME.GLOBAL)
            x, y, z = item.x, item.y, _centimetres(item.z)
        else:
            frame, x, y, z = MAV_FRAME.GLOBAL, 0, 0, 0.0
        return replace(item, frame=int(frame), param1=p1, param2=p2, param3=p3, param4=p4,
                       x=int(x), y=int(y), z=z, autocontinue=1)

    def to_wire(self, item: ItemT) -> ItemT:
        # float32(k / 100) * 100 truncates to k - 1 for some k: a quarter of a centimetre more
        # truncates to k for every k (items without a location keep no altitude).
        if item.command not in _WITH_LOCATION:
            return item
        return replace(item, z=f32(item.z + self.z_resolution_m / 4))

    def setpoint_loss_params(self) -> dict[str, float | int]:
        return {self.params.setpoint_timeout_s.name: self.GUIDED_TIMEOUT_S}

    def mission_finished(self, current: int, total: int, uploaded: int) -> bool:
        # MAVSDK reports total = 0 on ArduPilot; done when current reaches the item count.
        return uploaded > 0 and current >= uploaded

    def custom_mode(self, mode: Mode) -> int:
        return int(_ENCODE[mode])

    def mode_from_custom(self, custom_mode: int) -> Mode | None:
        return _DECODE.get(int(custom_mode))

    def set_mode_params(self, mode: Mode) -> tuple[float, float, float]:
        return float(MAV_MODE_FLAG.CUSTOM_MODE_ENABLED), float(_ENCODE[mode]), 0.0

    def decode_set_mode(self, base_mode: float, custom_main: float,
                        custom_sub: float) -> Mode | None:
        if not int(base_mode) & MAV_MODE_FLAG.CUSTOM_MODE_ENABLED:
            return None
        return _DECODE.get(int(custom_main))

    def mode_name(self, mode: Mode) -> str:
        return COPTER_MODE(_ENCODE[mode]).name
