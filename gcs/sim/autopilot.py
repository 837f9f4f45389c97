"""The simulated autopilot: modes, commands and mission execution over the airframe model.

:class:`Autopilot` is what a PX4 or ArduPilot Copter does between the MAVLink link and the motors,
reduced to what a ground station can observe: it accepts or refuses commands (returning the
MAV_RESULT it would ACK with), flies its modes by commanding velocities to
:class:`~gcs.sim.model.Multicopter`, runs the uploaded mission item by item, auto-disarms, and
falls back to RTL on low battery. It does no I/O and reads no clock: the endpoint calls
:meth:`Autopilot.step` with an explicit ``dt_s`` and sends what :meth:`Autopilot.pop_events`
returns (STATUSTEXT, MISSION_ITEM_REACHED, MISSION_CURRENT, HOME_POSITION).

Positions are in the ENU frame of the vehicle's first home (``origin``); the ground is flat at
``up = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.autopilot import Autopilot as Firmware
from gcs.autopilot import Mode
from gcs.core.trajectory import GeodeticOrigin
from gcs.sim.mission import NAV_COMMANDS, MissionItem, item_target_enu_m
from gcs.sim.model import Environment, Limits, Multicopter, velocity_towards
from gcs.sim.params import default_params, settings_from_params

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FAILED = mavlink.MAV_RESULT_FAILED

#: MAV_CMD_COMPONENT_ARM_DISARM param2 that forces arming/disarming.
FORCE_MAGIC = 21196.0
#: Stick deflection (of full scale) below which a stick counts as centred.
_STICK_DEADZONE = 0.05

SEV_INFO = mavlink.MAV_SEVERITY_INFO
SEV_WARNING = mavlink.MAV_SEVERITY_WARNING
SEV_CRITICAL = mavlink.MAV_SEVERITY_CRITICAL


@dataclass(frozen=True)
class Event:
    """Something the link should tell the ground station about now.

    ``kind`` is "text" (``severity``, ``text``), "reached" (``seq``), "current", "home",
    "mode" or "landed".
    """

    kind: str
    seq: int = 0
    severity: int = SEV_INFO
    text: str = ""


@dataclass(frozen=True)
class TrueState:
    """Ground truth of one simulated vehicle.

    ``enu_m`` is in the frame of the vehicle's first home; ``alt_m`` is AMSL.
    """

    t_s: float
    system_id: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    enu_m: np.ndarray
    velocity_enu_m_s: np.ndarray
    mode: str
    armed: bool
    in_air: bool
    battery_remaining: float


class Autopilot:
    """One simulated vehicle's flight logic.

    Parameters
    ----------
    firmware : gcs.autopilot.Autopilot
        The autopilot imitated (PX4 or ArduPilot conventions).
    system_id : int
        MAVLink system id (also the ``MAV_SYS_ID`` / ``SYSID_THISMAV`` parameter).
    home : GeodeticOrigin
        Where the vehicle stands at boot (lat/lon degrees, AMSL metres); origin of its ENU frame.
    rng : numpy.random.Generator
        Noise source.
    environment : Environment, optional
        Wind and GPS noise.
    ready_after_s : float
        Simulated seconds after boot until the vehicle is armable (estimator converged).
    """

    def __init__(
        self,
        firmware: Firmware,
        system_id: int,
        home: GeodeticOrigin,
        rng: np.random.Generator,
        *,
        environment: Environment | None = None,
        ready_after_s: float = 3.0,
    ):
        self.firmware = firmware
        self.system_id = system_id
        self.origin = home
        self.rng = rng
        self.params = default_params(firmware, system_id)
        self.settings = settings_from_params(firmware, self.params)
        self.body = Multicopter(rng, limits=self._limits(), environment=environment)
        self.ready_after_s = ready_after_s
        self.mode = firmware.boot_mode
        self.armed = False
        self.home_enu_m = np.zeros(3)
        self.missions: dict[int, list[MissionItem]] = {
            mavlink.MAV_MISSION_TYPE_MISSION: [],
            mavlink.MAV_MISSION_TYPE_FENCE: [],
            mavlink.MAV_MISSION_TYPE_RALLY: [],
        }
        self.mission_current = 0
        self.mission_finished = False
        self.mission_speed_m_s: float | None = None
        #: Pilot / offboard input older than this (and half of it for offboard) counts as lost,
        #: simulated s. The fleet scales it with the speedup: clients send at wall-clock rates.
        self.manual_timeout_s = 1.0
        self.failsafe_low_battery = False
        #: Fault: refuse the next switch to mission mode once (as PX4 sometimes does right
        #: after an upload).
        self.deny_next_mission_start = False
        self._events: list[Event] = []
        self._target_enu_m: np.ndarray | None = None
        self._target_speed_m_s: float | None = None
        self._rtl_phase = ""
        self._rtl_alt = 0.0
        self._item_phase = ""
        self._item_timer_s = 0.0
        self._item_target: np.ndarray | None = None
        self._item_start = np.zeros(3)
        self._manual = (0.0, 0.0, 0.5, 0.0)
        self._manual_t_s = -math.inf
        self._manual_hold: np.ndarray | None = None
        self._offboard_vel: np.ndarray | None = None
        self._offboard_pos: np.ndarray | None = None
        self._offboard_t_s = -math.inf
        self._landed_since_s = 0.0
        self._took_off_since_arm = False
        self._was_landed = True
        self._low_battery_warned = False

    # --- state --------------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Simulated seconds since boot."""
        return self.body.t_s

    @property
    def ready(self) -> bool:
        """Estimator converged (armable unless something else forbids it)."""
        return self.t_s >= self.ready_after_s

    @property
    def in_air(self) -> bool:
        return not self.body.landed

    @property
    def mission(self) -> list[MissionItem]:
        return self.missions[mavlink.MAV_MISSION_TYPE_MISSION]

    def landed_state(self) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        if self.body.landed:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        vz = self.body.vel_enu_m_s[2]
        if self.body.pos_enu_m[2] < 1.0 and vz > 0.2:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if self.mode is Mode.LAND or (self.mode is Mode.RTL and self._rtl_phase == "land"):
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def geodetic(self, enu_m: np.ndarray) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m AMSL) of a point in this vehicle's ENU frame."""
        o = self.origin
        lat, lon, alt = pymap3d.enu2geodetic(
            float(enu_m[0]), float(enu_m[1]), float(enu_m[2]), o.lat_deg, o.lon_deg, o.alt_m
        )
        return float(lat), float(lon), float(alt)

    def true_state(self) -> TrueState:
        """Exact state (no sensor noise)."""
        lat, lon, alt = self.geodetic(self.body.pos_enu_m)
        return TrueState(
            t_s=self.t_s,
            system_id=self.system_id,
            lat_deg=lat,
            lon_deg=lon,
            alt_m=alt,
            enu_m=self.body.pos_enu_m.copy(),
            velocity_enu_m_s=self.body.vel_enu_m_s.copy(),
            mode=self.firmware.mode_name(self.mode),
            armed=self.armed,
            in_air=self.in_air,
            battery_remaining=self.body.battery_remaining,
        )

    def pop_events(self) -> list[Event]:
        """Events since the last call, oldest first."""
        events, self._events = self._events, []
        return events

    def _text(self, text: str, severity: int = SEV_INFO) -> None:
        self._events.append(Event("text", severity=severity, text=text))

    # --- parameters ---------------------------------------------------------------------------
    def _limits(self) -> Limits:
        s = self.settings
        return Limits(
            speed_h_m_s=max(s.speed_h_m_s, s.manual_speed_h_m_s),
            cruise_h_m_s=s.cruise_h_m_s,
            speed_up_m_s=s.speed_up_m_s,
            speed_down_m_s=s.speed_down_m_s,
            accel_h_m_s2=s.accel_h_m_s2,
            accel_v_m_s2=max(s.accel_h_m_s2, 3.0),
            land_speed_m_s=s.land_speed_m_s,
        )

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter; False if there is no such parameter."""
        if name not in self.params:
            return False
        kind = self.params[name][1]
        self.params[name] = (int(value) if kind == mavlink.MAV_PARAM_TYPE_INT32 else value, kind)
        self.settings = settings_from_params(self.firmware, self.params)
        self.body.limits = self._limits()
        return True

    # --- commands -----------------------------------------------------------------------------
    def arm(self, *, force: bool = False) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM(1): refused until ready, on low battery, in some modes."""
        if self.armed:
            return ACCEPTED
        if not force:
            if not self.ready:
                self._text("Arming denied: system not ready (estimator)", SEV_CRITICAL)
                return TEMPORARILY_REJECTED
            if self.body.battery_remaining < self.settings.low_battery_fraction:
                self._text("Arming denied: low battery", SEV_CRITICAL)
                return DENIED
            if self.mode in self.firmware.unarmable_modes:
                self._text("Arm: Mode not armable", SEV_CRITICAL)
                return FAILED
        self.armed = True
        self._landed_since_s = self.t_s
        self._took_off_since_arm = False
        if self.body.landed:
            self.home_enu_m = self.body.pos_enu_m.copy()
            self._events.append(Event("home"))
        self._text("Armed by external command")
        self._events.append(Event("mode"))
        return ACCEPTED

    def disarm(self, *, force: bool = False) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM(0): refused in the air unless forced."""
        if not self.armed:
            return ACCEPTED
        if self.in_air and not force:
            self._text("Disarming denied: not landed", SEV_CRITICAL)
            return DENIED
        self._disarm("Disarmed by external command")
        return ACCEPTED

    def _disarm(self, why: str) -> None:
        self.armed = False
        self._text(why)
        self._events.append(Event("mode"))

    def set_mode(self, mode: Mode) -> int:
        """MAV_CMD_DO_SET_MODE / mode switch; ACCEPTED or DENIED."""
        if mode is Mode.MISSION:
            return self.start_mission()
        if mode is Mode.OFFBOARD and self.t_s - self._offboard_t_s > 0.5 * self.manual_timeout_s:
            self._text("Switching to Offboard is currently not available", SEV_CRITICAL)
            return DENIED
        if mode in (Mode.TAKEOFF,):
            return self.takeoff(None)
        if mode is Mode.RTL:
            return self.rtl()
        if mode is Mode.LAND:
            return self.land()
        self._enter(mode)
        return ACCEPTED

    def _enter(self, mode: Mode) -> None:
        if mode is not self.mode:
            self.mode = mode
            self._events.append(Event("mode"))
        self._target_speed_m_s = None
        if mode in (Mode.HOLD, Mode.GUIDED, Mode.READY):
            self._target_enu_m = self._stopping_point()
        elif mode in (Mode.POSCTL, Mode.ALTCTL, Mode.MANUAL, Mode.STABILIZED):
            self._manual_hold = None
        if mode is Mode.RTL:
            self._rtl_phase = "climb"
        elif mode is Mode.LAND:
            self._target_enu_m = self._stopping_point()

    def _stopping_point(self) -> np.ndarray:
        p, v = self.body.pos_enu_m, self.body.vel_enu_m_s
        a = max(self.settings.accel_h_m_s2, 0.5)
        stop = p.copy()
        stop[:2] += v[:2] * float(np.hypot(*v[:2])) / (2 * a)
        stop[2] = max(0.0, p[2] + v[2] * abs(v[2]) / (2 * 3.0))
        return stop

    def hold(self) -> int:
        """Hold position (PX4 AUTO.LOITER, ArduPilot LOITER)."""
        self._enter(Mode.HOLD)
        return ACCEPTED

    def takeoff(self, param7_m: float | None) -> int:
        """MAV_CMD_NAV_TAKEOFF with ``param7_m`` as each autopilot reads it.

        PX4 reads param7 as AMSL metres (NaN/None: ``MIS_TAKEOFF_ALT`` above home, never lower)
        and switches to AUTO.TAKEOFF even when disarmed (it lifts off once armed). ArduPilot
        reads it as metres above home and needs GUIDED and armed.
        """
        s = self.settings
        fw = self.firmware
        given = param7_m is not None and math.isfinite(param7_m)
        if fw.takeoff_needs_guided:
            if self.mode is not Mode.GUIDED or not self.armed or self.in_air:
                self._text("Takeoff: not armed, not in GUIDED or already flying", SEV_WARNING)
                return fw.refused
        if fw.takeoff_alt_is_amsl:
            floor = self.home_enu_m[2] + s.takeoff_alt_m
            up = param7_m - self.origin.alt_m if given else floor  # type: ignore[operator]
            if up < floor:
                self._text(f"Using minimum takeoff altitude: {s.takeoff_alt_m:.2f} m",
                           SEV_WARNING)
                up = floor
        else:
            up = self.home_enu_m[2] + (param7_m if given else s.takeoff_alt_m)
        if not fw.takeoff_needs_guided:
            if self.in_air and self.mode is not Mode.TAKEOFF:
                return fw.refused
            self._enter(Mode.TAKEOFF)
        here = self.body.pos_enu_m
        self._target_enu_m = np.array([here[0], here[1], max(up, 0.5)])
        self._text(f"Takeoff to {self._target_enu_m[2]:.1f} m above home")
        return ACCEPTED

    def land(self) -> int:
        """MAV_CMD_NAV_LAND: descend where the vehicle is."""
        self._enter(Mode.LAND)
        return ACCEPTED

    def rtl(self) -> int:
        """MAV_CMD_NAV_RETURN_TO_LAUNCH."""
        if not self.in_air and not self.armed:
            return self.firmware.refused
        self._enter(Mode.RTL)
        self._text("RTL: start return")
        return ACCEPTED

    def start_mission(self, first: int | None = None) -> int:
        """Switch to mission mode (MAV_CMD_MISSION_START or DO_SET_MODE AUTO.MISSION / AUTO)."""
        items = self.mission
        if not items or (self.firmware.home_at_seq0 and len(items) < 2):
            self._text("Mission rejected: no mission available", SEV_CRITICAL)
            return DENIED
        if self.deny_next_mission_start:
            self.deny_next_mission_start = False
            self._text("Switching to Mission is currently not available", SEV_CRITICAL)
            return DENIED
        if first is not None:
            if not 0 <= first < len(items):
                return DENIED
            self._set_current(first)
        elif self.mission_finished:
            self._set_current(0)
        if self.firmware.home_at_seq0 and self.mission_current == 0:
            self._set_current(1)
        self.mission_finished = False
        if self.mode is not Mode.MISSION:
            self.mode = Mode.MISSION
            self._events.append(Event("mode"))
        self._item_phase = ""
        return ACCEPTED

    def set_mission_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / MAV_CMD_DO_SET_MISSION_CURRENT; False if out of range."""
        if not 0 <= seq < max(len(self.mission), 1):
            return False
        self._set_current(seq)
        self.mission_finished = False
        self._item_phase = ""
        return True

    def _set_current(self, seq: int) -> None:
        if seq != self.mission_current:
            self.mission_current = seq
        self._events.append(Event("current"))

    def set_mission(self, mission_type: int, items: list[MissionItem]) -> None:
        """Replace the stored items of one type (after a completed upload)."""
        if mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            if self.firmware.home_at_seq0 and items:
                # ArduPilot keeps home in item 0 and overwrites whatever was uploaded there.
                items = [self._home_item(), *items[1:]]
            self.missions[mission_type] = list(items)
            self.mission_current = 0
            self.mission_finished = False
            self._item_phase = ""
            self.mission_speed_m_s = None
            if self.mode is Mode.MISSION:
                self._enter(self.firmware.goto_mode)
            self._events.append(Event("current"))
        else:
            self.missions[mission_type] = list(items)

    def clear_mission(self, mission_type: int) -> None:
        """MISSION_CLEAR_ALL for one type."""
        self.set_mission(mission_type, [])

    def _home_item(self) -> MissionItem:
        # ArduPilot reports home as item 0 in frame 0 (GLOBAL, AMSL) even over MISSION_ITEM_INT.
        lat, lon, alt = self.geodetic(self.home_enu_m)
        return MissionItem(
            0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1,
            0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), alt,
        )  # fmt: skip

    def mission_for_download(self, mission_type: int) -> list[MissionItem]:
        """Items as a download returns them (ArduPilot: home in item 0)."""
        items = self.missions[mission_type]
        if (
            mission_type == mavlink.MAV_MISSION_TYPE_MISSION
            and self.firmware.home_at_seq0
        ):
            return [self._home_item(), *items[1:]]
        return items

    def reposition(self, lat_deg: float, lon_deg: float, alt_amsl_m: float,
                   speed_m_s: float | None = None) -> int:
        """MAV_CMD_DO_REPOSITION / goto: fly to a point and hold there."""
        if not self.armed or not self.in_air:
            return self.firmware.refused
        here = self.body.pos_enu_m
        if math.isfinite(lat_deg) and math.isfinite(lon_deg):
            e, n, _ = pymap3d.geodetic2enu(
                lat_deg, lon_deg, self.origin.alt_m,
                self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_m,
            )  # fmt: skip
        else:
            e, n = here[0], here[1]
        up = alt_amsl_m - self.origin.alt_m if math.isfinite(alt_amsl_m) else here[2]
        self._enter(self.firmware.goto_mode)
        self._target_enu_m = np.array([float(e), float(n), max(float(up), 0.5)])
        if speed_m_s is not None and speed_m_s > 0:
            self._target_speed_m_s = speed_m_s
        return ACCEPTED

    def change_speed(self, speed_m_s: float) -> int:
        """MAV_CMD_DO_CHANGE_SPEED: horizontal speed for the current and later legs."""
        if not math.isfinite(speed_m_s) or speed_m_s == 0:
            return DENIED
        if speed_m_s < 0:
            return ACCEPTED  # -1: no change
        self.mission_speed_m_s = min(speed_m_s, self.settings.speed_h_m_s)
        self._target_speed_m_s = self.mission_speed_m_s
        return ACCEPTED

    def manual_input(self, x: float, y: float, z: float, r: float) -> None:
        """MANUAL_CONTROL, normalised: x forward, y right, r yaw in [-1, 1]; z throttle 0..1."""
        self._manual = (x, y, z, r)
        self._manual_t_s = self.t_s

    def offboard_setpoint(self, *, velocity_enu_m_s=None, position_enu_m=None) -> None:
        """SET_POSITION_TARGET_LOCAL_NED in OFFBOARD (PX4) / GUIDED (ArduPilot)."""
        self._offboard_t_s = self.t_s
        self._offboard_vel = None if velocity_enu_m_s is None else np.asarray(velocity_enu_m_s)
        self._offboard_pos = None if position_enu_m is None else np.asarray(position_enu_m)
        if self.firmware.setpoint_mode is Mode.GUIDED and self.mode is Mode.GUIDED and self.in_air:
            if self._offboard_pos is not None:
                self._target_enu_m = self._offboard_pos.copy()

    def low_battery(self) -> None:
        """Fault: the battery reads almost empty from now on."""
        self.body.battery_remaining = min(
            self.body.battery_remaining, 0.8 * self.settings.low_battery_fraction
        )

    # --- stepping ------------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance ``dt_s`` simulated seconds (call with dt <= 0.05 s)."""
        vel_cmd, yaw_cmd = self._guidance(dt_s)
        self.body.step(dt_s, vel_cmd, yaw_cmd_rad=yaw_cmd, armed=self.armed)
        self._after_step()

    def _after_step(self) -> None:
        landed = self.body.landed
        if landed != self._was_landed:
            self._was_landed = landed
            self._events.append(Event("landed"))
            if landed:
                self._landed_since_s = self.t_s
                self._text("Landing detected")
                self._on_touchdown()
            else:
                self._took_off_since_arm = True
                self._text("Takeoff detected")
        if self.armed and landed:
            wait = (
                self.settings.disarm_after_land_s
                if self._took_off_since_arm
                else self.settings.disarm_preflight_s
            )
            if self.t_s - self._landed_since_s >= wait and not self._wants_liftoff():
                self._disarm("Disarmed by auto disarm on land" if self._took_off_since_arm
                             else "Disarmed by auto preflight disarming")
        self._check_battery()

    def _wants_liftoff(self) -> bool:
        if self.mode is Mode.TAKEOFF:
            return True
        if self.mode in (Mode.GUIDED, Mode.HOLD) and self._target_enu_m is not None:
            return bool(self._target_enu_m[2] >= 0.3)
        if self.mode is Mode.MISSION and not self.mission_finished:
            return self._current_item_flies_up()
        if self.mode is Mode.POSCTL or self.mode is Mode.ALTCTL:
            return self._manual[2] > 0.5 + _STICK_DEADZONE
        return False

    def _current_item_flies_up(self) -> bool:
        items = self.mission
        return 0 <= self.mission_current < len(items) and items[self.mission_current].command in (
            NAV_COMMANDS - {mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH}
        )

    def _on_touchdown(self) -> None:
        if self.mode is Mode.LAND or self.mode is Mode.RTL:
            self._rtl_phase = ""  # both autopilots stay in RTL / LAND once down, and disarm

    def _check_battery(self) -> None:
        s = self.settings
        if self.body.battery_remaining >= s.low_battery_fraction or self._low_battery_warned:
            return
        self._low_battery_warned = True
        self.failsafe_low_battery = True
        if self.in_air and s.low_battery_rtl and self.mode not in (Mode.RTL, Mode.LAND):
            self._text("Low battery level! Failsafe: returning to launch", SEV_CRITICAL)
            self._enter(Mode.RTL)
        else:
            self._text("Low battery level!", SEV_WARNING)

    # --- guidance: what velocity each mode asks for --------------------------------------------
    def _guidance(self, dt_s: float) -> tuple[np.ndarray, float | None]:
        if not self.armed:
            return np.zeros(3), None
        mode = self.mode
        pos = self.body.pos_enu_m
        if mode in (Mode.HOLD, Mode.GUIDED, Mode.READY, Mode.TAKEOFF):
            target = self._target_enu_m if self._target_enu_m is not None else pos.copy()
            if self.body.landed and target[2] < 0.3:
                return np.zeros(3), None
            if mode is Mode.TAKEOFF and abs(pos[2] - target[2]) < 0.3:
                self._text("Takeoff complete, holding")
                if self.firmware.holds_after_takeoff:
                    self._enter(Mode.HOLD)
                    self._target_enu_m = target
            return self._fly_to(target), self._yaw_towards(target)
        if mode is Mode.LAND:
            return self._land_velocity(), None
        if mode is Mode.RTL:
            return self._rtl_velocity()
        if mode is Mode.MISSION:
            return self._mission_velocity(dt_s)
        if mode in (Mode.POSCTL, Mode.ALTCTL, Mode.MANUAL, Mode.STABILIZED):
            return self._manual_velocity(dt_s)
        if mode is Mode.OFFBOARD:
            if self.t_s - self._offboard_t_s > 0.5 * self.manual_timeout_s:
                self._text("Offboard setpoints lost: holding", SEV_WARNING)
                self._enter(Mode.HOLD)
                return np.zeros(3), None
            if self._offboard_pos is not None:
                return self._fly_to(self._offboard_pos), None
            return (self._offboard_vel if self._offboard_vel is not None else np.zeros(3)), None
        return np.zeros(3), None

    def _fly_to(
        self, target: np.ndarray, speed_m_s: float | None = None, pass_speed_m_s: float = 0.0
    ) -> np.ndarray:
        speed = speed_m_s or self._target_speed_m_s or self.settings.cruise_h_m_s
        return velocity_towards(
            self.body.pos_enu_m, target, speed_h_m_s=speed, limits=self.body.limits,
            pass_speed_m_s=min(pass_speed_m_s, speed),
        )  # fmt: skip

    def _pass_speed(self, target: np.ndarray, speed_m_s: float) -> float:
        """Speed to fly through the current waypoint at: the cosine of the turn onto the next
        leg times the speed (0 for turns of 90 degrees or more, or when nothing follows)."""
        items = self.mission
        prev = self._item_start
        for nxt in items[self.mission_current + 1:]:
            if nxt.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and nxt.param2 > 0:
                speed_m_s = min(speed_m_s, nxt.param2)
                continue
            if nxt.command not in (mavlink.MAV_CMD_NAV_WAYPOINT,):
                return 0.0
            after = item_target_enu_m(nxt, self.origin, target)
            a, b = (target - prev)[:2], (after - target)[:2]
            na, nb = float(np.hypot(*a)), float(np.hypot(*b))
            if na < 0.5 or nb < 0.5:
                return 0.0
            return max(0.0, float(a @ b) / (na * nb)) * speed_m_s
        return 0.0

    def _yaw_towards(self, target: np.ndarray) -> float | None:
        d = target[:2] - self.body.pos_enu_m[:2]
        if float(np.hypot(*d)) < 2.0:
            return None
        return math.atan2(d[0], d[1])  # compass heading: east over north

    def _land_velocity(self) -> np.ndarray:
        pos = self.body.pos_enu_m
        s = self.settings
        if self._target_enu_m is None:
            self._target_enu_m = pos.copy()
        v = np.zeros(3)
        v[:2] = (self._target_enu_m[:2] - pos[:2]) * 1.0
        v[2] = -(s.speed_down_m_s if pos[2] - self.home_enu_m[2] > 10.0 else s.land_speed_m_s)
        return v

    def _rtl_velocity(self) -> tuple[np.ndarray, float | None]:
        pos = self.body.pos_enu_m
        s = self.settings
        home = self.home_enu_m
        if self.body.landed:
            return np.zeros(3), None
        return_up = max(home[2] + s.rtl_alt_m, pos[2])
        if self._rtl_phase == "climb":
            if pos[2] >= home[2] + s.rtl_alt_m - 0.5 or float(np.hypot(*(pos[:2] - home[:2]))) < 1:
                self._rtl_phase = "return"
                self._rtl_alt = max(pos[2], home[2] + s.rtl_alt_m)
                if float(np.hypot(*(pos[:2] - home[:2]))) < 1:
                    self._rtl_alt = pos[2]
            else:
                return self._fly_to(np.array([pos[0], pos[1], return_up])), None
        if self._rtl_phase == "return":
            target = np.array([home[0], home[1], self._rtl_alt])
            if float(np.hypot(*(pos[:2] - home[:2]))) < 0.5:
                self._rtl_phase = "land"
                self._target_enu_m = target
                self._text("RTL: landing")
            else:
                return self._fly_to(target), self._yaw_towards(target)
        self._rtl_phase = "land"
        if self._target_enu_m is None:
            self._target_enu_m = home.copy()
        return self._land_velocity(), None

    def _manual_velocity(self, dt_s: float) -> tuple[np.ndarray, float | None]:
        x, y, z, r = self._manual
        if self.t_s - self._manual_t_s > self.manual_timeout_s:
            x, y, z, r = 0.0, 0.0, 0.5, 0.0  # no pilot input: sticks taken as centred

        def dz(v: float) -> float:
            return 0.0 if abs(v) < _STICK_DEADZONE else v

        x, y, r, thr = dz(x), dz(y), dz(r), dz(z - 0.5) * 2.0
        s = self.settings
        yaw = self.body.yaw_rad
        c, sn = math.cos(yaw), math.sin(yaw)
        v = np.zeros(3)
        speed = s.manual_speed_h_m_s
        v[0] = (x * sn + y * c) * speed  # east
        v[1] = (x * c - y * sn) * speed  # north
        v[2] = thr * (s.speed_up_m_s if thr > 0 else s.speed_down_m_s)
        yaw_cmd = None
        if r != 0.0:
            yaw_cmd = yaw + r * self.body.limits.yaw_rate_rad_s * max(dt_s, 0.02) * 2.0
        if self.body.landed:
            return (np.array([0.0, 0.0, v[2]]) if v[2] > 0 else np.zeros(3)), None
        pos = self.body.pos_enu_m
        if self.mode is Mode.POSCTL:
            if x == 0.0 and y == 0.0 and thr == 0.0:
                if self._manual_hold is None:
                    self._manual_hold = self._stopping_point()
                return self._fly_to(self._manual_hold, s.manual_speed_h_m_s), yaw_cmd
            self._manual_hold = None
        elif thr == 0.0:
            if self._manual_hold is None:
                self._manual_hold = self._stopping_point()
            v[2] = (self._manual_hold[2] - pos[2]) * 1.0
        else:
            self._manual_hold = None
        return v, yaw_cmd

    # --- mission -------------------------------------------------------------------------------
    def _mission_velocity(self, dt_s: float) -> tuple[np.ndarray, float | None]:
        items = self.mission
        pos = self.body.pos_enu_m
        s = self.settings
        if self.mission_finished or not 0 <= self.mission_current < len(items):
            if not self.mission_finished and items:
                self._finish_mission()
            if self.body.landed:
                return np.zeros(3), None
            if self._target_enu_m is None:
                self._target_enu_m = self._stopping_point()
            return self._fly_to(self._target_enu_m), None
        item = items[self.mission_current]
        cmd = item.command
        speed = self.mission_speed_m_s or s.cruise_h_m_s
        if self._item_phase == "":
            self._item_phase = "go"
            self._item_timer_s = 0.0
            self._item_target = item_target_enu_m(item, self.origin, pos)
            self._item_start = pos.copy()
            if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
                self._item_target[:2] = pos[:2]
            if cmd == mavlink.MAV_CMD_NAV_LAND and item.x == 0 and item.y == 0:
                self._item_target[2] = pos[2]
            if cmd in (mavlink.MAV_CMD_NAV_DELAY, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH):
                self._item_target = self._stopping_point()
            if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._rtl_phase = "climb"
        target = self._item_target
        assert target is not None

        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if item.param2 > 0:
                self.mission_speed_m_s = min(item.param2, s.speed_h_m_s)
            return self._complete_item(pos)
        if cmd not in NAV_COMMANDS:
            return self._complete_item(pos)  # DO_/CONDITION_ items: take effect at once
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            if pos[2] >= target[2] - s.alt_acceptance_m:
                return self._complete_item(pos)
            return self._fly_to(target, speed), None
        if cmd == mavlink.MAV_CMD_NAV_DELAY:
            self._item_timer_s += dt_s
            if self._item_timer_s >= max(item.param1, 0.0):
                return self._complete_item(pos)
            return self._fly_to(target), None
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self.body.landed and self._rtl_phase == "land":
                return self._complete_item(pos)
            if self.body.landed:
                return np.zeros(3), None
            return self._rtl_velocity()
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            if self._item_phase == "go":
                if float(np.hypot(*(target[:2] - pos[:2]))) <= 0.5:
                    self._item_phase = "descend"
                    self._target_enu_m = target.copy()
                else:
                    return self._fly_to(np.array([target[0], target[1], pos[2]]), speed), (
                        self._yaw_towards(target))
            if self.body.landed:
                return self._complete_item(pos)
            return self._land_velocity(), None
        # Waypoint-like items: go there, then hold for the item's time.
        if self._item_phase == "go":
            radius = s.acceptance_radius_m
            if cmd == mavlink.MAV_CMD_NAV_WAYPOINT and item.param2 > 0:
                radius = item.param2
            hold_s = item.param1 if cmd in (mavlink.MAV_CMD_NAV_WAYPOINT,
                                            mavlink.MAV_CMD_NAV_LOITER_TIME) else 0.0
            if cmd == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
                hold_s = math.inf
            d_h = float(np.hypot(*(target[:2] - pos[:2])))
            if d_h <= radius and abs(target[2] - pos[2]) <= max(s.alt_acceptance_m, 0.3):
                if hold_s > 0:
                    self._item_phase = "hold"
                    self._item_timer_s = hold_s
                else:
                    return self._complete_item(pos)
            else:
                pass_speed = 0.0 if hold_s > 0 else self._pass_speed(target, speed)
                return self._fly_to(target, speed, pass_speed), self._yaw_towards(target)
        if self._item_phase == "hold":
            self._item_timer_s -= dt_s
            if self._item_timer_s <= 0:
                return self._complete_item(pos)
            return self._fly_to(target, speed), None
        return np.zeros(3), None

    def _complete_item(self, pos: np.ndarray) -> tuple[np.ndarray, float | None]:
        seq = self.mission_current
        self._events.append(Event("reached", seq=seq))
        self._item_phase = ""
        if seq + 1 >= len(self.mission):
            self._finish_mission()
        else:
            self._set_current(seq + 1)
        self._target_enu_m = pos.copy() if self.in_air else None
        return self._fly_to(pos) if self.in_air else np.zeros(3), None

    def _finish_mission(self) -> None:
        self.mission_finished = True
        self._text("Mission finished" + (", loitering" if self.in_air else ""))
        self._target_enu_m = self._stopping_point()
        self._events.append(Event("current"))
