"""How each autopilot behaves *through MAVSDK*, on top of what :mod:`gcs.autopilot` knows of it.

:mod:`gcs.autopilot` holds the firmware's own conventions (mission layout, what it keeps of an
item — :meth:`gcs.autopilot.Autopilot.quantise` — modes, parameter names, stream needs, MAVSDK
mode names). The adapters here add what only matters on a live MAVSDK link: switching
ArduCopter to an armable mode with a raw DO_SET_MODE (MAVSDK has no "GUIDED" call), making it
accept this ground station's manual input, which start answers are worth retrying, what to send
so that ArduPilot's centimetre truncation keeps the intended value, and which parameters make
each autopilot stop safely when setpoints stop. :func:`autopilot_for` picks the adapter for a
:class:`gcs.autopilot.Autopilot` (or its name).

Nothing else in :mod:`gcs.fly` branches on the autopilot.
"""

from __future__ import annotations

import asyncio
import dataclasses
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from gcs.autopilot import ARDUPILOT, MAV_CMD, PX4, Mode, OffboardLossAction
from gcs.autopilot import Autopilot as Firmware
from gcs.autopilot import autopilot_for as firmware_for
from gcs.export.mission import MissionItem
from gcs.link.retry import TRANSIENT_RESULTS

if TYPE_CHECKING:
    from gcs.link.mavsdk_link import MavsdkLink


class Autopilot:
    """An autopilot as seen through MAVSDK (PX4-like defaults), over its :class:`Firmware`."""

    #: Result names of ``start_mission`` worth retrying.
    start_transient = TRANSIENT_RESULTS
    #: What the autopilot does when offboard/guided setpoints stop, for messages and docs.
    setpoint_loss: ClassVar[str] = "unknown"
    #: The autopilot holds a streamed position setpoint as sent until the next one (PX4
    #: offboard: its trajectory setpoint is used as is); False: it moves the target on along
    #: the setpoint's velocity and acceleration in between (ArduCopter GUIDED's pos-vel-accel
    #: target). A held setpoint is half a send period old on average, so gcs sends it that
    #: much ahead.
    holds_setpoint: ClassVar[bool] = True

    def __init__(self, firmware: Firmware | None = None):
        self.firmware = firmware or PX4

    @property
    def name(self) -> str:
        return self.firmware.name

    @property
    def compare_from_seq(self) -> int:
        return self.firmware.compare_from_seq

    @property
    def stream_rates_hz(self) -> dict[str, float]:
        return self.firmware.stream_rates_hz

    def readback_ignores(self, command: int) -> frozenset[str]:
        """Item fields this autopilot does not keep for ``command`` (not compared)."""
        return self.firmware.readback_ignores(command)

    def quantise(self, item: MissionItem) -> MissionItem:
        """``item`` exactly as the autopilot hands it back on a read-back."""
        return self.firmware.quantise(item)

    def to_wire(self, item: MissionItem) -> MissionItem:
        """What to send so that the autopilot keeps ``item`` as meant."""
        return item

    def mode_name(self, mavsdk_mode: str) -> str:
        return self.firmware.mavsdk_mode_name(mavsdk_mode)

    def mission_finished(self, current: int, total: int, uploaded: int) -> bool:
        """Whether mission progress says the mission is done."""
        return self.firmware.mission_finished(current, total, uploaded)

    def speed_note(self) -> str:
        return self.firmware.speed_note()

    def setpoint_loss_params(self) -> dict[str, float | int]:
        """Parameters gcs sets before following setpoints (name -> raw value; int for integer
        parameters)."""
        return {}

    async def before_arm(self, link: MavsdkLink) -> None:
        """Bring the vehicle into a mode it can arm in (nothing to do on PX4)."""

    async def before_ready(self, link: MavsdkLink) -> None:
        """Leave a mode the vehicle cannot become armable in (before waiting for health)."""

    async def before_manual(self, link: MavsdkLink) -> None:
        """Make the vehicle accept this ground station's MANUAL_CONTROL (PX4: any GCS)."""


class Px4(Autopilot):
    """PX4: start right after an upload is sometimes DENIED (retried)."""

    #: Seconds without offboard setpoints before PX4's failsafe, and what it then does.
    OFFBOARD_LOSS_S = 1.0
    OFFBOARD_LOSS_ACTION = OffboardLossAction.HOLD
    setpoint_loss: ClassVar[str] = (
        f"PX4: after COM_OF_LOSS_T = {OFFBOARD_LOSS_S:g} s without setpoints, COM_OBL_RC_ACT = "
        f"{OFFBOARD_LOSS_ACTION.name.title()} (set by gcs)")

    def __init__(self, firmware: Firmware | None = None):
        super().__init__(firmware or PX4)

    async def before_ready(self, link: MavsdkLink) -> None:
        # Seen on PX4 SIH: after landing from offboard it stays in OFFBOARD, a mode it cannot
        # arm in without setpoints, so its health never says armable. Hold is armable.
        if link.state.mode == "OFFBOARD" and not link.state.armed:
            link.event("in OFFBOARD on the ground: switching to Hold so it can arm")
            await link.hold()

    def setpoint_loss_params(self) -> dict[str, float | int]:
        p = self.firmware.params
        out: dict[str, float | int] = {p.setpoint_timeout_s.name: self.OFFBOARD_LOSS_S}
        if p.setpoint_loss_action is not None:
            out[p.setpoint_loss_action.name] = int(self.OFFBOARD_LOSS_ACTION)
        return out


class ArduPilot(Autopilot):
    """ArduPilot Copter through MAVSDK: GUIDED by raw DO_SET_MODE, a GCS id for manual input."""

    #: GUIDED stops a velocity/acceleration target after GUID_TIMEOUT s; a position target is
    #: flown to and held. gcs sends position + velocity, so the vehicle stops where it was sent.
    GUIDED_TIMEOUT_S = 1.0
    setpoint_loss: ClassVar[str] = (
        f"ArduCopter GUIDED: the last position target is flown to and held; its velocity "
        f"feed-forward stops after GUID_TIMEOUT = {GUIDED_TIMEOUT_S:g} s (set by gcs)")
    #: The parameter naming the one GCS system id whose MANUAL_CONTROL / RC override ArduCopter
    #: accepts (4.7 name first, then the older one); default 255, MAVSDK's own id is 245.
    GCS_SYSID_PARAMS = ("MAV_GCS_SYSID", "SYSID_MYGCS")
    holds_setpoint: ClassVar[bool] = False

    def __init__(self, firmware: Firmware | None = None):
        super().__init__(firmware or ARDUPILOT)

    def to_wire(self, item: MissionItem) -> MissionItem:
        # AP_Mission keeps int(z * 100.0f) centimetres: float32(k / 100) * 100 truncates to
        # k - 1 for about one value in twenty. Sending a quarter of a centimetre more keeps the
        # centimetre the plan meant on every value (what the read-back is compared with).
        step = self.firmware.z_resolution_m
        if not step or item.command not in _LOCATED:
            return item
        return dataclasses.replace(item, z=float(np.float32(item.z + step / 4)))

    def setpoint_loss_params(self) -> dict[str, float | int]:
        return {self.firmware.params.setpoint_timeout_s.name: self.GUIDED_TIMEOUT_S}

    async def before_arm(self, link: MavsdkLink) -> None:
        armable = self.firmware.armable_modes
        if armable is None or link.state.mode in armable:
            return
        link.event(f"mode {link.state.mode} is not armable: switching to GUIDED")
        # MAVSDK has no "set GUIDED" call: send MAV_CMD_DO_SET_MODE (custom mode) directly.
        await link.command_long(MAV_CMD.DO_SET_MODE, *self.firmware.set_mode_params(Mode.GUIDED),
                                what="set mode GUIDED")
        await asyncio.sleep(0.3)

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
                   f"manual input from gcs (set MAV_GCS_SYSID to {link.gcs_system_id})")


#: Commands whose z is an altitude (the ones gcs writes with a location).
_LOCATED = frozenset({MAV_CMD.NAV_WAYPOINT, MAV_CMD.NAV_TAKEOFF, MAV_CMD.NAV_LAND,
                      MAV_CMD.NAV_SPLINE_WAYPOINT})


def autopilot_for(kind: str | Firmware) -> Autopilot:
    """The MAVSDK adapter for a firmware (or its name; an unknown name gets PX4 behaviour)."""
    try:
        fw = kind if isinstance(kind, Firmware) else firmware_for(kind)
    except ValueError:
        return Autopilot(PX4)
    return ArduPilot(fw) if fw == ARDUPILOT else Px4(fw)
