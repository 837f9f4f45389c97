"""Reading a plan folder: the one place ``report.json`` is parsed.

:func:`load_plan_dir` turns a folder :func:`gcs.export.bundle.write_plan_dir` wrote into a
:class:`~gcs.export.bundle.PlanBundle` of typed values: the separation and margins
(:class:`~gcs.core.limits.Separation`, :class:`~gcs.core.limits.Margins`), the timing
tolerance, the takeoff height and end the missions were written with, and per vehicle its
planned track, priority, missions, waypoint times and vehicle profile. Nothing downstream reads
``report.json`` or falls back to a default: a key that is missing or malformed is one
:class:`~gcs.errors.InputError` naming the file and the key, e.g.
``plan/report.json: parameters.margin_h_m: missing (written by an older gcs? re-run gcs plan)``.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from gcs.autopilot import MAV_CMD
from gcs.core.limits import Margins, Separation
from gcs.core.profile import VehicleProfile
from gcs.core.trackcsv import HEADER
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.errors import InputError, TrajectoryError
from gcs.export.bundle import END_MODES, PAPER_PLANNER, PlanBundle, PlannedVehicle
from gcs.export.formats import items_from_plan_json, items_from_wpl
from gcs.export.mission import Mission, MissionItem

__all__ = ["load_plan_dir"]

#: What a missing key's error adds: plans written before the key existed lack it.
_OLDER = "missing (written by an older gcs? re-run gcs plan)"

_MISSION_FILES: dict[str, tuple[str, Callable[[str], list[MissionItem]]]] = {
    "px4": (".plan", items_from_plan_json), "ardupilot": (".waypoints", items_from_wpl)}


class _Key:
    """One value of ``report.json`` and its key path (``parameters.margin_h_m``); every read
    that fails raises one :class:`InputError` naming the file and that path."""

    def __init__(self, value: Any, where: str, path: Path):
        self.value, self.where, self.path = value, where, path

    def fail(self, problem: str) -> InputError:
        return InputError(problem, path=self.path, where=self.where or None)

    def __getitem__(self, key: str | int) -> _Key:
        where = f"{self.where}[{key}]" if isinstance(key, int) else (
            f"{self.where}.{key}" if self.where else key)
        if isinstance(key, int):
            return _Key(self.value[key], where, self.path)
        if not isinstance(self.value, dict):
            raise self.fail("must be a JSON object")
        if key not in self.value:
            raise _Key(None, where, self.path).fail(_OLDER)
        return _Key(self.value[key], where, self.path)

    def has(self, key: str) -> bool:
        return isinstance(self.value, dict) and key in self.value

    def obj(self) -> dict:
        if not isinstance(self.value, dict):
            raise self.fail("must be a JSON object")
        return self.value

    def items(self) -> list[_Key]:
        if not isinstance(self.value, list):
            raise self.fail("must be a JSON list")
        return [self[k] for k in range(len(self.value))]

    def text(self) -> str:
        if not isinstance(self.value, str):
            raise self.fail(f"must be a string, got {self.value!r}")
        return self.value

    def integer(self) -> int:
        if isinstance(self.value, bool) or not isinstance(self.value, int):
            raise self.fail(f"must be an integer, got {self.value!r}")
        return self.value

    def number(self, *, least: float = -math.inf, above: float | None = None) -> float:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(f"must be a number, got {v!r}")
        if above is not None and not v > above:
            raise self.fail(f"must be > {above:g}, got {v!r}")
        if not v >= least:
            raise self.fail(f"must be >= {least:g}, got {v!r}")
        return float(v)


def _origin(rep: _Key) -> GeodeticOrigin:
    org = rep["origin"]
    try:
        return GeodeticOrigin(org["lat_deg"].number(), org["lon_deg"].number(),
                              org["alt_m"].number())
    except TrajectoryError as e:
        raise org.fail(e.problem) from None


def _profile(entry: _Key) -> VehicleProfile:
    """The vehicle profile of one ``vehicle_timing`` entry: every field present and valid."""
    prof = entry["profile"]
    prof.obj()
    values: dict[str, Any] = {}
    for f in dataclasses.fields(VehicleProfile):
        key = prof[f.name]
        values[f.name] = key.text() if f.type in ("str", str) else key.number()
    try:
        return VehicleProfile(**values)
    except ValueError as e:
        raise prof.fail(str(e)) from None


def _read_csv(path: Path, name: str, origin: GeodeticOrigin) -> Trajectory:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("planned trajectory file is missing", path=path) from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read it: {e}", path=path) from None
    lines = text.splitlines()
    if not lines or tuple(c.strip() for c in lines[0].split(",")) != HEADER:
        raise InputError(f"header must be {','.join(HEADER)}", path=path, where="line 1")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.split(",")
        try:
            if len(parts) != 4:
                raise ValueError
            rows.append([float(p) for p in parts])
        except ValueError:
            raise InputError(f"expected 4 numbers, got {line!r}", path=path,
                             where=f"line {n}") from None
    if not rows:
        raise InputError("no trajectory points", path=path)
    a = np.array(rows)
    try:
        return Trajectory.from_geodetic(a[:, 0], a[:, 1], a[:, 2], a[:, 3], name=name,
                                        origin=origin)
    except TrajectoryError as e:
        raise InputError(e.problem, path=path) from None


def _read_mission(path: Path, parse: Callable[[str], list[MissionItem]]) -> Mission:
    try:
        items = parse(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("mission file is missing (the report lists it)", path=path) from None
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise InputError(f"cannot read it as a mission: {e}", path=path) from None
    takeoff = [it.seq for it in items if it.command == MAV_CMD.NAV_TAKEOFF]
    if not takeoff:
        raise InputError("the mission has no takeoff item", path=path)
    return Mission(items, takeoff[0], takeoff[0] + 1)


def _vehicle(folder: Path, entry: _Key, origin: GeodeticOrigin,
             timing: _Key | None) -> PlannedVehicle:
    """One ``vehicles[k]`` entry with its files (and its profile from ``timing``)."""
    name = entry["name"].text()
    if not name or "/" in name or name.startswith("."):
        raise entry["name"].fail(f"{name!r} is not a plain file name")
    priority = entry["priority"].integer()
    times = entry["mission"]["waypoint_t_s"]
    wp_t = tuple(t.number() for t in times.items())
    if any(b < a for a, b in itertools.pairwise(wp_t)):
        raise times.fail("times go backwards")
    track = _read_csv(folder / f"{name}.trajectory.csv", name, origin)
    missions = {}
    for autopilot, (suffix, parse) in _MISSION_FILES.items():
        path = folder / f"{name}{suffix}"
        m = _read_mission(path, parse)
        n_wp = sum(it.command == MAV_CMD.NAV_WAYPOINT for it in m.items[m.start_seq:])
        if n_wp != len(wp_t):
            raise times.fail(f"{len(wp_t)} times for the {n_wp} waypoints of {path.name}")
        missions[autopilot] = m
    profile = None if timing is None else _profile(timing[name])
    return PlannedVehicle(name, track, priority, missions, wp_t, profile)


def load_plan_dir(path: str | os.PathLike) -> PlanBundle:
    """Load a plan folder written by :func:`~gcs.export.bundle.write_plan_dir` (``gcs plan``).

    Returns
    -------
    PlanBundle
        ``vehicles`` in report order, all tracks in the report's origin frame; every vehicle
        has its missions and their waypoint times, and its profile unless the plan was made
        by the paper planner (which times no vehicle with one).

    Raises
    ------
    InputError
        One line naming the file (and in ``report.json`` the key): a missing folder, report,
        trajectory or mission, or one that does not parse; a key of ``report.json`` that is
        missing or malformed.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise InputError("plan folder does not exist", path=folder)
    rp = folder / "report.json"
    try:
        doc = json.loads(rp.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("report.json is missing: not a plan folder (make one with gcs plan)",
                         path=rp) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"cannot read it as JSON: {e}", path=rp) from None
    rep = _Key(doc, "", rp)
    rep.obj()
    params = rep["parameters"]
    separation = Separation(params["separation_h_m"].number(above=0),
                            params["separation_v_m"].number(above=0))
    margins = Margins(params["margin_h_m"].number(least=0),
                      params["margin_v_m"].number(least=0))
    timing_tolerance_s = params["timing_tolerance_s"].number(least=0)
    takeoff_alt_m = params["takeoff_alt_m"].number(least=0)
    end = params["end"].text()
    if end not in END_MODES:
        raise params["end"].fail(f"must be one of {', '.join(END_MODES)}, got {end!r}")
    timing = None if params["planner"].text() == PAPER_PLANNER else rep["vehicle_timing"]
    origin = _origin(rep)
    entries = rep["vehicles"].items()
    if not entries:
        raise rep["vehicles"].fail("is empty")
    vehicles = [_vehicle(folder, ent, origin, timing) for ent in entries]
    if len({pv.name for pv in vehicles}) != len(vehicles):
        raise rep["vehicles"].fail("vehicle names repeat")
    return PlanBundle(vehicles, origin, separation, margins, timing_tolerance_s,
                      takeoff_alt_m, end)
