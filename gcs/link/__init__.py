"""One vehicle seen from the ground: its live state and the commands gcs sends it.

- :mod:`~gcs.link.state`: :class:`VehicleState`, the latest telemetry;
- :mod:`~gcs.link.retry`: :func:`retry`, the one retry loop every command goes through;
- :mod:`~gcs.link.facets`: the facets of a link, one small interface per capability
  (telemetry, action, mission, param, offboard, manual control);
- :mod:`~gcs.link.interface`: :class:`VehicleLink`, a vehicle's identity and its facets;
- :mod:`~gcs.link.mavsdk`: :class:`MavsdkLink`, on MAVSDK 4.x (``mavsdk.asyncio``);
- :mod:`~gcs.link.faulty`: fault doubles, each wrapping one facet.

What differs between autopilots is data on :class:`gcs.autopilot.Autopilot`, which the
implementations read.
"""

from gcs.link.facets import Action, ManualControl, Mission, Offboard, Param, Telemetry
from gcs.link.faulty import FaultyAction, FaultyMission, FaultyOffboard, FaultyParam
from gcs.link.interface import VehicleLink, mission_item_from
from gcs.link.mavsdk import MavsdkLink
from gcs.link.retry import SETTLING_RESULTS, TRANSIENT_RESULTS, result_name, retry
from gcs.link.state import VehicleState

__all__ = [
    "SETTLING_RESULTS", "TRANSIENT_RESULTS", "Action", "FaultyAction", "FaultyMission",
    "FaultyOffboard", "FaultyParam", "ManualControl", "MavsdkLink", "Mission", "Offboard",
    "Param", "Telemetry", "VehicleLink", "VehicleState", "mission_item_from", "result_name",
    "retry",
]
