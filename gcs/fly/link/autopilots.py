"""What differs between autopilots as seen through MAVSDK, behind one interface.

:class:`Autopilot` holds PX4-like defaults; :class:`Px4` and :class:`ArduPilot` override what
those autopilots do differently: mode names, the mission item they start comparing a read-back
at, fields they do not keep, how precisely they store a mission item (:meth:`Autopilot.quantise`
gives the item as the autopilot will store and return it, :meth:`Autopilot.to_wire` what to send
so that it stores exactly that), when progress means the mission is finished, what to do before
arming, the telemetry a client must ask for, and how each behaves when setpoints stop.

Nothing else in :mod:`gcs.fly` branches on the autopilot's name.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs.export.mission import MissionItem
from gcs.fly.link.retry import TRANSIENT_RESULTS

if TYPE_CHECKING:
    from gcs.fly.link.mavsdk_link import MavsdkLink

_PARAMS = ("param1", "param2", "param3", "param4")


def _f32(x: float) -> float:
    return float(np.float32(x))


class Autopilot:
    """What differs between autopilots (PX4 behaviour by default)."""

    name = "generic"
    #: First mission seq compared after download (ArduPilot rewrites seq 0 with home).
    compare_from_seq = 0
    #: Result names of ``start_mission`` worth retrying.
    start_transient = TRANSIENT_RESULTS
    #: MAVSDK FlightMode name -> this autopilot's own mode name.
    mode_names: ClassVar[dict[str, str]] = {}
    #: Telemetry the client must ask for explicitly (topic -> Hz).
    stream_rates_hz: ClassVar[dict[str, float]] = {}
    #: What the autopilot does when offboard/guided setpoints stop, for the flight report.
    setpoint_loss: ClassVar[str] = "unknown"

    def readback_ignores(self, command: int) -> frozenset[str]:
        """Item fields this autopilot does not keep for ``command`` (not compared)."""
        return frozenset()

    def quantise(self, item: MissionItem) -> MissionItem:
        """``item`` as this autopilot stores it (PX4: params and z as float32)."""
        changes: dict[str, Any] = {f: _f32(getattr(item, f)) for f in (*_PARAMS, "z")}
        return dataclasses.replace(item, **changes)

    def to_wire(self, item: MissionItem) -> MissionItem:
        """What to send so that the autopilot stores :meth:`quantise` of it."""
        return item

    async def before_arm(self, link: MavsdkLink) -> None:
        """Bring the vehicle into a mode it can arm in (nothing to do on PX4)."""

    async def before_manual(self, link: MavsdkLink) -> None:
        """Make the vehicle accept this ground station's MANUAL_CONTROL (PX4: any GCS)."""

    def mode_name(self, mavsdk_mode: str) -> str:
        return self.mode_names.get(mavsdk_mode, mavsdk_mode)

    def mission_finished(self, current: int, total: int, uploaded: int) -> bool:
        """Whether mission progress says the mission is done."""
        n = total if total > 0 else uploaded
        return n > 0 and current >= n

    def speed_note(self) -> str:
        return "DO_CHANGE_SPEED holds until the next speed item of the mission"


class Px4(Autopilot):
    """PX4: seq 0 is the first item; start right after upload is sometimes DENIED (retried)."""

    name = "px4"
    mode_names: ClassVar[dict[str, str]] = {
        "HOLD": "AUTO.LOITER", "MISSION": "AUTO.MISSION", "RETURN_TO_LAUNCH": "AUTO.RTL",
        "LAND": "AUTO.LAND", "TAKEOFF": "AUTO.TAKEOFF", "POSCTL": "POSCTL", "ALTCTL": "ALTCTL",
        "OFFBOARD": "OFFBOARD",
    }
    # PX4 streams everything on its onboard link; asking anyway is harmless and sets the rate.
    stream_rates_hz: ClassVar[dict[str, float]] = {"position": 10.0, "velocity_ned": 10.0}
    setpoint_loss: ClassVar[str] = (
        "offboard loss after COM_OF_LOSS_T s, then COM_OBL_RC_ACT (gcs sets 0.5 s and Hold)")


class ArduPilot(Autopilot):
    """ArduPilot: seq 0 is home, nothing streamed until asked, progress via MISSION_CURRENT."""

    name = "ardupilot"
    compare_from_seq = 1
    mode_names: ClassVar[dict[str, str]] = {
        "HOLD": "BRAKE/LOITER", "MISSION": "AUTO", "RETURN_TO_LAUNCH": "RTL", "LAND": "LAND",
        "TAKEOFF": "GUIDED", "OFFBOARD": "GUIDED", "POSCTL": "POSHOLD", "ALTCTL": "ALT_HOLD",
    }
    stream_rates_hz: ClassVar[dict[str, float]] = {
        "position": 10.0, "velocity_ned": 10.0, "home": 1.0, "in_air": 2.0, "battery": 1.0,
        "gps_info": 1.0, "health": 1.0,
    }
    setpoint_loss: ClassVar[str] = (
        "GUIDED keeps the last setpoint; GUID_TIMEOUT s without one stops the vehicle")

    #: AP_Mission keeps altitudes as integer centimetres, truncated (3.099 m -> 3.09 m).
    Z_STEP_M = 0.01
    #: Seen on ArduCopter 4.7 SITL: it drops NAV_WAYPOINT's acceptance/pass radius, answers
    #: frame 0 for commands without a location, and fills NAV_LAND's yaw/precision params.
    _IGNORED: ClassVar[dict[int, frozenset[str]]] = {
        mavlink.MAV_CMD_NAV_WAYPOINT: frozenset({"param2", "param3"}),
        mavlink.MAV_CMD_NAV_LAND: frozenset({"param1", "param2", "param3", "param4"}),
        mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: frozenset({"frame"}),
        mavlink.MAV_CMD_DO_CHANGE_SPEED: frozenset({"frame"}),
    }

    def readback_ignores(self, command: int) -> frozenset[str]:
        return self._IGNORED.get(int(command), frozenset())

    def quantise(self, item: MissionItem) -> MissionItem:
        item = super().quantise(item)
        # Truncated like AP_Mission, but a few float32 steps below a whole centimetre count as
        # that centimetre (the value it was meant to be).
        hair_cm = 4 * float(np.spacing(np.float32(item.z))) / self.Z_STEP_M
        cm = math.floor(item.z / self.Z_STEP_M + hair_cm)
        return dataclasses.replace(item, z=_f32(cm * self.Z_STEP_M))

    def to_wire(self, item: MissionItem) -> MissionItem:
        # float32(k / 100) * 100 truncates to k - 1 for about one value in twenty: send a
        # quarter of a centimetre more, which truncates to k on every value.
        return dataclasses.replace(item, z=_f32(item.z + self.Z_STEP_M / 4))

    #: Modes ArduCopter arms in (seen: it stays in LAND after a mission's NAV_LAND, and
    #: MAVSDK's hold puts it in BRAKE; neither is armable).
    _ARMABLE = frozenset({"GUIDED", "STABILIZED", "STABILIZE", "ALT_HOLD", "POSHOLD", "LOITER"})
    COPTER_GUIDED = 4  # ArduCopter custom mode number of GUIDED (Copter's mode table)

    async def before_arm(self, link: MavsdkLink) -> None:
        if link.state.mode in self._ARMABLE:
            return
        link.event(f"mode {link.state.mode} is not armable: switching to GUIDED")
        # MAVSDK has no "set GUIDED" call: send MAV_CMD_DO_SET_MODE (custom mode) directly.
        await link.command_long(mavlink.MAV_CMD_DO_SET_MODE,
                                float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                float(self.COPTER_GUIDED), what="set mode GUIDED")
        await asyncio.sleep(0.3)

    #: The parameter naming the one GCS system id whose MANUAL_CONTROL / RC override ArduCopter
    #: accepts (4.7 name first, then the older one); default 255, MAVSDK's own id is 245.
    GCS_SYSID_PARAMS = ("MAV_GCS_SYSID", "SYSID_MYGCS")

    async def before_manual(self, link: MavsdkLink) -> None:
        from gcs.errors import VehicleError

        for name in self.GCS_SYSID_PARAMS:
            try:
                await link.set_param_int(name, link.gcs_system_id)
            except VehicleError:
                continue
            link.event(f"{name} = {link.gcs_system_id}: manual input from gcs accepted")
            return
        link.event("could not set the GCS system id parameter: ArduCopter may ignore "
                   "manual input from gcs (set MAV_GCS_SYSID to "
                   f"{link.gcs_system_id})")

    def mission_finished(self, current: int, total: int, uploaded: int) -> bool:
        # MAVSDK reports total = 0 on ArduPilot; done when current reaches the item count.
        return uploaded > 0 and current >= uploaded


def autopilot_for(kind: str) -> Autopilot:
    """The adapter for an autopilot name (``px4``, ``ardupilot``; anything else: PX4-like)."""
    return {"px4": Px4, "ardupilot": ArduPilot}.get(kind.lower(), Autopilot)()
