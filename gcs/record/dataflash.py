"""Reader of ArduPilot DataFlash logs (``.bin``): POS (EKF position) or else GPS samples.

pymavlink's DFReader decodes the messages and applies the format multipliers (Lat/Lng to
degrees, centimetre altitudes to metres). DFReader quietly skips damaged bytes and drops a
message cut short at the end of the file; a track must not silently lose samples, so the framing
is checked here first: every byte of the file must belong to a whole message (a tail of 0x00 or
0xFF padding, as block-based logging leaves, is allowed).

POS (the EKF's estimate, the same solution MAVLink's GLOBAL_POSITION_INT carries) is preferred;
without POS, GPS samples of the first receiver with a 3D fix are used. Times are ``TimeUS`` (the
autopilot's microseconds since boot). Arming comes from ARM (``ArmState``) or EV (events 10
ARMED, 11 DISARMED); time zero is the first position at or after arming. The log's
``SYSID_THISMAV`` parameter, when present, must match a requested system id.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from gcs.errors import InputError
from gcs.record.files import Samples, TruncatedTail, open_log, quiet, where_from

HEAD = b"\xa3\x95"
FMT_TYPE = 0x80
FMT_LEN = 89
EV_ARMED, EV_DISARMED = 10, 11
GPS_FIX_3D = 3
PADDING = (0x00, 0xFF)


def check_framing(data: bytes, path: Path) -> None:
    """Raise :class:`InputError` unless ``data`` is a run of whole DataFlash messages."""
    lengths = {FMT_TYPE: FMT_LEN}
    off, n, rec = 0, len(data), 0
    while off < n:
        rec += 1
        where = f"record {rec} (byte {off})"
        if data[off] in PADDING and data[off:].count(data[off]) == n - off:
            return  # block-based logging pads the last page with 0x00 / erased-flash 0xFF
        if off + 3 > n:
            raise TruncatedTail(off, "truncated: the file ends inside a message header", where)
        if data[off : off + 2] != HEAD:
            raise InputError("corrupt: no DataFlash message header here", path=path, where=where)
        mtype = data[off + 2]
        if mtype not in lengths:
            raise InputError(f"corrupt: message type {mtype} was never defined by FMT",
                             path=path, where=where)
        size = lengths[mtype]
        if off + size > n:
            raise TruncatedTail(off, "truncated: the file ends inside this message", where)
        if mtype == FMT_TYPE:
            ftype, flen = data[off + 3], data[off + 4]
            if flen < 3:
                raise InputError(f"corrupt FMT: length {flen}", path=path, where=where)
            lengths[ftype] = flen
        off += size


def read(path: Path, *, system_id: int | None = None, strict: bool = False) -> Samples:
    """Position samples from a DataFlash log (see ``read_track`` for ``strict``)."""
    from pymavlink import DFReader  # parser: loaded only when a .bin is read

    log = open_log(path, check_framing,
                   lambda src: DFReader.DFReader_binary(src, zero_time_base=True),
                   strict=strict, what="DataFlash log")
    try:
        rows: dict[str, list[tuple]] = {"POS": [], "GPS": []}
        arm_events: list[tuple[float, bool]] = []
        sysid_param = None
        with quiet():
            while True:
                m = log.recv_match(type=["POS", "GPS", "EV", "ARM", "PARM"])
                if m is None:
                    break
                kind = m.get_type()
                start = log.offset - m.fmt.len
                if kind == "POS":
                    rows["POS"].append((start, m.TimeUS, m.Lat, m.Lng, m.Alt))
                elif kind == "GPS":
                    if getattr(m, "I", 0) == 0 and m.Status >= GPS_FIX_3D:
                        rows["GPS"].append((start, m.TimeUS, m.Lat, m.Lng, m.Alt))
                elif kind == "EV" and m.Id in (EV_ARMED, EV_DISARMED):
                    arm_events.append((m.TimeUS, m.Id == EV_ARMED))
                elif kind == "ARM":
                    arm_events.append((m.TimeUS, bool(m.ArmState)))
                elif kind == "PARM" and m.Name == "SYSID_THISMAV":
                    sysid_param = int(m.Value)
    except (struct.error, AttributeError, ValueError) as e:
        raise InputError(f"corrupt DataFlash log ({e})", path=path) from None
    finally:
        log.close()
    if system_id is not None and sysid_param is not None and sysid_param != system_id:
        raise InputError(
            f"the log is of system id {sysid_param} (SYSID_THISMAV), not {system_id}", path=path
        )
    kind = "POS" if rows["POS"] else "GPS"
    if not rows[kind]:
        raise InputError("no position messages (POS, or GPS with a 3D fix)", path=path)
    table = np.array(rows[kind], dtype=float)
    t_us = table[:, 1]
    first, last = _flight_span(t_us, sorted(arm_events))
    if first >= last:
        raise InputError(f"no {kind} messages while the vehicle was armed", path=path)
    sl = slice(first, last)
    labels = [f"{kind} message at byte {int(b)}" for b in table[sl, 0]]
    t_s = t_us[sl] / 1e6
    return Samples(t_s - t_s[0], table[sl, 2], table[sl, 3], table[sl, 4], where_from(labels),
                   system_id=sysid_param)


def _flight_span(t_us: np.ndarray, events: list[tuple[float, bool]]) -> tuple[int, int]:
    """Index range from the first arming to the last disarming after it (whole log if none)."""
    arms = [t for t, armed in events if armed]
    if not arms:
        return 0, len(t_us)
    t_arm = arms[0]
    disarms = [t for t, armed in events if not armed and t >= arms[-1]]
    first = int(np.searchsorted(t_us, t_arm, side="left"))
    last = int(np.searchsorted(t_us, disarms[0], side="right")) if disarms else len(t_us)
    return first, last
