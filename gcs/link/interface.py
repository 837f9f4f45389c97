"""One vehicle as the flight logic sees it: :class:`VehicleLink`, its identity and its facets.

The rest of gcs talks to vehicles only through a link's facets (:mod:`gcs.link.facets`), so the
same flight logic runs on MAVSDK (:class:`~gcs.link.mavsdk.MavsdkLink`), on an in-process
simulated vehicle in virtual time, or with one facet replaced by a fault double
(:mod:`gcs.link.faulty`).
"""

from __future__ import annotations

import abc
import asyncio
import dataclasses
import logging
from typing import Any

from gcs.autopilot import Autopilot
from gcs.errors import LinkLost
from gcs.export.mission import MissionItem
from gcs.link.facets import Action, ManualControl, Mission, Offboard, Param, Telemetry

log = logging.getLogger(__name__)


def mission_item_from(item: Any) -> MissionItem:
    """A :class:`MissionItem` from anything with its fields (e.g. a MAVSDK MissionRaw item)."""
    return MissionItem(**{f.name: getattr(item, f.name) for f in dataclasses.fields(MissionItem)})


class VehicleLink(abc.ABC):
    """One vehicle: who it is, :meth:`run` keeping its telemetry current, and its facets.

    ``name`` identifies it in messages; ``autopilot`` is what it runs (the
    :class:`~gcs.autopilot.Autopilot` whose data the link's facets follow). Each facet is an
    attribute: ``telemetry`` (state, position listeners), ``action``, ``mission``, ``param``,
    ``offboard`` (setpoints) and ``manual_control``.
    """

    name: str
    system_id: int
    autopilot: Autopilot
    telemetry: Telemetry
    action: Action
    mission: Mission
    param: Param
    offboard: Offboard
    manual_control: ManualControl

    @abc.abstractmethod
    async def run(self, heartbeat_timeout_s: float) -> None:
        """Keep :attr:`telemetry` current until cancelled."""

    def event(self, text: str) -> None:
        """Note something that happened to the vehicle (its state's events, and the log)."""
        note_event(self.telemetry, self.name, text)


def note_event(telemetry: Telemetry, vehicle: str, text: str) -> None:
    """Append ``text`` to the vehicle's events (stamped with the loop clock) and log it."""
    telemetry.state.events.append((asyncio.get_running_loop().time(), text))
    log.info("vehicle %s: %s", vehicle, text)


def require_alive(telemetry: Telemetry, vehicle: str, what: str) -> None:
    """Raise :class:`~gcs.errors.LinkLost` for command ``what`` when no heartbeat is heard."""
    if not telemetry.state.link_alive:
        raise LinkLost(vehicle, f"{what}: no heartbeat")
