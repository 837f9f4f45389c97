"""Recorded flights given on the command line: ``PATH`` or ``NAME=PATH``, read and named.

Every command that reads recordings goes through :func:`read_flights`, so naming, checks and
warnings are the same everywhere. A vehicle is named, in this order, by ``NAME=`` when given,
else by its file stem; when stems repeat (PX4 names logs by their start time, so two vehicles'
logs of one flight are often both ``19_32_14.ulg``), by the system id each log states
(``v<id>``, as ``gcs record`` names vehicles) when those differ, else by the parent folder of each
repeated file when those differ, else it is an error asking for ``NAME=PATH``.

A recording that starts or ends in the air (:func:`gcs.core.airborne.airborne_ends`) is read,
with a warning naming it; :attr:`ReadFlight.airborne` says which ends.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from gcs.core.airborne import AirborneEnd, airborne_ends
from gcs.core.limits import TAKEOFF_ALT_M
from gcs.core.trajectory import Trajectory
from gcs.errors import InputError
from gcs.record import read_recording

_NAME_OK = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def is_plain_name(name: str) -> bool:
    """Whether ``name`` can name a vehicle's files: letters, digits, ``_ . -``, no leading dot."""
    return bool(_NAME_OK.match(name))


@dataclass(frozen=True)
class FlightSpec:
    """One recording to read: its file and, optionally, the vehicle's name."""

    path: Path
    name: str | None = None

    @classmethod
    def parse(cls, text: str | os.PathLike | FlightSpec) -> FlightSpec:
        """``PATH`` or ``NAME=PATH`` (a path that exists as written is taken as a path)."""
        if isinstance(text, FlightSpec):
            return text
        s = os.fspath(text)
        name, sep, rest = s.partition("=")
        if sep and not Path(s).exists() and is_plain_name(name):
            return cls(Path(rest), name)
        if sep and not Path(s).exists():
            raise InputError(f"{name!r} cannot name a vehicle (letters, digits, _ . -; "
                             "starting with a letter or digit)", path=rest)
        return cls(Path(s))


@dataclass(frozen=True)
class ReadFlight:
    """A recording read: where from, the track (named), what the user should know about it,
    and which of its ends are in the air."""

    path: Path
    track: Trajectory
    warnings: tuple[str, ...] = ()
    airborne: tuple[AirborneEnd, ...] = ()


def vehicle_names(specs: Sequence[FlightSpec],
                  system_ids: Sequence[int | None] | None = None) -> list[str]:
    """The vehicle name of every spec (see the module docstring); raises when two collide.

    ``system_ids`` (per spec, from the logs) name the files whose stems repeat: ``v<id>`` when
    those ids differ, else the parent folders when those differ.
    """
    ids = list(system_ids) if system_ids is not None else [None] * len(specs)
    names = [s.name or s.path.stem for s in specs]
    for stem in {n for n in names if names.count(n) > 1}:
        unnamed = [k for k, s in enumerate(specs) if s.name is None and names[k] == stem]
        group_ids = [ids[k] for k in unnamed]
        parents = [specs[k].path.resolve().parent.name for k in unnamed]
        if None not in group_ids and len(set(group_ids)) == len(group_ids):
            for k, sid in zip(unnamed, group_ids, strict=True):
                names[k] = f"v{sid}"
        elif len(set(parents)) == len(parents) and all(is_plain_name(p) for p in parents):
            for k, parent in zip(unnamed, parents, strict=True):
                names[k] = parent
    seen: dict[str, Path] = {}
    for spec, name in zip(specs, names, strict=True):
        if name in seen:
            raise InputError(f"two flights would both be vehicle {name!r} (also {seen[name]}): "
                             "name them with NAME=PATH", path=spec.path)
        seen[name] = spec.path
    return names


def read_flights(
    flights: Sequence[str | os.PathLike | FlightSpec],
    *,
    system_id: int | None = None,
    strict: bool = False,
    takeoff_alt_m: float = TAKEOFF_ALT_M,
) -> list[ReadFlight]:
    """Read every flight, all checked before any is used.

    Parameters
    ----------
    flights : sequence of path, ``"NAME=PATH"`` or FlightSpec
    system_id : int, optional
        MAVLink system id to take from logs that hold several vehicles.
    strict : bool
        Refuse logs cut inside their last message (default: read up to the cut, warn).
    takeoff_alt_m : float
        Takeoff height, m: a recording that starts or ends this high (or moving) is in the air
        there, and its :attr:`ReadFlight.warnings` say so.

    Raises
    ------
    InputError
        No flights, a file that cannot be read, or two flights with one name.
    """
    if not flights:
        raise InputError("no flights given")
    specs = [FlightSpec.parse(f) for f in flights]
    recs = [read_recording(s.path, system_id=system_id, name=s.name, strict=strict)
            for s in specs]
    names = vehicle_names(specs, [r.system_id for r in recs])
    out = []
    for spec, rec, name in zip(specs, recs, names, strict=True):
        track = rec.track if rec.track.name == name else rec.track.replace(name=name)
        ends = airborne_ends(track, takeoff_alt_m=takeoff_alt_m)
        out.append(ReadFlight(spec.path, track, tuple(e.describe(name) for e in ends), ends))
    return out
