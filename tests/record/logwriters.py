"""Writers of small genuine flight logs for the reader tests.

* ``.tlog``: messages packed by pymavlink's own MAVLink encoder, each after an 8-byte big-endian
  microsecond timestamp (the tlog layout).
* ``.bin``: ArduPilot DataFlash, written per the format (FMT messages defining each message
  type, then ``0xA3 0x95 type`` + little-endian payload); pymavlink has no DataFlash writer.
* ``.ulg``: PX4 ULog version 1, written per the format spec (header, flag bits, formats,
  parameters, subscriptions, data); pyulog has no writer for a log built from scratch.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
from pymavlink.dialects.v10 import ardupilotmega as mavlink1
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

BOOT_OFFSET_S = 12.5  # the logs start some time after the autopilot booted
UNIX_START_US = 1_760_000_000_000_000


def track_samples(n: int = 50, rate_hz: float = 10.0, lat0: float = 47.397742):
    """``(t_s, lat_deg, lon_deg, alt_m)`` of a slow climb to the north-east."""
    t = np.arange(n) / rate_hz
    return t, lat0 + 1e-6 * np.arange(n), 8.545594 + 1e-6 * np.arange(n), 488.0 + 0.1 * t


# --- tlog -----------------------------------------------------------------------------------


def tlog_records(
    sysid: int,
    t_s,
    lat_deg,
    lon_deg,
    alt_m,
    *,
    arm_at_s: float | None = None,
    disarm_at_s: float | None = None,
    mavlink_version: int = 2,
    zero_boot_time: bool = False,
) -> list[tuple[int, bytes]]:
    """``(timestamp_us, frame)`` records of one vehicle: heartbeats, attitude and positions."""
    mod = mavlink2 if mavlink_version == 2 else mavlink1
    mav = mod.MAVLink(None, srcSystem=sysid, srcComponent=1)
    out = []
    armed_flag = mod.MAV_MODE_FLAG_SAFETY_ARMED
    for k, t in enumerate(np.asarray(t_s, dtype=float)):
        stamp = UNIX_START_US + round((t + 0.013) * 1e6)
        if k % 5 == 0:
            armed = arm_at_s is not None and t >= arm_at_s and (
                disarm_at_s is None or t < disarm_at_s
            )
            hb = mod.MAVLink_heartbeat_message(
                mod.MAV_TYPE_QUADROTOR, mod.MAV_AUTOPILOT_PX4,
                armed_flag if armed else 0, 0, mod.MAV_STATE_ACTIVE, 3,
            )
            out.append((stamp - 1000, bytes(hb.pack(mav))))
            mav.seq = (mav.seq + 1) % 256
        att = mod.MAVLink_attitude_message(int((t + BOOT_OFFSET_S) * 1e3), 0.1, 0.2, 0.3, 0, 0, 0)
        out.append((stamp - 500, bytes(att.pack(mav))))
        mav.seq = (mav.seq + 1) % 256
        boot_ms = 0 if zero_boot_time else round((t + BOOT_OFFSET_S) * 1e3)
        gp = mod.MAVLink_global_position_int_message(
            boot_ms, round(lat_deg[k] * 1e7), round(lon_deg[k] * 1e7),
            round(alt_m[k] * 1e3), round((alt_m[k] - alt_m[0]) * 1e3), 0, 0, 0, 0,
        )
        out.append((stamp, bytes(gp.pack(mav))))
        mav.seq = (mav.seq + 1) % 256
    return out


def gcs_heartbeats(n: int = 3) -> list[tuple[int, bytes]]:
    """Heartbeats of a ground station (system 255): never a vehicle."""
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    hb = mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
    )
    return [(UNIX_START_US + k * 1_000_000, bytes(hb.pack(mav))) for k in range(n)]


def write_tlog(path: Path, records: list[tuple[int, bytes]]) -> Path:
    """Write records sorted by timestamp, as a ground station logs them."""
    records = sorted(records, key=lambda r: r[0])
    Path(path).write_bytes(b"".join(struct.pack(">Q", ts) + frame for ts, frame in records))
    return Path(path)


# --- DataFlash .bin ---------------------------------------------------------------------------

DF_HEAD = b"\xa3\x95"
DF_STRUCT = {"Q": "Q", "B": "B", "I": "I", "H": "H", "c": "h", "L": "i", "e": "i", "f": "f",
             "n": "4s", "N": "16s", "Z": "64s", "h": "h", "C": "H"}
DF_MESSAGES = {
    # name: (type id, format, columns) -- as ArduPilot 4.x logs them
    "PARM": (64, "QNff", "TimeUS,Name,Value,Default"),
    "GPS": (65, "QBBIHBcLLeffffB", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,"
                                   "Yaw,U"),
    "POS": (66, "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt"),
    "EV": (67, "QB", "TimeUS,Id"),
    "ATT": (68, "QccccCCCCB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF"),
}


def _df_struct(fmt: str) -> struct.Struct:
    return struct.Struct("<" + "".join(DF_STRUCT[c] for c in fmt))


def _df_fmt_message(type_id: int, name: str, fmt: str, columns: str) -> bytes:
    length = 3 + _df_struct(fmt).size
    body = struct.pack("<BB4s16s64s", type_id, length, name.encode(), fmt.encode(),
                       columns.encode())
    return DF_HEAD + bytes([0x80]) + body


def df_message(name: str, *values) -> bytes:
    type_id, fmt, _ = DF_MESSAGES[name]
    return DF_HEAD + bytes([type_id]) + _df_struct(fmt).pack(*values)


def dataflash_bytes(
    t_s,
    lat_deg,
    lon_deg,
    alt_m,
    *,
    kind: str = "POS",
    arm_at_s: float | None = None,
    sysid: int | None = None,
) -> bytes:
    """A DataFlash log with position messages of ``kind`` (POS or GPS) and some attitude."""
    out = [_df_fmt_message(0x80, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")]
    out += [_df_fmt_message(tid, name, fmt, cols) for name, (tid, fmt, cols) in DF_MESSAGES.items()]
    if sysid is not None:
        out.append(df_message("PARM", 1000, b"SYSID_THISMAV", float(sysid), 1.0))
    armed = False
    for k, t in enumerate(np.asarray(t_s, dtype=float)):
        us = round((t + BOOT_OFFSET_S) * 1e6)
        if arm_at_s is not None and not armed and t >= arm_at_s:
            out.append(df_message("EV", us - 10, 10))
            armed = True
        out.append(df_message("ATT", us - 5, 0, 10, 0, 20, 0, 300, 0, 0, 1))
        lat, lon = round(lat_deg[k] * 1e7), round(lon_deg[k] * 1e7)
        if kind == "POS":
            out.append(df_message("POS", us, lat, lon, float(alt_m[k]), 1.0, 1.0))
        else:
            out.append(df_message("GPS", us, 0, 3, 1000, 2300, 12, 80, lat, lon,
                                  round(alt_m[k] * 100), 0.0, 0.0, 0.0, 0.0, 1))
    return b"".join(out)


# --- ULog -----------------------------------------------------------------------------------

ULOG_GPOS_FIELDS = [
    ("uint64_t", "timestamp", "Q"),
    ("uint64_t", "timestamp_sample", "Q"),
    ("double", "lat", "d"),
    ("double", "lon", "d"),
    ("float", "alt", "f"),
    ("float", "alt_ellipsoid", "f"),
    ("float", "eph", "f"),
    ("float", "epv", "f"),
]
ULOG_STATUS_FIELDS = [("uint64_t", "timestamp", "Q"), ("uint8_t", "arming_state", "B")]


def _ulog_msg(mtype: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), mtype[0]) + payload


def _ulog_format(name: str, fields) -> bytes:
    text = name + ":" + "".join(f"{ctype} {fname};" for ctype, fname, _ in fields)
    return _ulog_msg(b"F", text.encode())


def ulog_bytes(
    t_s,
    lat_deg,
    lon_deg,
    alt_m,
    *,
    arm_at_s: float | None = None,
    sysid: int | None = None,
) -> bytes:
    """A ULog with vehicle_global_position (msg id 0) and vehicle_status (msg id 1)."""
    out = [b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 0)]
    out.append(_ulog_msg(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0)))
    out.append(_ulog_format("vehicle_global_position", ULOG_GPOS_FIELDS))
    out.append(_ulog_format("vehicle_status", ULOG_STATUS_FIELDS))
    key = b"char[9] sys_name"
    out.append(_ulog_msg(b"I", bytes([len(key)]) + key + b"PX4_TEST\x00"))
    if sysid is not None:
        key = b"int32_t MAV_SYS_ID"
        out.append(_ulog_msg(b"P", bytes([len(key)]) + key + struct.pack("<i", sysid)))
    out.append(_ulog_msg(b"A", struct.pack("<BH", 0, 0) + b"vehicle_global_position"))
    out.append(_ulog_msg(b"A", struct.pack("<BH", 0, 1) + b"vehicle_status"))
    gpos = struct.Struct("<" + "".join(c for _, _, c in ULOG_GPOS_FIELDS))
    status = struct.Struct("<" + "".join(c for _, _, c in ULOG_STATUS_FIELDS))
    for k, t in enumerate(np.asarray(t_s, dtype=float)):
        us = round((t + BOOT_OFFSET_S) * 1e6)
        if k % 5 == 0:
            state = 2 if arm_at_s is not None and t >= arm_at_s else 1
            out.append(_ulog_msg(b"D", struct.pack("<H", 1) + status.pack(us - 100, state)))
        payload = gpos.pack(us, us - 2000, lat_deg[k], lon_deg[k], alt_m[k], alt_m[k] + 47.0,
                            0.5, 0.8)
        out.append(_ulog_msg(b"D", struct.pack("<H", 0) + payload))
    return b"".join(out)
