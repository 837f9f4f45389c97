"""Upload every planned vehicle's mission, read it back, and compare item by item.

For each (link, planned track) pair: encode the mission for that vehicle's autopilot
(``gcs.export.mission_items``), upload it with MAVSDK MissionRaw, download it again and compare
every field that the autopilot keeps, exactly as it keeps it: what each item is expected to read
back as is computed before upload (:meth:`gcs.autopilot.Autopilot.quantise`: ArduPilot keeps
whole centimetres of altitude, truncated, PX4 float32), and the read-back must match it to the
bit (ArduPilot overwrites seq 0 with home, so the comparison starts where the autopilot says;
a frame and its ``_INT`` twin count as equal, PX4 answers with the latter).
Uploads run concurrently, bounded by a semaphore. Any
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

import numpy as np

from gcs.autopilot import MAV_FRAME, PX4, Autopilot
from gcs.errors import GcsError, UploadError
from gcs.export.mission import MissionItem
from gcs.link import VehicleLink, mission_item_from
from gcs.link.retry import each

log = logging.getLogger(__name__)

_FIELDS = ("frame", "command", "autocontinue", "x", "y", "mission_type",
           "param1", "param2", "param3", "param4", "z")

#: MAV_FRAME_*_INT frames mean the same as their float twins (PX4 answers with the INT ones).
_FRAME_TWINS = {
    MAV_FRAME.GLOBAL_INT: MAV_FRAME.GLOBAL,
    MAV_FRAME.GLOBAL_RELATIVE_ALT_INT: MAV_FRAME.GLOBAL_RELATIVE_ALT,
    MAV_FRAME.GLOBAL_TERRAIN_ALT_INT: MAV_FRAME.GLOBAL_TERRAIN_ALT,
}


def _same(field: str, a, b) -> bool:
    if field == "frame":
        return _FRAME_TWINS.get(int(a), int(a)) == _FRAME_TWINS.get(int(b), int(b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


def _f32(v):
    return float(np.float32(v)) if isinstance(v, float) else v


def compare_missions(sent: Sequence[MissionItem], got: Sequence[MissionItem], *,
                     vehicle: str, from_seq: int = 0, autopilot: Autopilot | None = None) -> None:
    """Raise :class:`UploadError` naming the first difference between two missions.

    Each field read back must be *exactly* what the autopilot keeps of what was sent
    (:meth:`~gcs.autopilot.Autopilot.quantise` of :meth:`~gcs.autopilot.Autopilot.to_wire`:
    ArduPilot's whole centimetres of altitude, its zeroed params; PX4's float32), or exactly
    what was sent at float32 (an autopilot or simulator that keeps everything); anything else
    is a difference.

    Parameters
    ----------
    sent, got : sequences of MissionItem
        What was uploaded (before :meth:`to_wire`) and what the vehicle returned.
    vehicle : str
        Name for the message.
    from_seq : int
        Items before this seq are not compared (ArduPilot keeps home at seq 0).
    autopilot : Autopilot, optional
        How it stores items; its ``readback_ignores(command)`` fields are not compared.
    """
    ap = autopilot or PX4
    if len(sent) != len(got):
        raise UploadError(vehicle, f"read-back has {len(got)} mission items, sent {len(sent)}")
    for a, b in zip(sent, got, strict=True):
        if a.seq < from_seq:
            continue
        if a.seq != b.seq:
            raise UploadError(vehicle, f"read-back item order differs at seq {a.seq} ({b.seq})")
        wire = ap.to_wire(a)
        kept = ap.quantise(wire)
        skip = ap.readback_ignores(a.command)
        for f in _FIELDS:
            if f in skip:
                continue
            v = getattr(b, f)
            if not (_same(f, getattr(kept, f), v) or _same(f, _f32(getattr(wire, f)), _f32(v))):
                raise UploadError(vehicle, f"read-back differs at seq {a.seq}: {f} "
                                           f"{v!r} != sent {getattr(a, f)!r} (kept as "
                                           f"{getattr(kept, f)!r})")


def to_link_items(mission, autopilot: Autopilot | None = None) -> list[MissionItem]:
    """``gcs.export`` Mission items as link items (plain data; ``autopilot`` is not needed:
    the link sends :meth:`~gcs.autopilot.Autopilot.to_wire` of them)."""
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
            await link.mission.upload(items)
            got = await link.mission.download()
    except TimeoutError:
        raise UploadError(link.name, f"upload + read-back not done within {timeout_s:g} s") \
            from None
    except UploadError:
        raise
    except GcsError as e:
        raise UploadError(link.name, f"upload failed: {e.problem}") from e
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
    items_of = {id(link): items for link, items in zip(links, missions, strict=True)}
    done = 0

    async def one(link):
        nonlocal done
        items = items_of[id(link)]
        progress(f"uploading: {link.name} ({len(items)} items)")
        try:
            result = await upload_one(link, items, timeout_s=timeout_s)
        except UploadError as e:
            progress(f"uploading: {link.name} FAILED: {e.problem}")
            raise
        done += 1
        progress(f"uploading: {link.name} verified ({done}/{len(links)} ready)")
        return result

    return await each(links, one, limit=concurrency, error=UploadError, what="uploads")
