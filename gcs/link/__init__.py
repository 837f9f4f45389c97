"""One vehicle seen from the ground: its live state and the commands gcs sends it.

- :mod:`~gcs.link.state`: :class:`VehicleState`, the latest telemetry;
- :mod:`~gcs.link.retry`: :func:`retry`, the one retry loop every command goes through;
- :mod:`~gcs.link.interface`: :class:`VehicleLink`, the interface the flight logic uses;
- :mod:`~gcs.link.mavsdk_link`: :class:`MavsdkLink`, on MAVSDK 4.x (``mavsdk.asyncio``);
- :mod:`~gcs.link.faulty`: :class:`FaultyLink`, a fault-injecting test double.
"""

from gcs.link.faulty import FaultyLink
from gcs.link.interface import VehicleLink, mission_item_from
from gcs.link.mavsdk_link import MavsdkLink
from gcs.link.retry import SETTLING_RESULTS, TRANSIENT_RESULTS, result_name, retry
from gcs.link.state import VehicleState

__all__ = [
    "SETTLING_RESULTS", "TRANSIENT_RESULTS", "FaultyLink", "MavsdkLink", "VehicleLink",
    "VehicleState", "mission_item_from", "result_name", "retry",
]
