"""Flight modes of the simulated autopilots and how each flavour puts them on the wire.

The simulator thinks in one set of behaviours (:class:`Mode`); a :class:`Flavour` maps them to the
HEARTBEAT ``custom_mode`` of PX4 or ArduPilot Copter and decodes MAV_CMD_DO_SET_MODE back.

PX4 packs its mode as MAVSDK's ``px4_custom_mode`` union reads it: the main mode in bits 16..23,
the sub mode (for AUTO) in bits 24..31. ArduPilot Copter sends its mode number as ``custom_mode``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink


class Mode(enum.Enum):
    """Behaviours the simulated autopilot can be in."""

    MANUAL = "MANUAL"  # sticks, no position hold (modelled like ALTCTL without altitude hold)
    STABILIZED = "STABILIZED"
    ALTCTL = "ALTCTL"  # sticks: horizontal velocity, altitude held when centred
    POSCTL = "POSCTL"  # sticks: velocity setpoints, position held when centred
    TAKEOFF = "TAKEOFF"  # climb to the takeoff altitude, then hold (PX4: AUTO.TAKEOFF)
    HOLD = "HOLD"  # hold a position (PX4 AUTO.LOITER, ArduPilot LOITER/BRAKE)
    GUIDED = "GUIDED"  # ArduPilot GUIDED: hold / go to a commanded point / take off there
    MISSION = "MISSION"
    RTL = "RTL"
    LAND = "LAND"
    OFFBOARD = "OFFBOARD"
    READY = "READY"  # PX4 AUTO.READY: idle auto mode


class PX4Main(enum.IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class PX4Auto(enum.IntEnum):
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class CopterMode(enum.IntEnum):
    """ArduPilot Copter mode numbers (``custom_mode``)."""

    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    CIRCLE = 7
    LAND = 9
    BRAKE = 17
    POSHOLD = 16
    SMART_RTL = 21


_PX4_ENCODE: dict[Mode, tuple[int, int]] = {
    Mode.MANUAL: (PX4Main.MANUAL, 0),
    Mode.STABILIZED: (PX4Main.STABILIZED, 0),
    Mode.ALTCTL: (PX4Main.ALTCTL, 0),
    Mode.POSCTL: (PX4Main.POSCTL, 0),
    Mode.OFFBOARD: (PX4Main.OFFBOARD, 0),
    Mode.READY: (PX4Main.AUTO, PX4Auto.READY),
    Mode.TAKEOFF: (PX4Main.AUTO, PX4Auto.TAKEOFF),
    Mode.HOLD: (PX4Main.AUTO, PX4Auto.LOITER),
    Mode.GUIDED: (PX4Main.AUTO, PX4Auto.LOITER),
    Mode.MISSION: (PX4Main.AUTO, PX4Auto.MISSION),
    Mode.RTL: (PX4Main.AUTO, PX4Auto.RTL),
    Mode.LAND: (PX4Main.AUTO, PX4Auto.LAND),
}

_COPTER_ENCODE: dict[Mode, int] = {
    Mode.MANUAL: CopterMode.STABILIZE,
    Mode.STABILIZED: CopterMode.STABILIZE,
    Mode.ALTCTL: CopterMode.ALT_HOLD,
    Mode.POSCTL: CopterMode.POSHOLD,
    Mode.HOLD: CopterMode.LOITER,
    Mode.GUIDED: CopterMode.GUIDED,
    Mode.TAKEOFF: CopterMode.GUIDED,
    Mode.OFFBOARD: CopterMode.GUIDED,
    Mode.READY: CopterMode.GUIDED,
    Mode.MISSION: CopterMode.AUTO,
    Mode.RTL: CopterMode.RTL,
    Mode.LAND: CopterMode.LAND,
}

_COPTER_DECODE: dict[int, Mode] = {
    CopterMode.STABILIZE: Mode.STABILIZED,
    CopterMode.ACRO: Mode.STABILIZED,
    CopterMode.ALT_HOLD: Mode.ALTCTL,
    CopterMode.AUTO: Mode.MISSION,
    CopterMode.GUIDED: Mode.GUIDED,
    CopterMode.LOITER: Mode.HOLD,
    CopterMode.RTL: Mode.RTL,
    CopterMode.SMART_RTL: Mode.RTL,
    CopterMode.LAND: Mode.LAND,
    CopterMode.BRAKE: Mode.HOLD,
    CopterMode.POSHOLD: Mode.POSCTL,
}

_MANUAL_MODES = {Mode.MANUAL, Mode.STABILIZED, Mode.ALTCTL, Mode.POSCTL}


@dataclass(frozen=True)
class Flavour:
    """One autopilot's conventions on the wire."""

    name: str  # "px4" or "ardupilot"
    autopilot: int  # HEARTBEAT.autopilot
    mission_home_at_seq0: bool

    @property
    def is_px4(self) -> bool:
        return self.name == "px4"

    def custom_mode(self, mode: Mode) -> int:
        """HEARTBEAT ``custom_mode`` for ``mode``."""
        if self.is_px4:
            main, sub = _PX4_ENCODE[mode]
            return (int(main) << 16) | (int(sub) << 24)
        return int(_COPTER_ENCODE[mode])

    def base_mode(self, mode: Mode, armed: bool) -> int:
        """HEARTBEAT ``base_mode`` flags for ``mode``."""
        flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if armed:
            flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if mode in _MANUAL_MODES:
            flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        flags |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        if mode not in (Mode.MANUAL, Mode.STABILIZED, Mode.ALTCTL):
            flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if mode in (Mode.MISSION, Mode.RTL, Mode.LAND, Mode.TAKEOFF, Mode.HOLD, Mode.READY):
            flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        return flags

    def decode_set_mode(
        self, base_mode: float, custom_main: float, custom_sub: float
    ) -> Mode | None:
        """The mode asked for by MAV_CMD_DO_SET_MODE (params 1..3); None if not one we fly."""
        if not int(base_mode) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None
        if self.is_px4:
            main, sub = int(custom_main), int(custom_sub)
            for mode, (m, s) in _PX4_ENCODE.items():
                if mode is Mode.GUIDED:
                    continue
                if m == main and (main != PX4Main.AUTO or s == sub):
                    return mode
            return None
        return _COPTER_DECODE.get(int(custom_main))

    def mode_name(self, mode: Mode) -> str:
        """The name the real autopilot would show (for STATUSTEXT and truth files)."""
        if self.is_px4:
            main, sub = _PX4_ENCODE[mode]
            return f"AUTO.{PX4Auto(sub).name}" if main == PX4Main.AUTO else PX4Main(main).name
        return CopterMode(_COPTER_ENCODE[mode]).name


PX4 = Flavour("px4", mavlink.MAV_AUTOPILOT_PX4, mission_home_at_seq0=False)
ARDUPILOT = Flavour("ardupilot", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mission_home_at_seq0=True)
FLAVOURS = {"px4": PX4, "ardupilot": ARDUPILOT}


def flavour(name: str) -> Flavour:
    """The :class:`Flavour` called ``name`` ("px4" or "ardupilot")."""
    try:
        return FLAVOURS[name.lower()]
    except KeyError:
        raise ValueError(f"autopilot must be one of {sorted(FLAVOURS)}, not {name!r}") from None
