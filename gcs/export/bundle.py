"""The plan folder: written by ``gcs plan`` (:func:`write_plan_dir`), read by ``gcs fly``
(:func:`gcs.export.load.load_plan_dir` into a :class:`PlanBundle`).

Per vehicle ``NAME.trajectory.csv`` (planned track, ``t_s`` on the shared clock), ``NAME.plan``
(QGroundControl), ``NAME.waypoints`` (QGC WPL 110); and ``report.json`` (its ``"vehicles"`` give
the order and each mission's waypoint times, ``"parameters"`` the separation, margins, timing
tolerance, takeoff height and end, ``"vehicle_timing"`` each vehicle's profile) and
``report.png``. Every file is written atomically.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from gcs.core.atomic import write_atomic
from gcs.core.limits import TAKEOFF_ALT_M, Margins, Separation
from gcs.core.profile import VehicleProfile
from gcs.core.stages import counted, stage
from gcs.core.trackcsv import track_csv_text
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.deconflict.result import PlanResult
from gcs.export.formats import plan_json, wpl_text
from gcs.export.mission import Mission, mission_items
from gcs.export.report import report_dict, report_png

#: How a mission may end (``parameters.end``).
END_MODES = ("land", "rtl")
#: ``parameters.planner`` of a plan by the paper's planner: no vehicle profiles, no margins of
#: its own (``margin_h_m`` ... record the bound ``gcs fly`` holds its vehicles to).
PAPER_PLANNER = "paper"


@dataclass(frozen=True)
class PlannedVehicle:
    """One vehicle of a plan: name, planned track (shared origin), priority rank, the missions
    its files hold and the profile it was timed with.

    ``missions`` maps an autopilot name (``"px4"``: ``NAME.plan``, ``"ardupilot"``:
    ``NAME.waypoints``) to the mission those files hold, so ``gcs fly`` uploads exactly what
    ``gcs plan`` wrote and QGroundControl shows; ``waypoint_t_s`` is the planned arrival time of
    each of its ``NAV_WAYPOINT`` items after the takeoff, s on the plan clock. A loaded folder
    always has both; a plan made in memory without them has its missions encoded from
    ``track`` when flown. ``profile`` is None when the plan was not timed with one (the paper
    planner).
    """

    name: str
    track: Trajectory
    priority: int
    missions: dict[str, Mission] = field(default_factory=dict)
    waypoint_t_s: tuple[float, ...] = ()
    profile: VehicleProfile | None = None


@dataclass(frozen=True)
class PlanBundle:
    """A plan as ``gcs fly`` flies it (:func:`gcs.export.load.load_plan_dir` reads one).

    Attributes
    ----------
    vehicles : list of PlannedVehicle
        In plan order: vehicle k of the plan flies on the k-th link.
    origin : GeodeticOrigin
        The frame of every track.
    separation : Separation
        The protected cylinder the plan keeps.
    margins : Margins
        Kept beyond it: how far off its plan a vehicle still flies it, metres.
    timing_tolerance_s : float
        The relative timing error the plan survives, s.
    takeoff_alt_m : float
        Lowest takeoff height above home the missions were written with, m.
    end : str
        How the missions end: ``"land"`` or ``"rtl"``.
    """

    vehicles: list[PlannedVehicle]
    origin: GeodeticOrigin
    separation: Separation
    margins: Margins
    timing_tolerance_s: float
    takeoff_alt_m: float
    end: str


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


def write_plan_dir(out_dir: str | os.PathLike, result: PlanResult, *, margins: Margins,
                   timing_tolerance_s: float, inputs: Sequence[dict] = (),
                   parameters: dict | None = None, takeoff_alt_m: float = TAKEOFF_ALT_M,
                   end: str = "land", warnings: Sequence[str] = ()) -> PlanWritten:
    """Write the plan folder for ``result``.

    Parameters
    ----------
    out_dir : path
        Created if needed.
    result : PlanResult
    margins : Margins
        The plan's margins (the planner's, or for the paper planner, which keeps none of its
        own, the bound ``gcs fly`` holds its vehicles to), metres.
    timing_tolerance_s : float
        The relative timing error the plan survives (the same: the planner's own), s.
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
    terms = {"margin_h_m": float(margins.h_m), "margin_v_m": float(margins.v_m),
             "timing_tolerance_s": float(timing_tolerance_s)}
    for key, value in terms.items():
        if result.parameters.get(key, value) != value:
            raise ValueError(f"{key} = {value!r} but the plan was made with "
                             f"{result.parameters[key]!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params = {**(parameters or {}), **terms, "takeoff_alt_m": float(takeoff_alt_m), "end": end}
    if not result.retimed:
        params.setdefault("planner", PAPER_PLANNER)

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
