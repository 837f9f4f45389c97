"""Stage 3: exact 4D conflict detection and avoidance path planning.

- :func:`detect` — exact conflict check of piecewise-linear tracks over continuous time
  (``detect.py``, pure numpy);
- :func:`plan` — the paper's nine-step avoidance planner, verified by :func:`detect`
  (``paper.py``, pure numpy);
- :func:`~gcs.deconflict.dense.plan_dense` — the dense planner ``gcs plan`` runs: retimed with
  the vehicle profiles, prioritised, with margins and a timing tolerance (``dense.py``, its
  search in ``prioritised.py`` and ``candidates.py``);
- the result types both return (:class:`PlanResult` and its parts, ``result.py``).

Reading recordings and writing the plan folder around them is the application layer's
(:func:`gcs.app.plan.plan_files`).
"""

from gcs.deconflict.detect import ConflictWindow, Detection, PairSeparation, detect
from gcs.deconflict.paper import plan
from gcs.deconflict.result import AvoidanceState, Manoeuvre, PlanResult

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

