"""``plan_files``: recorded flights in, plan folder out (the pipeline behind ``gcs plan``).

Read every flight (any format ``gcs.record.read_track`` knows), revise it (as ``gcs revise``),
put all of them in one ENU frame (the first vehicle's first point) and on one clock (each flight's
departure is the common t = 0), plan avoidance, verify exactly, and write the plan folder.
This is the I/O edge of stage 3; the maths lives in ``detect.py`` and ``planner.py``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from gcs.core.trajectory import Trajectory, common_origin
from gcs.deconflict.planner import PlanResult, plan
from gcs.errors import InputError

_NAME_OK = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class PlanOutcome:
    """What :func:`plan_files` did.

    Attributes
    ----------
    out_dir : Path
    result : PlanResult
        Planner result (``result.after`` lists any remaining conflicts).
    files : list of Path
        Every file written.
    remaining : list of str
        One line per remaining conflict window (empty when conflict-free).
    warnings : list of str
        Mission legs a vehicle cannot fly as planned (clamped speeds).
    """

    out_dir: Path
    result: PlanResult
    files: list[Path]
    remaining: list[str]
    warnings: list[str]

    @property
    def conflict_free(self) -> bool:
        return self.result.conflict_free


def _start_at_zero(track: Trajectory) -> Trajectory:
    return track if track.start_s == 0.0 else track.shifted(-track.start_s)


def plan_files(
    paths: Sequence[str | os.PathLike],
    out_dir: str | os.PathLike,
    *,
    separation_h_m: float = 5.0,
    separation_v_m: float = 2.0,
    tolerance_m: float = 1.0,
    step_s: float = 1.0,
    priority: Sequence[str] | None = None,
    revise: bool = True,
    max_speed_h_m_s: float = 10.0,
    max_speed_v_m_s: float = 3.0,
    takeoff_alt_m: float = 5.0,
    end: str = "land",
    allow_truncated: bool = False,
) -> PlanOutcome:
    """Plan recorded flights and write the plan folder.

    Parameters
    ----------
    paths : sequence of path
        One recorded flight per vehicle; the vehicle is named after the file stem.
    out_dir : path
        Plan folder to write (created if needed).
    separation_h_m, separation_v_m : float
        Protected cylinder radius and half-height, metres.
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
    allow_truncated : bool
        Read binary logs cut inside their last message up to the cut (``read_track``).

    Returns
    -------
    PlanOutcome
        ``conflict_free`` only when the exact check passed on the written plan.

    Raises
    ------
    InputError
        A flight cannot be read, or two flights would share a name.
    """
    from gcs.export.bundle import write_plan_dir
    from gcs.export.report import conflict_lines
    from gcs.record import read_track

    if not paths:
        raise InputError("no flights given")
    tracks, inputs = [], []
    for p in paths:
        tr = read_track(p, allow_truncated=allow_truncated)
        if not _NAME_OK.match(tr.name):
            raise InputError(f"vehicle name {tr.name!r} (the file stem) cannot name plan files",
                             path=p)
        entry = {"path": str(p), "points_in": len(tr), "duration_s": round(tr.duration_s, 3)}
        if revise:
            from gcs.revise import revise as revise_track

            rev = revise_track(tr, tolerance_m=tolerance_m)
            entry.update(points_revised=rev.points_out, outliers_removed=rev.outliers_removed,
                         max_deviation_m=round(float(rev.max_deviation_m), 3))
            tr = rev.track
        tracks.append(_start_at_zero(tr))
        inputs.append(entry)
    names = [tr.name for tr in tracks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"two flights would both be vehicle {dup[0]!r} (same file stem): "
                         "rename one")
    tracks = common_origin(tracks)
    result = plan(tracks, separation_h_m=separation_h_m, separation_v_m=separation_v_m,
                  step_s=step_s, priority=priority, max_speed_h_m_s=max_speed_h_m_s,
                  max_speed_v_m_s=max_speed_v_m_s)
    params = {"tolerance_m": float(tolerance_m), "revise": bool(revise)}
    files = write_plan_dir(out_dir, result, inputs=inputs, parameters=params,
                           takeoff_alt_m=takeoff_alt_m, end=end)
    import json

    rep = json.loads(Path(files[-1]).read_text(encoding="utf-8"))
    warnings = [w for v in rep["vehicles"] for w in v["mission"].get("warnings", [])]
    return PlanOutcome(Path(out_dir), result, files, conflict_lines(result.after), warnings)
