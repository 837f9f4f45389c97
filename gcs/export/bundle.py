"""The plan folder: written by ``gcs plan``, read by ``gcs fly`` and ``gcs sim``.

Per vehicle ``NAME.trajectory.csv`` (planned track, ``t_s`` on the shared clock), ``NAME.plan``
(QGroundControl), ``NAME.waypoints`` (QGC WPL 110); and ``report.json`` (its ``"vehicles"`` give
the order, ``"parameters"`` the separations) and ``report.png``. Every file is written atomically.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs.autopilot import MAV_CMD
from gcs.core.atomic import write_atomic
from gcs.core.limits import TAKEOFF_ALT_M
from gcs.core.stages import counted, stage
from gcs.core.trackcsv import HEADER, track_csv_text
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.deconflict.planner import PlanResult
from gcs.errors import InputError, TrajectoryError
from gcs.export.formats import items_from_plan_json, items_from_wpl, plan_json, wpl_text
from gcs.export.mission import Mission, MissionItem, mission_items
from gcs.export.report import report_dict, report_png


@dataclass(frozen=True)
class PlannedVehicle:
    """One vehicle of a plan folder: name, planned track (shared origin), priority rank, and
    the missions its files hold.

    ``missions`` maps an autopilot name (``"px4"``: ``NAME.plan``, ``"ardupilot"``:
    ``NAME.waypoints``) to the mission those files hold, so ``gcs fly`` uploads exactly what
    ``gcs plan`` wrote and QGroundControl shows; ``waypoint_t_s`` is the planned arrival time of
    each of its ``NAV_WAYPOINT`` items after the takeoff, s on the plan clock. Both are empty for
    a folder written before they were recorded.
    """

    name: str
    track: Trajectory
    priority: int
    missions: dict[str, Mission] = field(default_factory=dict)
    waypoint_t_s: tuple[float, ...] = ()


@dataclass(frozen=True)
class PlanBundle:
    """A loaded plan folder (see :func:`load_plan_dir`)."""

    path: Path
    vehicles: list[PlannedVehicle]
    separation_h_m: float
    separation_v_m: float
    origin: GeodeticOrigin
    report: dict


@dataclass(frozen=True)
class PlanWritten:
    """What :func:`write_plan_dir` wrote.

    Attributes
    ----------
    out_dir : Path
    files : tuple of Path
        Every file written, ``report.json`` last.
    warnings : tuple of str
        The report's warnings: the caller's (inputs) then the missions' (legs flown late).
    conflict_free : bool
        The exact check's verdict on the written plan.
    """

    out_dir: Path
    files: tuple[Path, ...]
    warnings: tuple[str, ...]
    conflict_free: bool

    @property
    def report(self) -> Path:
        """``report.json``."""
        return self.files[-1]

    @property
    def verdict(self) -> str:
        return "conflict-free" if self.conflict_free else "conflicts remain"


def write_plan_dir(out_dir: str | os.PathLike, result: PlanResult, *,
                   inputs: Sequence[dict] = (), parameters: dict | None = None,
                   takeoff_alt_m: float = TAKEOFF_ALT_M, end: str = "land",
                   warnings: Sequence[str] = ()) -> PlanWritten:
    """Write the plan folder for ``result``.

    Parameters
    ----------
    out_dir : path
        Created if needed.
    result : PlanResult
    inputs : sequence of dict
        Per vehicle, where its track came from (recorded into report.json).
    parameters : dict, optional
        Extra run parameters for report.json (tolerance, revise, ...).
    takeoff_alt_m : float
        Lowest takeoff altitude above home written into the missions, metres.
    end : str
        ``"land"`` or ``"rtl"``.
    warnings : sequence of str
        What the caller found about the inputs (e.g. a flight that starts in the air); goes into
        report.json's ``"warnings"`` ahead of the missions' own.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params = {**(parameters or {}), "takeoff_alt_m": float(takeoff_alt_m), "end": end}

    def per_vehicle(v: float | list[float] | None, n: int) -> float | None:
        return v[n] if isinstance(v, list) else v

    written: list[Path] = []
    missions = []
    mission_warnings: list[str] = []
    for n, tr in counted("export", enumerate(result.tracks), total=len(result.tracks)):
        vmax_h = per_vehicle(result.parameters.get("max_speed_h_m_s"), n)
        vmax_v = per_vehicle(result.parameters.get("max_speed_v_m_s"), n)
        # a retimed plan's missions encode its waypoints (the track is the flight as flown)
        mtr = result.mission_track(n)
        timing = result.retimed[n] if result.retimed else None
        px4 = mission_items(mtr, autopilot="px4", takeoff_alt_m=takeoff_alt_m, end=end,
                            max_speed_h_m_s=vmax_h, max_speed_v_m_s=vmax_v, timing=timing)
        apm = mission_items(mtr, autopilot="ardupilot", takeoff_alt_m=takeoff_alt_m, end=end,
                            max_speed_h_m_s=vmax_h, max_speed_v_m_s=vmax_v, timing=timing)
        lat, lon, alt = tr.geodetic()
        home = (float(lat[0]), float(lon[0]), float(alt[0]))
        written.append(write_atomic(out / f"{tr.name}.trajectory.csv", track_csv_text(tr)))
        written.append(write_atomic(out / f"{tr.name}.plan", plan_json(px4, home)))
        written.append(write_atomic(out / f"{tr.name}.waypoints", wpl_text(apm)))
        mission_warnings.extend(px4.warnings)
        missions.append({
            "items_px4": len(px4.items), "items_ardupilot": len(apm.items),
            "takeoff_alt_m": round(px4.items[px4.takeoff_seq].z, 3),
            "start_seq_px4": px4.start_seq, "start_seq_ardupilot": apm.start_seq,
            "waypoints": len(px4.waypoint_points), "warnings": list(px4.warnings),
            "waypoint_t_s": [round(float(mtr.t_s[i]), 3) for i in px4.waypoint_points],
            "home": {"lat_deg": home[0], "lon_deg": home[1], "alt_m": home[2]},
        })
    all_warnings = (*warnings, *mission_warnings)
    with stage("report"):
        written.append(write_atomic(out / "report.png", report_png(result)))
        rep = report_dict(result, inputs=inputs, parameters=params, missions=missions,
                          warnings=all_warnings)
    written.append(write_atomic(out / "report.json", json.dumps(rep, indent=2) + "\n"))
    return PlanWritten(out, tuple(written), all_warnings, result.conflict_free)


# ---- reading ---------------------------------------------------------------------------------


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


def _need(d: Any, key: str, kind: type | tuple[type, ...], path: Path, where: str) -> Any:
    if not isinstance(d, dict) or key not in d or not isinstance(d[key], kind):
        raise InputError(f"{where}{key!r} is missing or not a {getattr(kind, '__name__', kind)}",
                         path=path)
    return d[key]


_MISSION_FILES = {"px4": (".plan", items_from_plan_json),
                  "ardupilot": (".waypoints", items_from_wpl)}


def _read_missions(folder: Path, name: str,
                   entry: Any) -> tuple[dict[str, Mission], tuple[float, ...]]:
    """The missions of vehicle ``name``'s files, when its report entry records their timing."""
    wp_t = entry.get("waypoint_t_s") if isinstance(entry, dict) else None
    if not isinstance(wp_t, list) or not all(isinstance(t, int | float) for t in wp_t):
        return {}, ()
    missions = {}
    for autopilot, (suffix, parse) in _MISSION_FILES.items():
        path = folder / f"{name}{suffix}"
        try:
            items = parse(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError("mission file is missing (the report lists it)", path=path) from None
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise InputError(f"cannot read it as a mission: {e}", path=path) from None
        missions[autopilot] = _mission_of(items, path)
    return missions, tuple(float(t) for t in wp_t)


def _mission_of(items: list[MissionItem], path: Path) -> Mission:
    takeoff = [it.seq for it in items if it.command == MAV_CMD.NAV_TAKEOFF]
    if not takeoff:
        raise InputError("the mission has no takeoff item", path=path)
    return Mission(items, takeoff[0], takeoff[0] + 1)


def load_plan_dir(path: str | os.PathLike) -> PlanBundle:
    """Load a plan folder written by :func:`write_plan_dir` (``gcs plan``).

    Returns
    -------
    PlanBundle
        ``vehicles`` in report order, all tracks in the report's origin frame.

    Raises
    ------
    InputError
        Naming the file: a missing folder, report or trajectory, or one that does not parse.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise InputError("plan folder does not exist", path=folder)
    rp = folder / "report.json"
    try:
        rep = json.loads(rp.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("report.json is missing: not a plan folder (make one with gcs plan)",
                         path=rp) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"cannot read it as JSON: {e}", path=rp) from None
    num = (int, float)
    params = _need(rep, "parameters", dict, rp, "")
    h = float(_need(params, "separation_h_m", num, rp, "parameters."))
    v = float(_need(params, "separation_v_m", num, rp, "parameters."))
    org = _need(rep, "origin", dict, rp, "")
    try:
        origin = GeodeticOrigin(float(_need(org, "lat_deg", num, rp, "origin.")),
                                float(_need(org, "lon_deg", num, rp, "origin.")),
                                float(_need(org, "alt_m", num, rp, "origin.")))
    except TrajectoryError as e:
        raise InputError(f"origin: {e.problem}", path=rp) from None
    entries = _need(rep, "vehicles", list, rp, "")
    if not entries:
        raise InputError("'vehicles' is empty", path=rp)
    vehicles = []
    for k, ent in enumerate(entries):
        name = _need(ent, "name", str, rp, f"vehicles[{k}].")
        if not name or "/" in name or name.startswith("."):
            raise InputError(f"vehicles[{k}].name {name!r} is not a plain file name", path=rp)
        prio = ent.get("priority", k)
        if not isinstance(prio, int):
            raise InputError(f"vehicles[{k}].priority must be an integer", path=rp)
        track = _read_csv(folder / f"{name}.trajectory.csv", name, origin)
        missions, wp_t = _read_missions(folder, name, ent.get("mission"))
        vehicles.append(PlannedVehicle(name, track, prio, missions, wp_t))
    if len({pv.name for pv in vehicles}) != len(vehicles):
        raise InputError("vehicle names repeat", path=rp)
    return PlanBundle(folder, vehicles, h, v, origin, rep)
