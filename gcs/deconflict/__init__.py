"""Stage 3: exact 4D conflict detection and avoidance path planning.

- :func:`detect` — exact conflict check of piecewise-linear tracks over continuous time
  (``detect.py``, pure numpy);
- :func:`plan` — the paper's nine-step avoidance planner, verified by :func:`detect`
  (``planner.py``, pure numpy);
- :func:`plan_files` — the pipeline behind ``gcs plan`` and ``gcs demo``: read, revise, plan,
  export a plan folder (``pipeline.py``, the I/O edge; imported on first use so the pure core
  stays free of file handling).
"""

from gcs.deconflict.detect import ConflictWindow, Detection, PairSeparation, detect
from gcs.deconflict.planner import AvoidanceState, Manoeuvre, PlanResult, plan

__all__ = [
    "AvoidanceState",
    "ConflictWindow",
    "Detection",
    "Manoeuvre",
    "PairSeparation",
    "PlanOutcome",
    "PlanResult",
    "detect",
    "plan",
    "plan_files",
]


def __getattr__(name):
    if name in ("plan_files", "PlanOutcome"):
        from gcs.deconflict import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'gcs.deconflict' has no attribute {name!r}")
