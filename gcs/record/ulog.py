"""Reader of PX4 flight logs (``.ulg``): ``vehicle_global_position`` samples, via pyulog.

pyulog resynchronises over damaged bytes and stops quietly at a message cut short by the end of
the file. Before handing the file to it, the message framing (a 16-byte header, then messages of
``uint16 size, uint8 type, payload``) is walked here so that a truncated or corrupt file is
reported with the record and byte where it breaks, instead of losing samples unnoticed.

Times are the ``timestamp`` field (PX4's microseconds since boot). Samples flagged invalid
(``lat_lon_valid`` / ``alt_valid`` false, where the log has those fields) are left out. Arming
comes from ``vehicle_status.arming_state`` (2 = armed); time zero is the first position at or
after arming. The ``MAV_SYS_ID`` parameter, when present, must match a requested system id.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from gcs.errors import InputError
from gcs.record.files import (
    ULOG_MAGIC,
    Samples,
    TruncatedTail,
    open_log,
    where_from,
)

HEADER_LEN = 16
#: Message types of ULog file format version 1.
MESSAGE_TYPES = frozenset(b"BFIMPQARDLCSO")
ARMING_STATE_ARMED = 2
TOPIC = "vehicle_global_position"


def check_framing(data: bytes, path: Path) -> None:
    """Raise :class:`InputError` unless ``data`` is a ULog header and a run of whole messages."""
    n = len(data)
    if n < HEADER_LEN or not data.startswith(ULOG_MAGIC):
        raise InputError("truncated or not a ULog: no complete 16-byte ULog header", path=path)
    off, rec = HEADER_LEN, 0
    while off < n:
        rec += 1
        where = f"record {rec} (byte {off})"
        if off + 3 > n:
            raise TruncatedTail(off, "truncated: the file ends inside a message header", where)
        size, mtype = struct.unpack_from("<HB", data, off)
        if mtype not in MESSAGE_TYPES:
            raise InputError(f"corrupt: unknown message type 0x{mtype:02x}", path=path,
                             where=where)
        if off + 3 + size > n:
            raise TruncatedTail(off, "truncated: the file ends inside this message", where)
        off += 3 + size


def read(path: Path, *, system_id: int | None = None, strict: bool = False) -> Samples:
    """Position samples from a ULog (see ``read_track`` for ``strict``)."""
    from pyulog import ULog  # parser: loaded only when a .ulg is read

    log = open_log(path, check_framing,
                   lambda src: ULog(src, message_name_filter_list=[TOPIC, "vehicle_status"]),
                   strict=strict, what="ULog")
    if log.file_corruption:
        raise InputError("corrupt: pyulog found damaged data in the log", path=path)
    sysid_param = log.initial_parameters.get("MAV_SYS_ID")
    if system_id is not None and sysid_param is not None and int(sysid_param) != system_id:
        raise InputError(
            f"the log is of system id {int(sysid_param)} (MAV_SYS_ID), not {system_id}",
            path=path,
        )
    datasets = {(d.name, d.multi_id): d.data for d in log.data_list}
    pos = datasets.get((TOPIC, 0))
    if pos is None or len(pos["timestamp"]) == 0:
        raise InputError(f"no position messages ({TOPIC})", path=path)
    t_us = pos["timestamp"].astype(float)
    valid = np.ones(len(t_us), dtype=bool)
    for flag in ("lat_lon_valid", "alt_valid"):
        if flag in pos:
            valid &= pos[flag].astype(bool)
    index = np.flatnonzero(valid)
    if index.size == 0:
        raise InputError(f"no valid position in {TOPIC} (lat_lon_valid/alt_valid)", path=path)
    status = datasets.get(("vehicle_status", 0))
    first, last = _flight_span(t_us[index], status)
    index = index[first:last]
    if index.size == 0:
        raise InputError(f"no {TOPIC} messages while the vehicle was armed", path=path)
    labels = [f"{TOPIC} message {int(i) + 1}" for i in index]
    t_s = t_us[index] / 1e6
    return Samples(
        t_s - t_s[0], pos["lat"][index], pos["lon"][index], pos["alt"][index], where_from(labels),
        system_id=None if sysid_param is None else int(sysid_param),
    )


def _flight_span(t_us: np.ndarray, status: dict | None) -> tuple[int, int]:
    """Index range from the first arming to the first disarmed status after the last arming."""
    if status is None or "arming_state" not in status:
        return 0, len(t_us)
    armed = status["arming_state"] == ARMING_STATE_ARMED
    if not armed.any():
        return 0, len(t_us)
    st = status["timestamp"].astype(float)
    k_arm = int(np.argmax(armed))
    k_last = int(len(armed) - 1 - np.argmax(armed[::-1]))
    after = np.flatnonzero(~armed[k_last:])
    first = int(np.searchsorted(t_us, st[k_arm], side="left"))
    last = (
        int(np.searchsorted(t_us, st[k_last + after[0]], side="right"))
        if after.size
        else len(t_us)
    )
    return first, last
