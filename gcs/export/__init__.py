"""From plan to flight: mission encoding (pure) and the plan folder (files).

- :func:`mission_items` — a planned track as raw MAVLink mission items (``mission.py``);
- :func:`plan_json`, :func:`wpl_text` — ``.plan`` and ``QGC WPL 110`` texts (``formats.py``);
- :func:`write_plan_dir`, :class:`PlanBundle` — the plan folder contract (``bundle.py``);
- :func:`load_plan_dir` — the plan folder read into typed values, the one reader of
  ``report.json`` (``load.py``);
- ``report.py`` — ``report.json`` content and the ``report.png`` picture.
"""

from gcs.export.bundle import PlanBundle, PlannedVehicle, write_plan_dir
from gcs.export.formats import plan_json, wpl_text
from gcs.export.load import load_plan_dir
from gcs.export.mission import Mission, MissionItem, mission_items

__all__ = [
    "Mission",
    "MissionItem",
    "PlanBundle",
    "PlannedVehicle",
    "load_plan_dir",
    "mission_items",
    "plan_json",
    "wpl_text",
    "write_plan_dir",
]
