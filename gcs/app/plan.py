"""``plan_files``: recorded flights in, plan folder out (the workflow behind ``gcs plan``).

Read every flight (any format :func:`gcs.record.read_track` knows), revise it (as ``gcs revise``),
give a flight recorded without its takeoff or landing a vertical one from or to the ground
(:func:`gcs.core.airborne.with_ground_ends`), put all of them in one ENU frame (the first
vehicle's first point) and on one clock (each flight's departure is the common t = 0), plan
avoidance, verify exactly, and write the plan folder.
The maths lives in the stages (``gcs.revise``, ``gcs.deconflict``, ``gcs.export``); this module
only puts them in order.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from gcs.app.inputs import FlightSpec, is_plain_name, read_flights
from gcs.core.airborne import with_ground_ends
from gcs.core.limits import (
    DEFAULT_KINEMATICS,
    DEFAULT_SEPARATION,
    TAKEOFF_ALT_M,
    Margins,
    Separation,
)
from gcs.core.profile import load_profiles
from gcs.core.stages import counted, stage
from gcs.core.trajectory import Trajectory, common_origin
from gcs.deconflict.dense import MARGIN_H_M, MARGIN_V_M, TIMING_TOLERANCE_S, plan_dense
from gcs.deconflict.paper import plan
from gcs.deconflict.result import PlanResult
from gcs.errors import InputError, faults_in
from gcs.export.bundle import PlanWritten, write_plan_dir
from gcs.export.report import conflict_lines
from gcs.revise.revision import revise as revise_track

#: The margins a plan keeps beyond the cylinder unless told otherwise, m.
DEFAULT_MARGINS = Margins(MARGIN_H_M, MARGIN_V_M)


@dataclass(frozen=True)
class PlanOutcome:
    """What :func:`plan_files` did.

    Attributes
    ----------
    result : PlanResult
        Planner result (``result.after`` lists any remaining conflicts).
    written : PlanWritten
        The plan folder: files, warnings, verdict.
    remaining : tuple of str
        One line per remaining conflict window (empty when conflict-free).
    """

    result: PlanResult
    written: PlanWritten
    remaining: tuple[str, ...]

    @property
    def out_dir(self) -> Path:
        return self.written.out_dir

    @property
    def files(self) -> tuple[Path, ...]:
        return self.written.files

    @property
    def warnings(self) -> tuple[str, ...]:
        """Everything the user should know about: input problems, legs flown late."""
        return self.written.warnings

    @property
    def conflict_free(self) -> bool:
        return self.result.conflict_free


def _start_at_zero(track: Trajectory) -> Trajectory:
    return track if track.start_s == 0.0 else track.shifted(-track.start_s)


def plan_files(
    flights: Sequence[str | os.PathLike | FlightSpec],
    out_dir: str | os.PathLike,
    *,
    separation: Separation = DEFAULT_SEPARATION,
    tolerance_m: float = 1.0,
    step_s: float = 1.0,
    priority: Sequence[str] | None = None,
    revise: bool = True,
    max_speed_h_m_s: float = DEFAULT_KINEMATICS.speed_h_m_s,
    max_speed_v_m_s: float = DEFAULT_KINEMATICS.climb_m_s,
    takeoff_alt_m: float = TAKEOFF_ALT_M,
    end: str = "land",
    strict: bool = False,
    planner: str = "priority",
    vehicle_profile: str | os.PathLike | None = None,
    margins: Margins = DEFAULT_MARGINS,
    timing_tolerance_s: float = TIMING_TOLERANCE_S,
    plan_anyway: bool = False,
) -> PlanOutcome:
    """Plan recorded flights and write the plan folder.

    Parameters
    ----------
    flights : sequence of path or FlightSpec
        One recorded flight per vehicle: a path, ``"NAME=PATH"``, or a :class:`FlightSpec`
        (see :func:`gcs.app.inputs.read_flights` for how vehicles are named).
    out_dir : path
        Plan folder to write (created if needed).
    separation : Separation
        The protected cylinder: horizontal radius and half-height, metres.
    tolerance_m : float
        Revision tolerance (Douglas-Peucker, time-synchronised), metres.
    step_s : float
        Spacing of the planner's computation times, seconds.
    priority : sequence of str, optional
        Vehicle names, highest priority first (default: input order).
    revise : bool
        Revise the flights first (outliers, smoothing, Douglas-Peucker).
    max_speed_h_m_s, max_speed_v_m_s : float
        Vehicle limits, m/s.
    takeoff_alt_m : float
        Lowest takeoff altitude above home, metres.
    end : str
        ``"land"`` or ``"rtl"``.
    strict : bool
        Refuse binary logs cut inside their last message (default: read up to the cut, warn).
    planner : str
        ``"priority"`` (second generation: retimed with the vehicle profiles, margins, timing
        tolerance, prioritised planning), ``"delay"`` (the same with departure delays only) or
        ``"paper"`` (the paper's pairwise planner on the tracks as revised, with the speed
        limits above).
    vehicle_profile : str or path, optional
        ``px4``, ``ardupilot`` or a TOML file (:func:`gcs.core.profile.load_profiles`).
    margins : Margins
        Kept over the protected cylinder, metres (the paper planner keeps none of its own:
        they are written as the bound ``gcs fly`` holds its vehicles to).
    timing_tolerance_s : float
        Relative timing error the plan must survive, seconds.
    plan_anyway : bool
        Plan even when pads or landing spots are closer than the cylinder.

    Returns
    -------
    PlanOutcome
        ``conflict_free`` only when the exact check passed on the written plan.

    Raises
    ------
    InputError
        A flight cannot be read, or two flights would share a name.
    """
    with stage("read", reads_input=True):
        read = read_flights(flights, strict=strict, takeoff_alt_m=takeoff_alt_m)
    profiles = load_profiles(vehicle_profile)
    tracks, inputs = [], []
    for flight in counted("revise", read, total=len(read)):
        tr = flight.track
        if not is_plain_name(tr.name):
            raise InputError(f"vehicle name {tr.name!r} cannot name plan files (give NAME=PATH)",
                             path=flight.path)
        entry: dict[str, object] = {"path": str(flight.path), "points_in": len(tr),
                                    "duration_s": round(tr.duration_s, 3)}
        with faults_in("revise", tr.name):
            if revise:
                rev = revise_track(tr, tolerance_m=tolerance_m)
                entry.update(points_revised=rev.points_out, outliers_removed=rev.outliers_removed,
                             max_deviation_m=round(float(rev.max_deviation_m), 3))
                tr = rev.track
            if flight.airborne:
                # no takeoff (landing) recorded: plan and fly one, vertically, from (to) the
                # ground
                entry["airborne_ends"] = [e.end for e in flight.airborne]
                prof = profiles.for_vehicle(tr.name)
                tr = with_ground_ends(tr, flight.airborne, climb_m_s=prof.takeoff_speed_m_s,
                                      descent_m_s=prof.landing_speed_m_s)
            tracks.append(_start_at_zero(tr))
        inputs.append(entry)
    tracks = common_origin(tracks)
    params: dict[str, object] = {"tolerance_m": float(tolerance_m), "revise": bool(revise)}
    if planner == "paper":
        with stage("plan"):
            result = plan(tracks, separation_h_m=separation.h_m,
                          separation_v_m=separation.v_m, step_s=step_s, priority=priority,
                          max_speed_h_m_s=max_speed_h_m_s, max_speed_v_m_s=max_speed_v_m_s)
    elif planner in ("priority", "delay"):
        with faults_in("plan"):  # (its steps are stages of their own)
            result = plan_dense(
                tracks, profiles=profiles.for_vehicles([tr.name for tr in tracks]),
                separation_h_m=separation.h_m, separation_v_m=separation.v_m,
                margin_h_m=margins.h_m, margin_v_m=margins.v_m,
                timing_tolerance_s=timing_tolerance_s, priority=priority,
                method="full" if planner == "priority" else "delay", plan_anyway=plan_anyway)
        params["vehicle_profile"] = profiles.spec
    else:
        raise InputError(f"planner must be priority, delay or paper, got {planner!r}")
    with faults_in("export"):
        written = write_plan_dir(out_dir, result, margins=margins,
                                 timing_tolerance_s=timing_tolerance_s, inputs=inputs,
                                 parameters=params, takeoff_alt_m=takeoff_alt_m, end=end,
                                 warnings=[w for f in read for w in f.warnings]
                                 + list(result.warnings))
    return PlanOutcome(result, written, tuple(conflict_lines(result.after)))
