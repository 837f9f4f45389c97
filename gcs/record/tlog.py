"""Reader of MAVLink telemetry logs (``.tlog``): GLOBAL_POSITION_INT samples of one vehicle.

A tlog is a sequence of records, each an 8-byte big-endian timestamp (microseconds, the ground
station's clock when the message arrived) followed by one raw MAVLink 1 or 2 frame. The frames are
walked here so that every problem can be pinned to a record and byte offset; the messages the
reader needs (HEARTBEAT, GLOBAL_POSITION_INT) are decoded and checksum-checked by pymavlink.

Sample times are the vehicle's own ``time_boot_ms`` (stamped when the position was computed,
unlike the arrival stamps, which bunch up on a busy link); a vehicle that leaves ``time_boot_ms``
at zero is timed by the arrival stamps instead. Arming comes from the vehicle's HEARTBEAT
``base_mode``; time zero is the first position at or after the first armed heartbeat, and samples
after the last disarm are left out (see :mod:`gcs.record.files`).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from gcs.errors import InputError
from gcs.record.files import Samples, TruncatedTail, pick_system, refuse_or_warn, where_from

MSG_HEARTBEAT = 0
MSG_GLOBAL_POSITION_INT = 33
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_COMP_ID_AUTOPILOT1 = 1
#: ``(record, offset, stamp_us, stx, sysid, compid, msgid, frame)`` of one tlog record.
Frame = tuple[int, int, int, int, int, int, int, bytes]


def _parser() -> Any:
    """A private MAVLink 2 decoder (it reads MAVLink 1 frames too); no global dialect is set."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # parser: only for .tlog

    return mavlink2.MAVLink(None)


def _frames(data: bytes, path: Path) -> Iterator[Frame]:
    """Yield ``(record, offset, stamp_us, stx, sysid, compid, msgid, frame)``; raise if broken."""
    n = len(data)
    off = 0
    rec = 0
    while off < n:
        rec += 1
        where = f"record {rec} (byte {off})"
        if off + 8 + 8 > n:
            raise TruncatedTail(off, "truncated: the file ends inside this record", where)
        (stamp_us,) = struct.unpack_from(">Q", data, off)
        stx = data[off + 8]
        length = data[off + 9]
        if stx == 0xFD:
            incompat = data[off + 10]
            size = 10 + length + 2 + (13 if incompat & 0x01 else 0)
            sysid, compid = data[off + 13], data[off + 14]
            msgid = int.from_bytes(data[off + 15 : off + 18], "little")
        elif stx == 0xFE:
            size = 6 + length + 2
            sysid, compid, msgid = data[off + 11], data[off + 12], data[off + 13]
        else:
            raise InputError(
                f"corrupt: no MAVLink frame start after the timestamp (byte 0x{stx:02x})",
                path=path, where=where,
            )
        end = off + 8 + size
        if end > n:
            raise TruncatedTail(off, "truncated: the file ends inside this MAVLink frame", where)
        yield rec, off, stamp_us, stx, sysid, compid, msgid, data[off + 8 : end]
        off = end


def _whole_frames(data: bytes, path: Path, *, strict: bool) -> Iterator[Frame]:
    """:func:`_frames`, stopping at a cut last record unless ``strict``."""
    try:
        yield from _frames(data, path)
    except TruncatedTail as cut:
        refuse_or_warn(cut, path, strict=strict)


def read(path: Path, *, system_id: int | None = None, strict: bool = False) -> Samples:
    """Position samples of one vehicle from a tlog (see ``read_track`` for ``strict``)."""
    data = Path(path).read_bytes()
    if not data:
        raise InputError("the file is empty", path=path)
    mav = _parser()
    pos: dict[int, list[tuple]] = {}  # sysid -> (compid, rec, stamp_us, boot_ms, lat, lon, alt)
    beats: dict[int, list[tuple[float, bool]]] = {}  # sysid -> (stamp_us, armed)
    for rec, off, stamp_us, _stx, sysid, compid, msgid, frame in _whole_frames(
        data, path, strict=strict
    ):
        if msgid not in (MSG_HEARTBEAT, MSG_GLOBAL_POSITION_INT):
            continue
        try:
            m = mav.decode(bytearray(frame))
        except Exception as e:  # pymavlink raises MAVError or struct errors on bad frames
            name = "HEARTBEAT" if msgid == MSG_HEARTBEAT else "GLOBAL_POSITION_INT"
            raise InputError(f"corrupt {name} ({e})", path=path,
                             where=f"record {rec} (byte {off})") from None
        if msgid == MSG_HEARTBEAT:
            if m.type != MAV_TYPE_GCS and m.autopilot != MAV_AUTOPILOT_INVALID:
                armed = bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
                beats.setdefault(sysid, []).append((stamp_us, armed))
        else:
            pos.setdefault(sysid, []).append(
                (compid, rec, stamp_us, m.time_boot_ms, m.lat, m.lon, m.alt)
            )
    sid = pick_system(path, list(pos), system_id, what="GLOBAL_POSITION_INT")
    rows = pos[sid]
    comps = {r[0] for r in rows}
    comp = MAV_COMP_ID_AUTOPILOT1 if MAV_COMP_ID_AUTOPILOT1 in comps else min(comps)
    table = np.array([r[1:] for r in rows if r[0] == comp], dtype=float)
    recs, stamps_us, boot_ms = table[:, 0], table[:, 1], table[:, 2]
    first, last = _flight_span(stamps_us, beats.get(sid, []))
    if first >= last:
        raise InputError(
            f"no GLOBAL_POSITION_INT from system id {sid} while it was armed", path=path
        )
    sl = slice(first, last)
    t_s = boot_ms[sl] / 1e3 if boot_ms.any() else stamps_us[sl] / 1e6
    labels = [f"record {int(r)} (GLOBAL_POSITION_INT)" for r in recs[sl]]
    return Samples(
        t_s - t_s[0], table[sl, 3] / 1e7, table[sl, 4] / 1e7, table[sl, 5] / 1e3,
        where_from(labels), system_id=sid,
    )


def _flight_span(stamp_us: np.ndarray, beats: list[tuple[float, bool]]) -> tuple[int, int]:
    """Index range of the positions from the first arming to the last disarming."""
    if not beats or not any(armed for _, armed in beats):
        return 0, len(stamp_us)
    t = np.array([b[0] for b in beats])
    armed = np.array([b[1] for b in beats])
    k_arm = int(np.argmax(armed))
    t_arm = t[k_arm]
    # the first disarmed heartbeat after the last armed one, if the log has it
    k_last = int(len(armed) - 1 - np.argmax(armed[::-1]))
    after = np.flatnonzero(~armed[k_last:])
    first = int(np.searchsorted(stamp_us, t_arm, side="left"))
    last = (
        int(np.searchsorted(stamp_us, t[k_last + after[0]], side="right"))
        if after.size
        else len(stamp_us)
    )
    return first, last
