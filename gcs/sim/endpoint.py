"""MAVLink 2 over UDP for one simulated vehicle: streams, commands, parameters.

Like PX4 SITL, the vehicle sends its streams to a fixed target (``target_host:port``) from its own
socket, and answers whoever talks to it at the address the request came from; any peer heard in
the last few seconds also gets the streams (so QGroundControl or MAVProxy can connect with
``udpout`` to the vehicle's own port too).

Stream intervals are in simulated seconds (as PX4 SITL in lockstep), so at ``speedup`` K a 10 Hz
stream arrives 10 K times per wall second, capped at :data:`MAX_WALL_RATE_HZ` per stream.
Timestamps (``time_boot_ms``, ``time_usec``) are simulated time since boot.

The mission protocol is :class:`~gcs.sim.missionlink.MissionServer`'s. The rest lives in
:class:`VehicleEndpoint`, which the fleet drives with
:meth:`VehicleEndpoint.tick`; it holds no clock of its own and sends through a callable, so tests
can run it without sockets.
"""

from __future__ import annotations

import asyncio
import logging
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.autopilot import Mode
from gcs.sim.autopilot import (
    ACCEPTED,
    DENIED,
    FAILED,
    FORCE_MAGIC,
    UNSUPPORTED,
    Autopilot,
    Event,
)
from gcs.sim.mission import GLOBAL_FRAMES
from gcs.sim.missionlink import MissionServer

log = logging.getLogger(__name__)

#: No stream is sent more often than this per wall second, whatever the speedup.
MAX_WALL_RATE_HZ = 50.0
#: A peer that has not sent anything for this many wall seconds stops getting streams.
PEER_TIMEOUT_S = 5.0

Address = tuple[str, int]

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

M = mavlink  # message ids below read as M.MAVLINK_MSG_ID_...

#: Default stream rates in simulated Hz; ``None`` entries use the telemetry rate.
DEFAULT_RATES_HZ: dict[int, float | None] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: None,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: None,
    M.MAVLINK_MSG_ID_ATTITUDE: None,
    M.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
}

#: REQUEST_DATA_STREAM groups (ArduPilot's SRn_* streams) -> messages.
_DATA_STREAMS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_GPS_RAW_INT,
        M.MAVLINK_MSG_ID_MISSION_CURRENT,
    ),
    M.MAV_DATA_STREAM_POSITION: (
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    ),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (
        M.MAVLINK_MSG_ID_BATTERY_STATUS, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_HOME_POSITION,
    ),
}  # fmt: skip


@dataclass
class _Stream:
    interval_s: float  # simulated seconds; 0 = off
    next_s: float = 0.0


class StreamStats:
    """Counters for the benchmark: stream messages sent on time and late."""

    def __init__(self) -> None:
        self.sent = 0
        self.late = 0


class _Sink:
    """File-like object pymavlink writes packed messages into."""

    def __init__(self) -> None:
        self.buf = b""

    def write(self, data: bytes) -> None:
        self.buf = data


class VehicleEndpoint:
    """MAVLink protocol for one :class:`~gcs.sim.autopilot.Autopilot`.

    Parameters
    ----------
    autopilot : Autopilot
        The vehicle logic it speaks for.
    send : callable(bytes, Address)
        Puts one datagram on the wire.
    target : Address
        Where streams always go (host, port).
    telemetry_rate_hz : float
        Rate of GLOBAL_POSITION_INT, LOCAL_POSITION_NED and ATTITUDE, simulated Hz.
    quiet : bool
        Start with only HEARTBEAT streaming (as a bare ArduPilot serial port does) until the
        client asks with SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM.
    speedup : float
        Simulated seconds per wall second (for the wall-rate cap).
    unix_epoch_s : float
        Wall-clock time at boot, for SYSTEM_TIME.
    """

    def __init__(
        self,
        autopilot: Autopilot,
        send: Callable[[bytes, Address], None],
        target: Address,
        *,
        telemetry_rate_hz: float = 10.0,
        quiet: bool = False,
        speedup: float = 1.0,
        unix_epoch_s: float = 0.0,
    ):
        self.ap = autopilot
        self._send_raw = send
        self.target = target
        self.speedup = speedup
        self.unix_epoch_s = unix_epoch_s
        self._sink = _Sink()
        self.mav = mavlink.MAVLink(self._sink, srcSystem=autopilot.system_id, srcComponent=1)
        self.mav.robust_parsing = True
        self.telemetry_rate_hz = telemetry_rate_hz
        self.streams: dict[int, _Stream] = {}
        for msg_id in DEFAULT_RATES_HZ:
            hz = self._default_hz(msg_id)
            on = not quiet or msg_id == M.MAVLINK_MSG_ID_HEARTBEAT
            self.streams[msg_id] = _Stream(1.0 / hz if on and hz > 0 else 0.0)
        self.peers: dict[Address, float] = {}
        #: Further fixed destinations of the streams (e.g. the shared GCS port 14550).
        self.extra_targets: list[Address] = []
        self.silent_until_s = -math.inf  # fault: link silence (simulated time)
        self.stats = StreamStats()
        self._wall_s = 0.0
        self._builders: dict[int, Callable[[], object]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            M.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self._system_time,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps_raw_int,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position_int,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._local_position_ned,
            M.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            M.MAVLINK_MSG_ID_VFR_HUD: self._vfr_hud,
            M.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self._battery_status,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
            # Off unless asked for (SET_MESSAGE_INTERVAL / REQUEST_MESSAGE):
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self._attitude_quaternion,
            M.MAVLINK_MSG_ID_ALTITUDE: self._altitude,
            M.MAVLINK_MSG_ID_HIGHRES_IMU: self._highres_imu,
            M.MAVLINK_MSG_ID_SCALED_IMU: self._scaled_imu,
            M.MAVLINK_MSG_ID_RAW_IMU: self._raw_imu,
            M.MAVLINK_MSG_ID_ODOMETRY: self._odometry,
            M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: self._ekf_status_report,
            M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: self._ground_truth,
        }
        self.missions = MissionServer(autopilot, self.mav, self.send, self.text,
                                      self._mission_current)
        self._cache_t = -1.0
        self._cache_geo: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def _default_hz(self, msg_id: int) -> float:
        if msg_id == M.MAVLINK_MSG_ID_HOME_POSITION and not self.ap.firmware.streams_home_position:
            return 0.0  # ArduPilot sends HOME_POSITION only when it changes or is requested
        hz = DEFAULT_RATES_HZ.get(msg_id, 0.0)
        return self.telemetry_rate_hz if hz is None else hz

    # --- sending -------------------------------------------------------------------------------
    @property
    def silent(self) -> bool:
        return self.ap.t_s < self.silent_until_s

    def _pack(self, msg) -> bytes:
        self.mav.send(msg)
        return self._sink.buf

    def send(self, msg, to: Address | None = None) -> None:
        """Send ``msg`` to ``to``, or to the target and every live peer."""
        if self.silent:
            return
        data = self._pack(msg)
        if to is not None:
            self._send_raw(data, to)
            return
        self._send_raw(data, self.target)
        for addr in self.extra_targets:
            self._send_raw(data, addr)
        for addr, seen in self.peers.items():
            if (addr != self.target and addr not in self.extra_targets
                    and self._wall_s - seen < PEER_TIMEOUT_S):
                self._send_raw(data, addr)

    def text(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.send(self.mav.statustext_encode(severity, text.encode()[:50]))

    # --- the periodic work ---------------------------------------------------------------------
    def tick(self, wall_s: float) -> None:
        """Send due streams and events, retry mission transfers; ``wall_s`` is monotonic time."""
        self._wall_s = wall_s
        for ev in self.ap.pop_events():
            self._event(ev)
        now = self.ap.t_s
        min_interval = self.speedup / MAX_WALL_RATE_HZ
        for msg_id, st in self.streams.items():
            if st.interval_s <= 0.0 or now < st.next_s:
                continue
            interval = max(st.interval_s, min_interval)
            if st.next_s > 0.0 and now - st.next_s > interval:
                self.stats.late += 1
            self.stats.sent += 1
            # Keep the average rate through small delays, but after a stall do not bunch the
            # catch-up: successive messages stay at least half an interval apart.
            nxt = st.next_s + interval if st.next_s > 0 else now + interval
            st.next_s = max(nxt, now + 0.5 * interval)
            self.send(self._builders[msg_id]())
        self.missions.tick(wall_s)

    def _event(self, ev: Event) -> None:
        if ev.kind == "text":
            self.text(ev.text, ev.severity)
        elif ev.kind == "reached":
            self.send(self.mav.mission_item_reached_encode(ev.seq))
        elif ev.kind == "current":
            self.send(self._mission_current())
        elif ev.kind == "home":
            self.send(self._home_position())
        elif ev.kind in ("mode", "landed"):
            self.send(self._heartbeat())
            self.send(self._extended_sys_state())

    # --- message builders ------------------------------------------------------------------------
    def _time_boot_ms(self) -> int:
        return int(self.ap.t_s * 1000.0) & 0xFFFFFFFF

    def _reported_geo(self) -> tuple[float, float, float]:
        if self._cache_t != self.ap.t_s:
            self._cache_t = self.ap.t_s
            self._cache_geo = self.ap.geodetic(self.ap.body.reported_enu_m())
        return self._cache_geo

    def _heartbeat(self):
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

    def _sys_status(self):
        ap = self.ap
        health = (_SENSORS if ap.ready else _SENSORS & ~_NEEDS_READY) | _FENCE_OK
        if ap.body.battery_remaining < ap.settings.low_battery_fraction:
            health &= ~(mavlink.MAV_SYS_STATUS_SENSOR_BATTERY | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        rem = ap.body.battery_remaining
        return self.mav.sys_status_encode(
            _SENSORS, _SENSORS, health, 200,
            int(ap.body.battery.voltage_v(rem) * 1000), self._current_ca(),
            round(rem * 100), 0, 0, 0, 0, 0, 0,
        )  # fmt: skip

    def _current_ca(self) -> int:
        ap = self.ap
        if not ap.armed:
            return 50
        return 1500 if ap.body.landed else 2500 + int(40 * np.linalg.norm(ap.body.vel_enu_m_s))

    def _system_time(self):
        return self.mav.system_time_encode(
            int((self.unix_epoch_s + self.ap.t_s) * 1e6), self._time_boot_ms()
        )

    def _gps_raw_int(self):
        ap = self.ap
        lat, lon, alt = self._reported_geo()
        v = ap.body.vel_enu_m_s
        fix = mavlink.GPS_FIX_TYPE_3D_FIX if ap.ready else mavlink.GPS_FIX_TYPE_NO_FIX
        cog = (math.degrees(math.atan2(v[0], v[1])) % 360.0) if np.hypot(v[0], v[1]) > 0.2 else 0
        return self.mav.gps_raw_int_encode(
            int(ap.t_s * 1e6), fix, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            80, 120, int(np.hypot(v[0], v[1]) * 100), int(cog * 100), 12 if ap.ready else 3,
        )  # fmt: skip

    def _global_position_int(self):
        ap = self.ap
        lat, lon, alt = self._reported_geo()
        v = ap.body.vel_enu_m_s
        rel = ap.body.reported_enu_m()[2] - ap.home_enu_m[2]
        hdg = int(math.degrees(ap.body.yaw_rad) % 360.0 * 100)
        return self.mav.global_position_int_encode(
            self._time_boot_ms(), round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            round(rel * 1000), int(v[1] * 100), int(v[0] * 100), int(-v[2] * 100), hdg,
        )  # fmt: skip

    def _local_position_ned(self):
        p = self.ap.body.reported_enu_m()
        v = self.ap.body.vel_enu_m_s
        return self.mav.local_position_ned_encode(
            self._time_boot_ms(), p[1], p[0], -p[2], v[1], v[0], -v[2]
        )

    def _attitude(self):
        roll, pitch, yaw = self.ap.body.attitude_rad()
        yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
        return self.mav.attitude_encode(self._time_boot_ms(), roll, pitch, yaw, 0.0, 0.0, 0.0)

    def _quaternion(self) -> list[float]:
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

    def _accel_frd_m_s2(self) -> tuple[float, float, float]:
        """Specific force in the body frame (what an accelerometer reads), m/s^2."""
        roll, pitch, _ = self.ap.body.attitude_rad()
        g = 9.80665
        if self.ap.body.landed:
            return 0.0, 0.0, -g
        return g * math.sin(pitch), -g * math.sin(roll) * math.cos(pitch), -g * math.cos(
            roll) * math.cos(pitch)

    def _attitude_quaternion(self):
        q = self._quaternion()
        return self.mav.attitude_quaternion_encode(self._time_boot_ms(), *q, 0.0, 0.0, 0.0)

    def _altitude(self):
        _, _, alt = self._reported_geo()
        rel = alt - self.ap.origin.alt_m - self.ap.home_enu_m[2]
        local = self.ap.body.reported_enu_m()[2]
        return self.mav.altitude_encode(int(self.ap.t_s * 1e6), alt, alt, local, rel, math.nan,
                                        max(self.ap.body.pos_enu_m[2], 0.0))

    def _highres_imu(self):
        ax, ay, az = self._accel_frd_m_s2()
        return self.mav.highres_imu_encode(int(self.ap.t_s * 1e6), ax, ay, az, 0.0, 0.0, 0.0,
                                           0.2, 0.0, 0.4, 950.0, 0.0, 0.0, 25.0, 0x1FFF)

    def _scaled_imu(self):
        ax, ay, az = (int(v / 9.80665 * 1000) for v in self._accel_frd_m_s2())
        return self.mav.scaled_imu_encode(self._time_boot_ms(), ax, ay, az, 0, 0, 0, 200, 0, 400)

    def _raw_imu(self):
        ax, ay, az = (int(v / 9.80665 * 1000) for v in self._accel_frd_m_s2())
        return self.mav.raw_imu_encode(int(self.ap.t_s * 1e6), ax, ay, az, 0, 0, 0, 200, 0, 400)

    def _odometry(self):
        p = self.ap.body.reported_enu_m()
        v = self.ap.body.vel_enu_m_s
        nan21 = [math.nan] * 21
        return self.mav.odometry_encode(
            int(self.ap.t_s * 1e6), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
            p[1], p[0], -p[2], self._quaternion(), v[1], v[0], -v[2], 0.0, 0.0, 0.0,
            nan21, nan21,
        )  # fmt: skip

    def _ekf_status_report(self):
        flags = 0
        if self.ap.ready:
            flags = (
                mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_VELOCITY_VERT
                | mavlink.EKF_POS_HORIZ_REL | mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_POS_VERT_ABS
                | mavlink.EKF_PRED_POS_HORIZ_REL | mavlink.EKF_PRED_POS_HORIZ_ABS
            )
        return self.mav.ekf_status_report_encode(flags, 0.02, 0.02, 0.02, 0.02, 0.0)

    def _ground_truth(self):
        """HIL_STATE_QUATERNION with the *true* state, as PX4 SITL's ground-truth stream."""
        ap = self.ap
        lat, lon, alt = ap.geodetic(ap.body.pos_enu_m)
        v = ap.body.vel_enu_m_s
        ax, ay, az = (int(a / 9.80665 * 1000) for a in self._accel_frd_m_s2())
        return self.mav.hil_state_quaternion_encode(
            int(ap.t_s * 1e6), self._quaternion(), 0.0, 0.0, 0.0,
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
            int(v[1] * 100), int(v[0] * 100), int(-v[2] * 100),
            int(np.linalg.norm(ap.body.air_vel_enu_m_s) * 100),
            int(np.linalg.norm(ap.body.air_vel_enu_m_s) * 100), ax, ay, az,
        )  # fmt: skip

    def _vfr_hud(self):
        ap = self.ap
        v = ap.body.vel_enu_m_s
        air = ap.body.air_vel_enu_m_s
        _, _, alt = self._reported_geo()
        throttle = 0 if not ap.armed else (20 if ap.body.landed else 50)
        return self.mav.vfr_hud_encode(
            float(np.linalg.norm(air[:2])), float(np.hypot(v[0], v[1])),
            int(math.degrees(ap.body.yaw_rad) % 360.0), throttle, alt, float(v[2]),
        )  # fmt: skip

    def _home_position(self):
        ap = self.ap
        lat, lon, alt = ap.geodetic(ap.home_enu_m)
        h = ap.home_enu_m
        return self.mav.home_position_encode(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), h[1], h[0], -h[2],
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(ap.t_s * 1e6),
        )  # fmt: skip

    def _extended_sys_state(self):
        return self.mav.extended_sys_state_encode(
            mavlink.MAV_VTOL_STATE_UNDEFINED, self.ap.landed_state()
        )

    def _battery_status(self):
        ap = self.ap
        rem = ap.body.battery_remaining
        cells = ap.body.battery.cells
        cell_mv = int(ap.body.battery.voltage_v(rem) / cells * 1000)
        voltages = [cell_mv] * cells + [65535] * (10 - cells)
        used_mah = int((1.0 - rem) * 5000)
        return self.mav.battery_status_encode(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, voltages,
            self._current_ca(), used_mah, -1, round(rem * 100),
        )  # fmt: skip

    def _mission_current(self):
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

    def _autopilot_version(self):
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

    # --- receiving -----------------------------------------------------------------------------
    def datagram(self, data: bytes, addr: Address, wall_s: float) -> None:
        """Handle one received datagram from ``addr``."""
        self._wall_s = wall_s
        if self.silent:
            return
        try:
            msgs = self.mav.parse_buffer(data) or []
        except mavlink.MAVError as e:
            log.debug("vehicle %d: bad datagram from %s: %s", self.ap.system_id, addr, e)
            return
        self.peers[addr] = wall_s
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                continue
            target = getattr(msg, "target_system", None)
            if target not in (None, 0, self.ap.system_id):
                continue
            handler = getattr(self, "_on_" + msg.get_type().lower(), None)
            if handler is not None:
                handler(msg, addr)
            else:
                self.missions.handle(msg, addr, wall_s)

    def _ack(self, command: int, result: int, addr: Address, msg) -> None:
        self.send(
            self.mav.command_ack_encode(
                command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            ),
            addr,
        )

    def _on_command_long(self, msg, addr: Address) -> None:
        p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._command(msg.command, p, None, msg, addr)

    def _on_command_int(self, msg, addr: Address) -> None:
        lat = msg.x / 1e7 if msg.frame in GLOBAL_FRAMES else float(msg.x)
        lon = msg.y / 1e7 if msg.frame in GLOBAL_FRAMES else float(msg.y)
        if msg.x == 0 and msg.y == 0 and msg.frame in GLOBAL_FRAMES:
            lat = lon = math.nan
        p = (msg.param1, msg.param2, msg.param3, msg.param4, lat, lon, msg.z)
        self._command(msg.command, p, msg.frame, msg, addr)

    def _command(self, cmd: int, p: tuple, frame: int | None, msg, addr: Address) -> None:
        ap = self.ap
        C = mavlink
        follow_up = None
        log.debug("vehicle %d: command %d %s frame %s", ap.system_id, cmd, p, frame)
        if cmd == C.MAV_CMD_COMPONENT_ARM_DISARM:
            force = abs(p[1] - FORCE_MAGIC) < 0.5
            result = ap.arm(force=force) if p[0] >= 0.5 else ap.disarm(force=force)
        elif cmd == C.MAV_CMD_NAV_TAKEOFF:
            alt = p[6]
            rel = frame in (C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
            if ap.firmware.takeoff_alt_is_amsl and rel and math.isfinite(alt):
                alt = alt + ap.origin.alt_m + ap.home_enu_m[2]
            result = ap.takeoff(alt if math.isfinite(alt) else None)
        elif cmd == C.MAV_CMD_NAV_LAND:
            result = ap.land()
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            result = ap.rtl()
        elif cmd == C.MAV_CMD_NAV_LOITER_UNLIM:
            result = ap.hold()
        elif cmd == C.MAV_CMD_DO_SET_MODE:
            mode = ap.firmware.decode_set_mode(p[0], p[1], p[2])
            result = DENIED if mode is None else ap.set_mode(mode)
        elif cmd == C.MAV_CMD_MISSION_START:
            first = int(p[0]) if p[0] > 0 else None
            result = ap.start_mission(first)
        elif cmd == C.MAV_CMD_DO_PAUSE_CONTINUE:
            result = ap.hold() if p[0] < 0.5 else ap.start_mission()
        elif cmd == C.MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = ap.set_mission_current(int(p[0]))
            result = ACCEPTED if ok else DENIED
            follow_up = self._mission_current()
        elif cmd == C.MAV_CMD_DO_REPOSITION:
            alt = p[6]
            rel = frame in (C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
            if rel and math.isfinite(alt):
                alt = alt + ap.origin.alt_m + ap.home_enu_m[2]
            result = ap.reposition(p[4], p[5], alt, p[0] if p[0] > 0 else None)
        elif cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            result = ap.change_speed(p[1])
        elif cmd == C.MAV_CMD_DO_SET_HOME:
            if p[0] >= 0.5:
                ap.home_enu_m = ap.body.pos_enu_m.copy()
                result = ACCEPTED
            else:
                result = self._set_home(p[4], p[5], p[6])
            follow_up = self._home_position()
        elif cmd == C.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(int(p[0]), p[1])
        elif cmd == C.MAV_CMD_GET_MESSAGE_INTERVAL:
            st = self.streams.get(int(p[0]))
            result = ACCEPTED if st is not None else UNSUPPORTED
            if st is not None:
                us = int(st.interval_s * 1e6) if st.interval_s > 0 else -1
                follow_up = self.mav.message_interval_encode(int(p[0]), us)
        elif cmd == C.MAV_CMD_REQUEST_MESSAGE:
            builder = self._builders.get(int(p[0]))
            result = ACCEPTED if builder is not None else UNSUPPORTED
            if builder is not None:
                follow_up = builder()
        elif cmd == C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result, follow_up = ACCEPTED, self._autopilot_version()
        elif cmd == C.MAV_CMD_GET_HOME_POSITION:
            result, follow_up = ACCEPTED, self._home_position()
        else:
            result = UNSUPPORTED
        log.debug("vehicle %d: command %d -> result %d", ap.system_id, cmd, result)
        self._ack(cmd, result, addr, msg)
        if follow_up is not None:
            self.send(follow_up, addr)

    def _set_home(self, lat: float, lon: float, alt: float) -> int:
        import pymap3d

        o = self.ap.origin
        if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(alt)):
            return FAILED
        e, n, u = pymap3d.geodetic2enu(lat, lon, alt, o.lat_deg, o.lon_deg, o.alt_m)
        self.ap.home_enu_m = np.array([float(e), float(n), float(u)])
        return ACCEPTED

    def _set_interval(self, msg_id: int, interval_us: float) -> int:
        if msg_id not in self._builders or msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return UNSUPPORTED
        st = self.streams.setdefault(msg_id, _Stream(0.0))
        if interval_us < 0:
            st.interval_s = 0.0
        elif interval_us == 0:
            hz = self._default_hz(msg_id)
            st.interval_s = 1.0 / hz if hz > 0 else 0.0
        else:
            st.interval_s = interval_us / 1e6
        st.next_s = 0.0
        return ACCEPTED

    def _on_request_data_stream(self, msg, addr: Address) -> None:
        groups = _DATA_STREAMS.keys() if msg.req_stream_id == 0 else [msg.req_stream_id]
        for g in groups:
            for msg_id in _DATA_STREAMS.get(g, ()):
                if msg.start_stop and msg.req_message_rate > 0:
                    self._set_interval(msg_id, 1e6 / msg.req_message_rate)
                else:
                    self._set_interval(msg_id, -1)

    def _on_manual_control(self, msg, addr: Address) -> None:
        def axis(v: int, default: float) -> float:
            return default if v == 32767 else max(-1.0, min(1.0, v / 1000.0))

        self.ap.manual_input(axis(msg.x, 0.0), axis(msg.y, 0.0), axis(msg.z, 0.5),
                             axis(msg.r, 0.0))

    def _on_set_position_target_local_ned(self, msg, addr: Address) -> None:
        mask = msg.type_mask
        pos = None if mask & 0b111 == 0b111 else np.array([msg.y, msg.x, -msg.z])
        vel = None if mask & 0b111000 == 0b111000 else np.array([msg.vy, msg.vx, -msg.vz])
        self.ap.offboard_setpoint(velocity_enu_m_s=vel, position_enu_m=pos)

    def _on_set_position_target_global_int(self, msg, addr: Address) -> None:
        import pymap3d

        ap = self.ap
        o = ap.origin
        mask = msg.type_mask
        if mask & 0b111 == 0b111:
            vel = np.array([msg.vy, msg.vx, -msg.vz])
            ap.offboard_setpoint(velocity_enu_m_s=vel)
            return
        alt = msg.alt
        if msg.coordinate_frame in (
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        ):
            alt = alt + o.alt_m + ap.home_enu_m[2]
        e, n, u = pymap3d.geodetic2enu(msg.lat_int / 1e7, msg.lon_int / 1e7, alt,
                                       o.lat_deg, o.lon_deg, o.alt_m)
        ap.offboard_setpoint(position_enu_m=np.array([float(e), float(n), float(u)]))

    def _on_file_transfer_protocol(self, msg, addr: Address) -> None:
        # No MAVLink FTP here: NAK every request at once (error "unknown command") so that
        # clients fall back to the parameter and mission protocols without waiting for timeouts.
        req = bytes(msg.payload)
        seq = (req[0] | req[1] << 8) + 1
        nak = bytearray(251)
        nak[0:2] = (seq & 0xFFFF).to_bytes(2, "little")
        nak[2] = req[2]  # session
        nak[3] = 129  # NAK
        nak[4] = 1  # size
        nak[5] = req[3]  # the opcode refused
        nak[12] = 7  # kErrUnknownCommand (no such command here)
        self.send(self.mav.file_transfer_protocol_encode(
            0, msg.get_srcSystem(), msg.get_srcComponent(), list(nak)), addr)

    def _on_timesync(self, msg, addr: Address) -> None:
        if msg.tc1 == 0:
            self.send(self.mav.timesync_encode(int(self.ap.t_s * 1e9), msg.ts1), addr)

    # --- parameters -----------------------------------------------------------------------------
    def _param_value(self, name: str):
        ap = self.ap
        names = list(ap.params)
        value, kind = ap.params[name]
        if kind == mavlink.MAV_PARAM_TYPE_INT32 and ap.firmware.params_bytewise:
            wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        else:
            wire = float(value)
        return self.mav.param_value_encode(name.encode(), wire, kind, len(names),
                                           names.index(name))

    def _on_param_request_list(self, msg, addr: Address) -> None:
        for name in self.ap.params:
            self.send(self._param_value(name), addr)

    def _on_param_request_read(self, msg, addr: Address) -> None:
        names = list(self.ap.params)
        name = msg.param_id if msg.param_index < 0 else (
            names[msg.param_index] if msg.param_index < len(names) else None)
        if name in self.ap.params:
            self.send(self._param_value(name), addr)

    def _on_param_set(self, msg, addr: Address) -> None:
        ap = self.ap
        name = msg.param_id
        if name not in ap.params:
            self.text(f"Parameter {name} not found", mavlink.MAV_SEVERITY_WARNING)
            return
        kind = ap.params[name][1]
        value = msg.param_value
        if kind == mavlink.MAV_PARAM_TYPE_INT32:
            if ap.firmware.params_bytewise and msg.param_type == mavlink.MAV_PARAM_TYPE_INT32:
                value = struct.unpack("<i", struct.pack("<f", value))[0]
            else:
                value = round(value)
        ap.set_param(name, value)
        self.send(self._param_value(name), addr)



class UdpLink(asyncio.DatagramProtocol):
    """The asyncio socket of one vehicle, feeding a :class:`VehicleEndpoint`."""

    def __init__(self, clock: Callable[[], float]):
        self.clock = clock
        self.endpoint: VehicleEndpoint | None = None
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        if self.endpoint is not None:
            self.endpoint.datagram(data, (addr[0], addr[1]), self.clock())

    def error_received(self, exc: Exception) -> None:
        # ICMP "port unreachable" while no client listens yet: normal for UDP streaming.
        log.debug("udp error: %s", exc)

    def sendto(self, data: bytes, addr: Address) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.transport.sendto(data, addr)
