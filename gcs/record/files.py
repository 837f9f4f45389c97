"""Open a recorded flight from any supported file: pick the reader, check the samples.

:func:`read_track` looks at the first bytes of the file and, when they say nothing, at its
extension. Every reader hands back plain sample arrays with a location label per sample ("line 7",
"message 230"); :func:`checked_track` validates them here, once, so every format fails the same
way: an :class:`~gcs.errors.InputError` naming the file, the line or record, and the problem.

Time zero of a log (``.tlog``, ``.bin``, ``.ulg``) is departure: the first position sample at or
after the vehicle armed, when the log records arming, otherwise the first position sample. Samples
before arming (sitting on the pad) are left out. CSV times are taken as written.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import logging
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from gcs.core.trajectory import ALT_RANGE_M, Trajectory
from gcs.errors import InputError

T = TypeVar("T")
#: ``check(data, path)``: raises :class:`TruncatedTail` where a log ends inside a message.
FramingCheck = Callable[[bytes, Path], object]

#: Reader modules by format name; each has ``read(path, *, system_id) -> Samples``.
FORMATS = {
    "csv": "gcs.record.csvtrack",
    "tlog": "gcs.record.tlog",
    "bin": "gcs.record.dataflash",
    "ulg": "gcs.record.ulog",
}
EXTENSIONS = {".csv": "csv", ".txt": "csv", ".tlog": "tlog", ".bin": "bin", ".ulg": "ulg"}

ULOG_MAGIC = b"ULog\x01\x12\x35"
DATAFLASH_MAGIC = b"\xa3\x95\x80"  # a log starts with the FMT message that defines FMT
MAVLINK_STX = (0xFE, 0xFD)  # MAVLink 1, MAVLink 2 start bytes


class Samples:
    """Position samples as read from a file, before validation.

    Parameters
    ----------
    t_s, lat_deg, lon_deg, alt_m : array_like, shape (N,)
        Time (s), latitude and longitude (degrees), altitude AMSL (m).
    where : callable
        ``where(i)`` names sample ``i``'s place in the file, e.g. ``"line 12"``.
    system_id : int, optional
        The vehicle's MAVLink system id, when the file states it.
    """

    def __init__(self, t_s: npt.ArrayLike, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike,
                 alt_m: npt.ArrayLike, where: Callable[[int], str], *,
                 system_id: int | None = None):
        self.t_s = np.asarray(t_s, dtype=float)
        self.lat_deg = np.asarray(lat_deg, dtype=float)
        self.lon_deg = np.asarray(lon_deg, dtype=float)
        self.alt_m = np.asarray(alt_m, dtype=float)
        self.where = where
        self.system_id = system_id


@dataclass(frozen=True)
class Recording:
    """A recorded flight as read: the track and the vehicle's system id, when the file says."""

    track: Trajectory
    system_id: int | None = None


def where_from(labels: Sequence[str]) -> Callable[[int], str]:
    """A ``where`` function over a list of labels."""
    return lambda i: labels[i]


def sniff(head: bytes) -> str | None:
    """The format the first bytes of a file show, or None when they show none."""
    if head.startswith(ULOG_MAGIC):
        return "ulg"
    if head.startswith(DATAFLASH_MAGIC):
        return "bin"
    if len(head) > 8 and head[8] in MAVLINK_STX:
        # an 8-byte big-endian microsecond timestamp, then a MAVLink frame
        return "tlog"
    text = head[:200].lstrip(b"\xef\xbb\xbf").lstrip()
    if text.startswith((b"t_s", b"#")) or b"lat_deg" in text:
        return "csv"
    return None


def read_track(
    path: str | os.PathLike,
    *,
    system_id: int | None = None,
    name: str | None = None,
    strict: bool = False,
) -> Trajectory:
    """Read one vehicle's recorded flight from a CSV, ``.tlog``, ``.bin`` or ``.ulg`` file.

    The track of :func:`read_recording`; see there.
    """
    return read_recording(path, system_id=system_id, name=name, strict=strict).track


def read_recording(
    path: str | os.PathLike,
    *,
    system_id: int | None = None,
    name: str | None = None,
    strict: bool = False,
) -> Recording:
    """Read one vehicle's recorded flight, with its system id when the file states it.

    Parameters
    ----------
    path : str or PathLike
        The file. Its format is taken from its content, else its extension.
    system_id : int, optional
        MAVLink system id of the vehicle to take from a log that holds several (required then);
        for a single-vehicle log it must match the log's id when the log states one.
    name : str, optional
        Vehicle name; default the file stem.
    strict : bool
        A binary log (.tlog, .bin, .ulg) that ends inside a message — every log cut by
        power-off or a crash — is by default read up to the cut, with a one-line warning naming
        the file and the byte (as pymavlink and pyulog read such logs); ``strict`` refuses it.
        Damage anywhere before the end is an error either way.

    Returns
    -------
    Recording
        ``track``: origin at the first sample, times in s (see the module docstring for time
        zero); ``system_id``: from the log (a tlog's sender, ``SYSID_THISMAV``, ``MAV_SYS_ID``).

    Raises
    ------
    InputError
        Unreadable, empty or corrupt file (or cut, when ``strict``), unknown format, fewer than
        two position samples, a non-finite or out-of-range value, or time that goes backwards
        or repeats.
    """
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(512)
    except OSError as e:
        raise InputError(f"cannot read the file ({e.strerror})", path=p) from None
    if not head:
        raise InputError("the file is empty", path=p)
    fmt = sniff(head) or EXTENSIONS.get(p.suffix.lower())
    if fmt is None:
        raise InputError(
            "unknown format: expected a track CSV (t_s,lat_deg,lon_deg,alt_m), a MAVLink .tlog, "
            "an ArduPilot DataFlash .bin or a PX4 .ulg",
            path=p,
        )
    reader = importlib.import_module(FORMATS[fmt])
    samples = reader.read(p, system_id=system_id, strict=strict)
    track = checked_track(p, samples, name=name if name is not None else p.stem)
    return Recording(track, samples.system_id)


def _range_hint(column: str, value: float) -> str:
    if column in ("lat_deg", "lon_deg") and abs(value / 1e7) <= 180:
        return " (degrees x 1e7? give decimal degrees)"
    if column == "alt_m" and ALT_RANGE_M[0] <= value / 1000 <= ALT_RANGE_M[1]:
        return " (millimetres? give metres AMSL)"
    if column == "alt_m":
        return " (give metres AMSL)"
    return ""


def checked_track(path: Path, s: Samples, *, name: str) -> Trajectory:
    """Validate samples and build the trajectory; errors name the sample's place in ``path``."""
    if s.t_s.size == 0:
        raise InputError("no position samples", path=path)
    for column, values, lo, hi in (
        ("t_s", s.t_s, -np.inf, np.inf),
        ("lat_deg", s.lat_deg, -90.0, 90.0),
        ("lon_deg", s.lon_deg, -180.0, 180.0),
        ("alt_m", s.alt_m, *ALT_RANGE_M),
    ):
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"{column} is not a finite number ({values[i]!r})",
                             path=path, where=s.where(i))
        out = (values < lo) | (values > hi)
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise InputError(
                f"{column} = {values[i]:g} is outside [{lo:g}, {hi:g}]"
                + _range_hint(column, float(values[i])),
                path=path, where=s.where(i),
            )
    if s.t_s.size == 1:
        raise InputError(f"only one position sample ({s.where(0)}): a flight needs at least two",
                         path=path)
    dt = np.diff(s.t_s)
    if (dt <= 0).any():
        i = int(np.flatnonzero(dt <= 0)[0]) + 1
        how = "repeats" if dt[i - 1] == 0 else "goes backwards"
        raise InputError(
            f"time {how}: {s.t_s[i]:.6g} s after {s.t_s[i - 1]:.6g} s at {s.where(i - 1)}",
            path=path, where=s.where(i),
        )
    return Trajectory.from_geodetic(s.t_s, s.lat_deg, s.lon_deg, s.alt_m, name=name)


def pick_system(
    path: Path, present: Sequence[int], system_id: int | None, *, what: str = "position"
) -> int:
    """Choose the vehicle of a multi-vehicle log; errors list the ids present."""
    ids = sorted(set(present))
    if not ids:
        raise InputError(f"no {what} messages", path=path)
    listed = ", ".join(str(i) for i in ids)
    if system_id is None:
        if len(ids) > 1:
            raise InputError(
                f"the log holds {len(ids)} vehicles (system ids {listed}): choose one with "
                "system_id / --system-id",
                path=path,
            )
        return ids[0]
    if system_id not in ids:
        raise InputError(
            f"no {what} messages from system id {system_id} (system ids present: {listed})",
            path=path,
        )
    return system_id


class TruncatedTail(Exception):
    """Internal: a binary log ends inside the message starting at byte ``offset``."""

    def __init__(self, offset: int, problem: str, where: str):
        super().__init__(problem)
        self.offset = offset
        self.problem = problem
        self.where = where


@contextlib.contextmanager
def parse_copy(path: Path, data: bytes, whole: bytes) -> Iterator[str]:
    """The file name a parser should open: ``path`` itself, or a temporary copy of ``whole``."""
    if whole is data:
        yield str(path)
        return
    with tempfile.NamedTemporaryFile(suffix=path.suffix) as f:
        f.write(whole)
        f.flush()
        yield f.name


def refuse_or_warn(cut: TruncatedTail, path: Path, *, strict: bool) -> int:
    """Raise the cut as an :class:`InputError` (``strict``), or log it and return where whole
    data ends."""
    if strict:
        raise InputError(
            cut.problem + " (without --strict the whole messages before the cut are read)",
            path=path, where=cut.where,
        ) from None
    logging.getLogger("gcs.record").warning(
        "%s: %s: %s; reading the %d bytes before it", path, cut.where,
        cut.problem, cut.offset,
    )
    return cut.offset


def whole_messages(data: bytes, path: Path, check: FramingCheck, *, strict: bool) -> bytes:
    """``data`` cut to its whole messages, as ``check(data, path)`` frames them.

    ``check`` raises :class:`TruncatedTail` where the file ends inside a message; the cut is
    logged and the whole messages kept, or, when ``strict``, it is an error.
    """
    try:
        check(data, path)
        return data
    except TruncatedTail as cut:
        return data[: refuse_or_warn(cut, path, strict=strict)]


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Swallow what a third-party log parser prints to stdout/stderr (it is not our UI)."""
    noise = io.StringIO()
    with contextlib.redirect_stdout(noise), contextlib.redirect_stderr(noise):
        yield


def open_log(path: Path, check: FramingCheck, parser: Callable[[str], T], *, strict: bool,
             what: str) -> T:
    """Parse a binary log after checking its framing; ``parser(file_name)`` builds the reader.

    ``check(data, path)`` verifies the framing (see :func:`whole_messages`); the parser sees the
    whole messages only, quietly, and any exception it raises becomes one :class:`InputError`
    ``not a readable <what>``.
    """
    data = Path(path).read_bytes()
    if not data:
        raise InputError("the file is empty", path=path)
    whole = whole_messages(data, path, check, strict=strict)
    try:
        with quiet(), parse_copy(path, data, whole) as src:
            return parser(src)
    except Exception as e:  # parsers raise bare Exceptions, struct and index errors
        raise InputError(f"not a readable {what} ({e})", path=path) from None

