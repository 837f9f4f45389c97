"""Stage 3: exact 4D conflict detection and avoidance path planning.

- :func:`detect` — exact conflict check of piecewise-linear tracks over continuous time
  (``detect.py``, pure numpy);
- :func:`plan` — the paper's nine-step avoidance planner, verified by :func:`detect`
  (``planner.py``, pure numpy).

Reading recordings and writing the plan folder around them is the application layer's
(:func:`gcs.app.plan.plan_files`).
"""

from gcs.deconflict.detect import ConflictWindow, Detection, PairSeparation, detect
from gcs.deconflict.planner import AvoidanceState, Manoeuvre, PlanResult, plan

__all__ = [
    "AvoidanceState",
    "ConflictWindow",
    "Detection",
    "Manoeuvre",
    "PairSeparation",
    "PlanResult",
    "detect",
    "plan",
]

