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
from gcs.sim.model import GRAVITY_M_S2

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
        self.builders: dict[int, Callable[[], object]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            M.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            M.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: self.mission_current,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
            # Off unless asked for (SET_MESSAGE_INTERVAL / REQUEST_MESSAGE):
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self.attitude_quaternion,
            M.MAVLINK_MSG_ID_ALTITUDE: self.altitude,
            M.MAVLINK_MSG_ID_HIGHRES_IMU: self.highres_imu,
            M.MAVLINK_MSG_ID_SCALED_IMU: self.scaled_imu,
            M.MAVLINK_MSG_ID_RAW_IMU: self.raw_imu,
            M.MAVLINK_MSG_ID_ODOMETRY: self.odometry,
            M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: self.ekf_status_report,
            M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: self.ground_truth,
        }

    def time_usec(self) -> int:
        """Simulated microseconds since boot."""
        return int(self.ap.t_s * 1e6)

    def time_boot_ms(self) -> int:
        return int(self.ap.t_s * 1000.0) & 0xFFFFFFFF

    def reported_geo(self) -> tuple[float, float, float]:
        if self._cache_t != self.ap.t_s:
            self._cache_t = self.ap.t_s
            self._cache_geo = self.ap.geodetic(self.ap.body.reported_enu_m())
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
        if ap.body.battery_remaining < ap.settings.low_battery_fraction:
            health &= ~(mavlink.MAV_SYS_STATUS_SENSOR_BATTERY | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        rem = ap.body.battery_remaining
        return self.mav.sys_status_encode(
            _SENSORS, _SENSORS, health, 200,
            int(ap.body.battery.voltage_v(rem) * 1000), self.current_ca(),
            round(rem * 100), 0, 0, 0, 0, 0, 0,
        )  # fmt: skip

    def current_ca(self) -> int:
        ap = self.ap
        if not ap.armed:
            return 50
        return 1500 if ap.body.landed else 2500 + int(40 * np.linalg.norm(ap.body.vel_enu_m_s))

    def system_time(self):
        return self.mav.system_time_encode(
            int((self.unix_epoch_s + self.ap.t_s) * 1e6), self.time_boot_ms()
        )

    def gps_raw_int(self):
        ap = self.ap
        lat, lon, alt = self.reported_geo()
        v = ap.body.vel_enu_m_s
        fix = mavlink.GPS_FIX_TYPE_3D_FIX if ap.ready else mavlink.GPS_FIX_TYPE_NO_FIX
        cog = (math.degrees(math.atan2(v[0], v[1])) % 360.0) if np.hypot(v[0], v[1]) > 0.2 else 0
        return self.mav.gps_raw_int_encode(
            self.time_usec(), fix, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            80, 120, int(np.hypot(v[0], v[1]) * 100), int(cog * 100), 12 if ap.ready else 3,
            h_acc=round(1000 * ap.body.env.accuracy_h_m),  # mm
            v_acc=round(1000 * ap.body.env.accuracy_v_m),
        )  # fmt: skip

    def global_position_int(self):
        ap = self.ap
        lat, lon, alt = self.reported_geo()
        v = ap.body.vel_enu_m_s
        rel = ap.body.reported_enu_m()[2] - ap.home_enu_m[2]
        hdg = int(math.degrees(ap.body.yaw_rad) % 360.0 * 100)
        return self.mav.global_position_int_encode(
            self.time_boot_ms(), round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            round(rel * 1000), int(v[1] * 100), int(v[0] * 100), int(-v[2] * 100), hdg,
        )  # fmt: skip

    def local_position_ned(self):
        p = self.ap.body.reported_enu_m()
        v = self.ap.body.vel_enu_m_s
        return self.mav.local_position_ned_encode(
            self.time_boot_ms(), p[1], p[0], -p[2], v[1], v[0], -v[2]
        )

    def attitude(self):
        roll, pitch, yaw = self.ap.body.attitude_rad()
        yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
        return self.mav.attitude_encode(self.time_boot_ms(), roll, pitch, yaw, 0.0, 0.0, 0.0)

    def quaternion(self) -> list[float]:
        roll, pitch, yaw = self.ap.body.attitude_rad()
        cr, sr = math.cos(roll / 2), math.sin(roll / 2)
        cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
        cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
        return [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]

    def accel_frd_m_s2(self) -> tuple[float, float, float]:
        """Specific force in the body frame (what an accelerometer reads), m/s^2."""
        roll, pitch, _ = self.ap.body.attitude_rad()
        g = GRAVITY_M_S2
        if self.ap.body.landed:
            return 0.0, 0.0, -g
        return g * math.sin(pitch), -g * math.sin(roll) * math.cos(pitch), -g * math.cos(
            roll) * math.cos(pitch)

    def attitude_quaternion(self):
        q = self.quaternion()
        return self.mav.attitude_quaternion_encode(self.time_boot_ms(), *q, 0.0, 0.0, 0.0)

    def altitude(self):
        _, _, alt = self.reported_geo()
        rel = alt - self.ap.origin.alt_m - self.ap.home_enu_m[2]
        local = self.ap.body.reported_enu_m()[2]
        return self.mav.altitude_encode(self.time_usec(), alt, alt, local, rel, math.nan,
                                        max(self.ap.body.pos_enu_m[2], 0.0))

    def highres_imu(self):
        ax, ay, az = self.accel_frd_m_s2()
        return self.mav.highres_imu_encode(self.time_usec(), ax, ay, az, 0.0, 0.0, 0.0,
                                           0.2, 0.0, 0.4, 950.0, 0.0, 0.0, 25.0, 0x1FFF)

    def scaled_imu(self):
        ax, ay, az = (int(v / GRAVITY_M_S2 * 1000) for v in self.accel_frd_m_s2())
        return self.mav.scaled_imu_encode(self.time_boot_ms(), ax, ay, az, 0, 0, 0, 200, 0, 400)

    def raw_imu(self):
        ax, ay, az = (int(v / GRAVITY_M_S2 * 1000) for v in self.accel_frd_m_s2())
        return self.mav.raw_imu_encode(self.time_usec(), ax, ay, az, 0, 0, 0, 200, 0, 400)

    def odometry(self):
        p = self.ap.body.reported_enu_m()
        v = self.ap.body.vel_enu_m_s
        nan21 = [math.nan] * 21
        return self.mav.odometry_encode(
            self.time_usec(), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
            p[1], p[0], -p[2], self.quaternion(), v[1], v[0], -v[2], 0.0, 0.0, 0.0,
            nan21, nan21,
        )  # fmt: skip

    def ekf_status_report(self):
        flags = 0
        if self.ap.ready:
            flags = (
                mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_VELOCITY_VERT
                | mavlink.EKF_POS_HORIZ_REL | mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_POS_VERT_ABS
                | mavlink.EKF_PRED_POS_HORIZ_REL | mavlink.EKF_PRED_POS_HORIZ_ABS
            )
        return self.mav.ekf_status_report_encode(flags, 0.02, 0.02, 0.02, 0.02, 0.0)

    def ground_truth(self):
        """HIL_STATE_QUATERNION with the *true* state, as PX4 SITL's ground-truth stream."""
        ap = self.ap
        lat, lon, alt = ap.geodetic(ap.body.pos_enu_m)
        v = ap.body.vel_enu_m_s
        ax, ay, az = (int(a / GRAVITY_M_S2 * 1000) for a in self.accel_frd_m_s2())
        return self.mav.hil_state_quaternion_encode(
            self.time_usec(), self.quaternion(), 0.0, 0.0, 0.0,
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            int(v[1] * 100), int(v[0] * 100), int(-v[2] * 100),
            int(np.linalg.norm(ap.body.air_vel_enu_m_s) * 100),
            int(np.linalg.norm(ap.body.air_vel_enu_m_s) * 100), ax, ay, az,
        )  # fmt: skip

    def vfr_hud(self):
        ap = self.ap
        v = ap.body.vel_enu_m_s
        air = ap.body.air_vel_enu_m_s
        _, _, alt = self.reported_geo()
        throttle = 0 if not ap.armed else (20 if ap.body.landed else 50)
        return self.mav.vfr_hud_encode(
            float(np.linalg.norm(air[:2])), float(np.hypot(v[0], v[1])),
            int(math.degrees(ap.body.yaw_rad) % 360.0), throttle, alt, float(v[2]),
        )  # fmt: skip

    def home_position(self):
        ap = self.ap
        lat, lon, alt = ap.geodetic(ap.home_enu_m)
        h = ap.home_enu_m
        return self.mav.home_position_encode(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), h[1], h[0], -h[2],
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, self.time_usec(),
        )  # fmt: skip

    def extended_sys_state(self):
        return self.mav.extended_sys_state_encode(
            mavlink.MAV_VTOL_STATE_UNDEFINED, self.ap.landed_state()
        )

    def battery_status(self):
        ap = self.ap
        rem = ap.body.battery_remaining
        cells = ap.body.battery.cells
        cell_mv = int(ap.body.battery.voltage_v(rem) / cells * 1000)
        voltages = [cell_mv] * cells + [65535] * (10 - cells)
        used_mah = int((1.0 - rem) * 5000)
        return self.mav.battery_status_encode(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, voltages,
            self.current_ca(), used_mah, -1, round(rem * 100),
        )  # fmt: skip

    def mission_current(self):
        ap = self.ap
        items = ap.mission
        total = len(items) - (1 if ap.firmware.home_at_seq0 and items else 0)
        if not items:
            state, total = mavlink.MISSION_STATE_NO_MISSION, 65535
        elif ap.mission_finished:
            state = mavlink.MISSION_STATE_COMPLETE
        elif ap.mode is Mode.MISSION:
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_PAUSED if ap.in_air else (
                mavlink.MISSION_STATE_NOT_STARTED)
        in_mission = 1 if ap.mode is Mode.MISSION else 2
        return self.mav.mission_current_encode(ap.mission_current, total, state, in_mission)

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
