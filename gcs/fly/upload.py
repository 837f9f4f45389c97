"""Upload every planned vehicle's mission, read it back, and compare item by item.

For each (link, planned track) pair: encode the mission for that vehicle's autopilot
(``gcs.export.mission_items``), upload it with MAVSDK MissionRaw, download it again and compare
every field that the autopilot keeps (ArduPilot overwrites seq 0 with home, so the comparison
starts where the autopilot adapter says; a frame and its ``_INT`` twin count as equal, PX4
answers with the latter). Uploads run concurrently, bounded by a semaphore. Any
rejection, timeout, lost link or mismatch is an :class:`~gcs.errors.UploadError` naming the
vehicle; all vehicles are tried, and the call fails if any one is not ready — no vehicle starts
unless every vehicle is.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gcs.errors import GcsError, UploadError
from gcs.export.mission import MissionItem
from gcs.fly.link import VehicleLink, mission_item_from

log = logging.getLogger(__name__)

_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")
_EXACT_FIELDS = ("frame", "command", "autocontinue", "x", "y", "mission_type")


#: MAV_FRAME_*_INT frames mean the same as their float twins (PX4 answers with the INT ones).
_FRAME_TWINS = {5: 0, 6: 3, 11: 10}


def _frame(f: int) -> int:
    return _FRAME_TWINS.get(int(f), int(f))


def _float32_equal(a: float, b: float) -> bool:
    # Parameters travel as float32: compare at that precision (NaN matches NaN).
    if math.isnan(a) and math.isnan(b):
        return True
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b)) + 1e-5


def compare_missions(sent: Sequence[MissionItem], got: Sequence[MissionItem], *,
                     vehicle: str, from_seq: int = 0, autopilot=None) -> None:
    """Raise :class:`UploadError` naming the first difference between two missions.

    Parameters
    ----------
    sent, got : sequences of MissionItem
        What was uploaded and what the vehicle returned.
    vehicle : str
        Name for the message.
    from_seq : int
        Items before this seq are not compared (ArduPilot keeps home at seq 0).
    autopilot : Autopilot, optional
        Its ``readback_ignores(command)`` fields are not compared, and ``z`` only to its
        ``z_resolution_m``.
    """
    z_tol = getattr(autopilot, "z_resolution_m", 0.0)
    if len(sent) != len(got):
        raise UploadError(vehicle, f"read-back has {len(got)} mission items, sent {len(sent)}")
    for a, b in zip(sent, got, strict=True):
        if a.seq < from_seq:
            continue
        if a.seq != b.seq:
            raise UploadError(vehicle, f"read-back item order differs at seq {a.seq} ({b.seq})")
        skip = autopilot.readback_ignores(a.command) if autopilot is not None else frozenset()
        if "frame" not in skip and _frame(a.frame) != _frame(b.frame):
            raise UploadError(vehicle, f"read-back differs at seq {a.seq}: frame {b.frame} "
                                       f"!= sent {a.frame}")
        for f in _EXACT_FIELDS:
            if f != "frame" and f not in skip and int(getattr(a, f)) != int(getattr(b, f)):
                raise UploadError(vehicle, f"read-back differs at seq {a.seq}: {f} "
                                           f"{getattr(b, f)} != sent {getattr(a, f)}")
        for f in _FLOAT_FIELDS:
            if f in skip:
                continue
            va, vb = float(getattr(a, f)), float(getattr(b, f))
            if f == "z" and z_tol and abs(va - vb) <= z_tol / 2 + 1e-6:
                continue
            if not _float32_equal(va, vb):
                raise UploadError(vehicle, f"read-back differs at seq {a.seq}: {f} "
                                           f"{getattr(b, f)!r} != sent {getattr(a, f)!r}")


def to_link_items(mission) -> list[MissionItem]:
    """``gcs.export`` Mission items as link items (same fields, plain data)."""
    return [mission_item_from(it) for it in mission.items]


@dataclass
class UploadResult:
    """One vehicle's verified upload."""

    vehicle: str
    items: int
    duration_s: float


async def upload_one(link: VehicleLink, items: list[MissionItem], *,
                     timeout_s: float = 60.0) -> UploadResult:
    """Upload, read back and compare one vehicle's mission (``timeout_s`` for all of it)."""
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    try:
        async with asyncio.timeout(timeout_s):
            await link.upload_mission(items)
            got = await link.download_mission()
    except TimeoutError:
        raise UploadError(link.name, f"upload + read-back not done within {timeout_s:g} s") \
            from None
    except UploadError:
        raise
    except GcsError as e:
        raise UploadError(link.name, f"upload failed: {getattr(e, 'problem', e)}") from e
    compare_missions(items, got, vehicle=link.name, from_seq=link.autopilot.compare_from_seq,
                     autopilot=link.autopilot)
    return UploadResult(link.name, len(items), loop.time() - t0)


async def upload_all(
    links: Sequence[VehicleLink],
    missions: Sequence[list[MissionItem]],
    *,
    concurrency: int = 4,
    timeout_s: float = 60.0,
    progress: Callable[[str], None] | None = None,
) -> list[UploadResult]:
    """Upload and verify every vehicle's mission; fail if any vehicle is not ready.

    Parameters
    ----------
    links : sequence of VehicleLink
    missions : sequence of lists of MissionItem, same order as ``links``
    concurrency : int
        Uploads in flight at once.
    timeout_s : float
        Deadline per vehicle (upload + read-back), wall seconds.
    progress : callable, optional
        ``progress(text)`` after each vehicle.

    Raises
    ------
    UploadError
        Naming every vehicle that failed (the first failure's reason in the message).
    """
    progress = progress or (lambda text: None)
    sem = asyncio.Semaphore(max(1, concurrency))
    results: dict[str, UploadResult] = {}
    errors: dict[str, UploadError] = {}

    async def one(link, items):
        async with sem:
            progress(f"uploading: {link.name} ({len(items)} items)")
            try:
                results[link.name] = await upload_one(link, items, timeout_s=timeout_s)
            except UploadError as e:
                errors[link.name] = e
                progress(f"uploading: {link.name} FAILED: {e.problem}")
                return
            progress(f"uploading: {link.name} verified ({len(results)}/{len(links)} ready)")

    async with asyncio.TaskGroup() as tg:
        for link, items in zip(links, missions, strict=True):
            tg.create_task(one(link, items))
    if errors:
        names = sorted(errors)
        first = errors[names[0]]
        if len(names) == 1:
            raise first
        raise UploadError(", ".join(names), f"{len(names)} uploads failed; first: "
                                            f"{first.vehicle}: {first.problem}")
    return [results[link.name] for link in links]
