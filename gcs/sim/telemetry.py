"""Telemetry messages of one simulated vehicle: one encoder per MAVLink message.

:class:`Telemetry` builds each message a PX4 or ArduPilot Copter streams (or sends on request)
from the simulated autopilot's state, stamped on the vehicle's own clock: ``time_boot_ms`` and
``time_usec`` are simulated time since boot, SYSTEM_TIME adds the simulated Unix time
(``unix_epoch_s`` + simulated seconds), so with a speedup they run faster than the wall clock as
a lockstep SITL's do. The reported position is the noisy one; HIL_STATE_QUATERNION carries the
truth. :attr:`Telemetry.builders` maps message ids to encoders.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.autopilot import Mode
from gcs.sim.autopilot import SimAutopilot
from gcs.sim.motionmsgs import BodyMessages, time_boot_ms, time_usec

M = mavlink  # message ids below read as M.MAVLINK_MSG_ID_...

_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
#: Geofence: never breached (reported healthy although not present, as ArduPilot does).
_FENCE_OK = mavlink.MAV_SYS_STATUS_GEOFENCE
#: Health bits that only come up once the estimator has converged.
_NEEDS_READY = (
    mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)

_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)


class Telemetry:
    """Message encoders for one vehicle.

    Parameters
    ----------
    autopilot : SimAutopilot
    mav : pymavlink MAVLink
        The vehicle link's encoder (its ``*_encode`` methods build messages).
    unix_epoch_s : float
        Unix time at boot, s (SYSTEM_TIME adds the simulated time since boot).
    """

    def __init__(self, autopilot: SimAutopilot, mav, *, unix_epoch_s: float = 0.0):
        self.ap = autopilot
        self.mav = mav
        self.unix_epoch_s = unix_epoch_s
        self._cache_t = -1.0
        self._cache_geo: tuple[float, float, float] = (0.0, 0.0, 0.0)
        body = BodyMessages(autopilot.vehicle, mav)
        self.builders: dict[int, Callable[[], object]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            M.MAVLINK_MSG_ID_ATTITUDE: body.attitude,
            M.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: self.mission_current,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
            # Off unless asked for (SET_MESSAGE_INTERVAL / REQUEST_MESSAGE):
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: body.attitude_quaternion,
            M.MAVLINK_MSG_ID_ALTITUDE: self.altitude,
            M.MAVLINK_MSG_ID_HIGHRES_IMU: body.highres_imu,
            M.MAVLINK_MSG_ID_SCALED_IMU: body.scaled_imu,
            M.MAVLINK_MSG_ID_RAW_IMU: body.raw_imu,
            M.MAVLINK_MSG_ID_ODOMETRY: body.odometry,
            M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: self.ekf_status_report,
            M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: body.ground_truth,
        }

    def reported_geo(self) -> tuple[float, float, float]:
        if self._cache_t != self.ap.vehicle.t_s:
            self._cache_t = self.ap.vehicle.t_s
            self._cache_geo = self.ap.vehicle.geodetic(self.ap.vehicle.body.reported_enu_m())
        return self._cache_geo

    def heartbeat(self):
        ap = self.ap
        if not ap.ready:
            status = mavlink.MAV_STATE_BOOT
        elif ap.armed:
            status = mavlink.MAV_STATE_CRITICAL if ap.failsafe_low_battery else (
                mavlink.MAV_STATE_ACTIVE)
        else:
            status = mavlink.MAV_STATE_STANDBY
        return self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR,
            ap.firmware.heartbeat_autopilot,
            ap.firmware.base_mode(ap.mode, ap.armed),
            ap.firmware.custom_mode(ap.mode),
            status,
        )

    def sys_status(self):
        ap = self.ap
        health = (_SENSORS if ap.ready else _SENSORS & ~_NEEDS_READY) | _FENCE_OK
        if ap.vehicle.body.battery_remaining < ap.vehicle.settings.low_battery_fraction:
            health &= ~(mavlink.MAV_SYS_STATUS_SENSOR_BATTERY | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        rem = ap.vehicle.body.battery_remaining
        return self.mav.sys_status_encode(
            _SENSORS, _SENSORS, health, 200,
            int(ap.vehicle.body.battery.voltage_v(rem) * 1000), self.current_ca(),
            round(rem * 100), 0, 0, 0, 0, 0, 0,
        )  # fmt: skip

    def current_ca(self) -> int:
        ap = self.ap
        if not ap.armed:
            return 50
        body = ap.vehicle.body
        return 1500 if body.landed else 2500 + int(40 * np.linalg.norm(body.vel_enu_m_s))

    def system_time(self):
        return self.mav.system_time_encode(
            int((self.unix_epoch_s + self.ap.vehicle.t_s) * 1e6), time_boot_ms(self.ap.vehicle)
        )

    def gps_raw_int(self):
        ap = self.ap
        lat, lon, alt = self.reported_geo()
        v = ap.vehicle.body.vel_enu_m_s
        fix = mavlink.GPS_FIX_TYPE_3D_FIX if ap.ready else mavlink.GPS_FIX_TYPE_NO_FIX
        cog = (math.degrees(math.atan2(v[0], v[1])) % 360.0) if np.hypot(v[0], v[1]) > 0.2 else 0
        return self.mav.gps_raw_int_encode(
            time_usec(self.ap.vehicle), fix, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            80, 120, int(np.hypot(v[0], v[1]) * 100), int(cog * 100), 12 if ap.ready else 3,
            h_acc=round(1000 * ap.vehicle.body.env.accuracy_h_m),  # mm
            v_acc=round(1000 * ap.vehicle.body.env.accuracy_v_m),
        )  # fmt: skip

    def global_position_int(self):
        ap = self.ap
        lat, lon, alt = self.reported_geo()
        v = ap.vehicle.body.vel_enu_m_s
        rel = ap.vehicle.body.reported_enu_m()[2] - ap.vehicle.home_enu_m[2]
        hdg = int(math.degrees(ap.vehicle.body.yaw_rad) % 360.0 * 100)
        return self.mav.global_position_int_encode(
            time_boot_ms(self.ap.vehicle), round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            round(rel * 1000), int(v[1] * 100), int(v[0] * 100), int(-v[2] * 100), hdg,
        )  # fmt: skip

    def local_position_ned(self):
        p = self.ap.vehicle.body.reported_enu_m()
        v = self.ap.vehicle.body.vel_enu_m_s
        return self.mav.local_position_ned_encode(
            time_boot_ms(self.ap.vehicle), p[1], p[0], -p[2], v[1], v[0], -v[2]
        )

    def altitude(self):
        _, _, alt = self.reported_geo()
        rel = alt - self.ap.vehicle.origin.alt_m - self.ap.vehicle.home_enu_m[2]
        local = self.ap.vehicle.body.reported_enu_m()[2]
        return self.mav.altitude_encode(time_usec(self.ap.vehicle), alt, alt, local, rel, math.nan,
                                        max(self.ap.vehicle.body.pos_enu_m[2], 0.0))

    def ekf_status_report(self):
        flags = 0
        if self.ap.ready:
            flags = (
                mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_VELOCITY_VERT
                | mavlink.EKF_POS_HORIZ_REL | mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_POS_VERT_ABS
                | mavlink.EKF_PRED_POS_HORIZ_REL | mavlink.EKF_PRED_POS_HORIZ_ABS
            )
        return self.mav.ekf_status_report_encode(flags, 0.02, 0.02, 0.02, 0.02, 0.0)

    def vfr_hud(self):
        ap = self.ap
        v = ap.vehicle.body.vel_enu_m_s
        air = ap.vehicle.body.air_vel_enu_m_s
        _, _, alt = self.reported_geo()
        throttle = 0 if not ap.armed else (20 if ap.vehicle.body.landed else 50)
        return self.mav.vfr_hud_encode(
            float(np.linalg.norm(air[:2])), float(np.hypot(v[0], v[1])),
            int(math.degrees(ap.vehicle.body.yaw_rad) % 360.0), throttle, alt, float(v[2]),
        )  # fmt: skip

    def home_position(self):
        ap = self.ap
        lat, lon, alt = ap.vehicle.geodetic(ap.vehicle.home_enu_m)
        h = ap.vehicle.home_enu_m
        return self.mav.home_position_encode(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), h[1], h[0], -h[2],
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec(self.ap.vehicle),
        )  # fmt: skip

    def extended_sys_state(self):
        return self.mav.extended_sys_state_encode(
            mavlink.MAV_VTOL_STATE_UNDEFINED, self.ap.landed_state()
        )

    def battery_status(self):
        ap = self.ap
        rem = ap.vehicle.body.battery_remaining
        cells = ap.vehicle.body.battery.cells
        cell_mv = int(ap.vehicle.body.battery.voltage_v(rem) / cells * 1000)
        voltages = [cell_mv] * cells + [65535] * (10 - cells)
        used_mah = int((1.0 - rem) * 5000)
        return self.mav.battery_status_encode(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, voltages,
            self.current_ca(), used_mah, -1, round(rem * 100),
        )  # fmt: skip

    def mission_current(self):
        ap = self.ap
        items = ap.executor.store.items
        total = len(items) - (1 if ap.firmware.home_at_seq0 and items else 0)
        if not items:
            state, total = mavlink.MISSION_STATE_NO_MISSION, 65535
        elif ap.executor.store.finished:
            state = mavlink.MISSION_STATE_COMPLETE
        elif ap.mode is Mode.MISSION:
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_PAUSED if ap.vehicle.in_air else (
                mavlink.MISSION_STATE_NOT_STARTED)
        in_mission = 1 if ap.mode is Mode.MISSION else 2
        return self.mav.mission_current_encode(ap.executor.store.current, total, state, in_mission)

    def autopilot_version(self):
        ap = self.ap
        caps = _CAPABILITIES | (
            mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            if ap.firmware.params_bytewise
            else mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        )
        # major.minor.patch, release type "official" in the low byte.
        major, minor, patch = ap.firmware.firmware_version
        version = (major << 24) | (minor << 16) | (patch << 8) | 255
        return self.mav.autopilot_version_encode(
            caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x1234, 0x5000 + ap.system_id,
            0x6763730000000000 + ap.system_id,
        )  # fmt: skip
