"""Plans made in memory for the flight tests: a :class:`~gcs.export.bundle.PlanBundle` of
tracks with the planner's default margins and timing tolerance, as ``gcs plan`` writes them."""

from __future__ import annotations

from collections.abc import Sequence

from gcs.core.limits import TAKEOFF_ALT_M, Margins, Separation
from gcs.core.profile import VehicleProfile
from gcs.core.trajectory import Trajectory
from gcs.deconflict.dense import MARGIN_H_M, MARGIN_V_M, TIMING_TOLERANCE_S
from gcs.export.bundle import PlanBundle, PlannedVehicle

__all__ = ["MARGINS", "SEPARATION", "TIMING_TOLERANCE_S", "plan_bundle"]

SEPARATION = Separation(5.0, 2.0)
MARGINS = Margins(MARGIN_H_M, MARGIN_V_M)


def plan_bundle(tracks: Sequence[Trajectory], *,
                profiles: Sequence[VehicleProfile | None] | None = None,
                separation: Separation = SEPARATION, margins: Margins = MARGINS,
                timing_tolerance_s: float = TIMING_TOLERANCE_S) -> PlanBundle:
    """``tracks`` as a plan (priority = order; no missions: the flight encodes them)."""
    profs = list(profiles) if profiles is not None else [None] * len(tracks)
    vehicles = [PlannedVehicle(t.name, t, k, profile=p)
                for k, (t, p) in enumerate(zip(tracks, profs, strict=True))]
    return PlanBundle(vehicles, tracks[0].origin, separation, margins, timing_tolerance_s,
                      TAKEOFF_ALT_M, "land")
