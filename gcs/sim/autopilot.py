"""The simulated autopilot: state, modes and commands over the airframe model.

:class:`SimAutopilot` is what a PX4 or ArduPilot Copter does between the MAVLink link and the
motors, reduced to what a ground station can observe: it accepts or refuses commands (returning
the MAV_RESULT it would ACK with), flies its modes by commanding velocities to
:class:`~gcs.sim.model.Multicopter`, auto-disarms, and falls back to RTL on low battery. How each
autopilot differs comes from its :class:`gcs.autopilot.Autopilot` (``firmware``). The parts
live apart: the mission (:mod:`gcs.sim.executor`), return to launch and the sticks
(:mod:`gcs.sim.guidance`), streamed setpoints (:mod:`gcs.sim.setpoints`).

It does no I/O and reads no clock: the link calls :meth:`SimAutopilot.step` with an explicit
``dt_s`` and sends what :meth:`SimAutopilot.pop_events` returns.

Positions are in the ENU frame of the vehicle's first home (``origin``); the ground is flat at
``up = 0``.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.autopilot import (
    MAV_LANDED_STATE,
    MAV_MISSION_TYPE,
    MAV_PARAM_TYPE,
    MAV_RESULT,
    MAV_SEVERITY,
    Mode,
)
from gcs.autopilot import Autopilot as Firmware
from gcs.core.profile import VehicleProfile
from gcs.core.trajectory import GeodeticOrigin
from gcs.sim.events import Event, EventKind, TrueState
from gcs.sim.executor import MissionExecutor
from gcs.sim.guidance import ReturnToLaunch, Sticks
from gcs.sim.mission import MissionItem
from gcs.sim.model import GRAVITY_M_S2, Environment, Limits, Multicopter, velocity_towards
from gcs.sim.params import default_params, settings_from_params
from gcs.sim.setpoints import SetpointFollower

ACCEPTED = MAV_RESULT.ACCEPTED
TEMPORARILY_REJECTED = MAV_RESULT.TEMPORARILY_REJECTED
DENIED = MAV_RESULT.DENIED
UNSUPPORTED = MAV_RESULT.UNSUPPORTED
FAILED = MAV_RESULT.FAILED

#: MAV_CMD_COMPONENT_ARM_DISARM param2 that forces arming/disarming.
FORCE_MAGIC = 21196.0

SEV_INFO = MAV_SEVERITY.INFO
SEV_WARNING = MAV_SEVERITY.WARNING
SEV_CRITICAL = MAV_SEVERITY.CRITICAL

Command = tuple[np.ndarray, float | None]

#: Modes that hold (or fly to) :attr:`SimAutopilot.target_enu_m`.
_POINT_MODES = (Mode.HOLD, Mode.GUIDED, Mode.READY, Mode.TAKEOFF)
_STICK_MODES = (Mode.POSCTL, Mode.ALTCTL, Mode.MANUAL, Mode.STABILIZED)


class SimAutopilot:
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
        self.mode = firmware.boot_mode
        self.setpoints = SetpointFollower(self)
        self.body = Multicopter(rng, limits=self._limits(), environment=environment)
        self.ready_after_s = ready_after_s
        self.armed = False
        self.home_enu_m = np.zeros(3)
        #: The point HOLD / GUIDED / TAKEOFF / LAND hold or fly to, ENU m (None: where it is).
        self.target_enu_m: np.ndarray | None = None
        #: Speed of a goto (DO_REPOSITION / DO_CHANGE_SPEED), m/s; None: the cruise speed.
        self.target_speed_m_s: float | None = None
        #: Pilot / offboard input older than this (and half of it for offboard) counts as lost,
        #: simulated s. The fleet scales it with the speedup: clients send at wall-clock rates.
        self.manual_timeout_s = 1.0
        self.failsafe_low_battery = False
        #: Fault: refuse the next switch to mission mode once (as PX4 sometimes does right
        #: after an upload).
        self.deny_next_mission_start = False
        self.executor = MissionExecutor(self)
        self.rtl = ReturnToLaunch(self)
        self.sticks = Sticks(self)
        self._events: list[Event] = []
        #: When the current mode was entered, simulated s.
        self.mode_since_s = 0.0
        self._landed_since_s = 0.0
        self._took_off_since_arm = False
        self._was_landed = True
        self._low_battery_warned = False
        self._limits_following = False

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
    def _tracks_target(self) -> bool:
        """The position controller follows a moving target: streamed setpoints, or
        ArduCopter's waypoint navigation flying mission legs."""
        executor = getattr(self, "executor", None)  # (None while being built)
        nav = executor.nav if executor is not None else None
        return self.following_setpoints or (self.mode is Mode.MISSION and nav is not None
                                            and nav.active)

    @property
    def following_setpoints(self) -> bool:
        """Streamed setpoints fly the vehicle: PX4 OFFBOARD, or ArduPilot GUIDED with a
        setpoint received since GUIDED was entered (a goto or takeoff replaces them)."""
        if self.mode is Mode.OFFBOARD:
            return True
        sp = self.setpoints
        return bool(self.mode is self.firmware.setpoint_mode is Mode.GUIDED and sp.have
                    and sp.t_s >= self.mode_since_s)

    @property
    def missions(self) -> dict[int, list[MissionItem]]:
        return self.executor.missions

    @property
    def mission(self) -> list[MissionItem]:
        return self.executor.items

    @property
    def mission_current(self) -> int:
        return self.executor.current

    @property
    def mission_finished(self) -> bool:
        return self.executor.finished

    @property
    def mission_speed_m_s(self) -> float | None:
        return self.executor.speed_m_s

    def landed_state(self) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        if self.body.landed:
            return MAV_LANDED_STATE.ON_GROUND
        vz = self.body.vel_enu_m_s[2]
        if self.body.pos_enu_m[2] < 1.0 and vz > 0.2:
            return MAV_LANDED_STATE.TAKEOFF
        if self.mode is Mode.LAND or (self.mode is Mode.RTL and self.rtl.landing):
            return MAV_LANDED_STATE.LANDING
        return MAV_LANDED_STATE.IN_AIR

    def geodetic(self, enu_m: np.ndarray) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m AMSL) of a point in this vehicle's ENU frame."""
        lat, lon, alt = self.origin.frame.to_geodetic(float(enu_m[0]), float(enu_m[1]),
                                                      float(enu_m[2]))
        return float(lat), float(lon), float(alt)

    def enu(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        """A geodetic point in this vehicle's ENU frame, m."""
        e, n, u = self.origin.frame.to_enu(float(lat_deg), float(lon_deg), float(alt_amsl_m))
        return np.array([float(e), float(n), float(u)])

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

    def emit(self, event: Event) -> None:
        self._events.append(event)

    def text(self, text: str, severity: int = SEV_INFO) -> None:
        self.emit(Event(EventKind.TEXT, severity=severity, text=text))

    # --- parameters ---------------------------------------------------------------------------
    def _limits(self) -> Limits:
        s = self.settings
        accel_h = s.accel_h_m_s2
        if self._tracks_target and s.tilt_max_deg is not None:
            # Streamed setpoints bypass PX4's trajectory generator, and ArduCopter's position
            # controller adds its correction to the target's acceleration up to the lean angle
            # (a streamed target's, or its own waypoint navigation's in a mission): only the
            # tilt limits the airframe then.
            accel_h = GRAVITY_M_S2 * math.tan(math.radians(s.tilt_max_deg))
        return Limits(
            speed_h_m_s=max(s.speed_h_m_s, s.manual_speed_h_m_s),
            cruise_h_m_s=s.cruise_h_m_s,
            speed_up_m_s=s.speed_up_m_s,
            speed_down_m_s=s.speed_down_m_s,
            accel_h_m_s2=accel_h,
            accel_v_m_s2=s.accel_v_m_s2,
            land_speed_m_s=s.land_speed_m_s,
            velocity_tau_s=1.0 / max(s.velocity_gain_1_s, 0.1),
        )

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter; False if there is no such parameter."""
        if name not in self.params:
            return False
        kind = self.params[name][1]
        self.params[name] = (int(value) if kind == MAV_PARAM_TYPE.INT32 else value, kind)
        self.settings = settings_from_params(self.firmware, self.params)
        self.body.limits = self._limits()
        return True

    def apply_profile(self, profile: VehicleProfile) -> list[str]:
        """Set the parameters behind a :class:`~gcs.core.profile.VehicleProfile` (speeds,
        accelerations, jerk, acceptance radius, takeoff / landing speed); the names set."""
        done = []
        for f, p in self.firmware.params.for_profile().items():
            if p.name in self.params:
                self.set_param(p.name, p.from_si(getattr(profile, f)))
                done.append(p.name)
        return done

    # --- commands -----------------------------------------------------------------------------
    def arm(self, *, force: bool = False) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM(1): refused until ready, on low battery, in some modes."""
        if self.armed:
            return ACCEPTED
        if not force:
            if not self.ready:
                self.text("Arming denied: system not ready (estimator)", SEV_CRITICAL)
                return TEMPORARILY_REJECTED
            if self.body.battery_remaining < self.settings.low_battery_fraction:
                self.text("Arming denied: low battery", SEV_CRITICAL)
                return DENIED
            if self.mode in self.firmware.unarmable_modes:
                self.text("Arm: Mode not armable", SEV_CRITICAL)
                return FAILED
        self.armed = True
        self._landed_since_s = self.t_s
        self._took_off_since_arm = False
        if self.body.landed:
            self.home_enu_m = self.body.pos_enu_m.copy()
            self.emit(Event(EventKind.HOME))
        self.text("Armed by external command")
        self.emit(Event(EventKind.MODE))
        return ACCEPTED

    def disarm(self, *, force: bool = False) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM(0): refused in the air unless forced."""
        if not self.armed:
            return ACCEPTED
        if self.in_air and not force:
            self.text("Disarming denied: not landed", SEV_CRITICAL)
            return DENIED
        self._disarm("Disarmed by external command")
        return ACCEPTED

    def _disarm(self, why: str) -> None:
        self.armed = False
        self.text(why)
        self.emit(Event(EventKind.MODE))

    def set_mode(self, mode: Mode) -> int:
        """MAV_CMD_DO_SET_MODE / mode switch; ACCEPTED or DENIED."""
        if mode is Mode.MISSION:
            return self.start_mission()
        if mode is Mode.OFFBOARD and not self.setpoints.streaming:
            self.text("Switching to Offboard is currently not available", SEV_CRITICAL)
            return DENIED
        if mode is Mode.TAKEOFF:
            return self.takeoff(None)
        if mode is Mode.RTL:
            return self.return_to_launch()
        if mode is Mode.LAND:
            return self.land()
        self.enter(mode)
        return ACCEPTED

    def enter(self, mode: Mode) -> None:
        """Switch to ``mode`` (no checks) and set up what it holds."""
        if mode is not self.mode:
            self.mode = mode
            self.mode_since_s = self.t_s
            self.body.limits = self._limits()
            self.emit(Event(EventKind.MODE))
        self.target_speed_m_s = None
        if mode in (Mode.HOLD, Mode.GUIDED, Mode.READY, Mode.LAND):
            self.target_enu_m = self.stopping_point()
        elif mode in _STICK_MODES:
            self.sticks.hold_enu_m = None
        if mode is Mode.RTL:
            self.rtl.start()

    def stopping_point(self) -> np.ndarray:
        """Where the vehicle comes to rest braking at its acceleration limits, ENU m."""
        p, v = self.body.pos_enu_m, self.body.vel_enu_m_s
        a_h = max(self.settings.accel_h_m_s2, 0.5)
        stop = p.copy()
        stop[:2] += v[:2] * float(np.hypot(*v[:2])) / (2 * a_h)
        stop[2] = max(0.0, p[2] + v[2] * abs(v[2]) / (2 * self.body.limits.accel_v_m_s2))
        return stop

    def hold(self) -> int:
        """Hold position (PX4 AUTO.LOITER, ArduPilot LOITER)."""
        self.enter(Mode.HOLD)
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
        if fw.takeoff_needs_guided and (
                self.mode is not Mode.GUIDED or not self.armed or self.in_air):
            self.text("Takeoff: not armed, not in GUIDED or already flying", SEV_WARNING)
            return fw.refused
        if fw.takeoff_alt_is_amsl:
            floor = self.home_enu_m[2] + s.takeoff_alt_m
            up = param7_m - self.origin.alt_m if given and param7_m is not None else floor
            if up < floor:
                self.text(f"Using minimum takeoff altitude: {s.takeoff_alt_m:.2f} m", SEV_WARNING)
                up = floor
        else:
            up = self.home_enu_m[2] + (param7_m if given and param7_m is not None
                                       else s.takeoff_alt_m)
        if not fw.takeoff_needs_guided:
            if self.in_air and self.mode is not Mode.TAKEOFF:
                return fw.refused
            self.enter(Mode.TAKEOFF)
        here = self.body.pos_enu_m
        self.setpoints.clear()
        self.target_enu_m = np.array([here[0], here[1], max(up, 0.5)])
        self.text(f"Takeoff to {self.target_enu_m[2]:.1f} m above home")
        return ACCEPTED

    def land(self) -> int:
        """MAV_CMD_NAV_LAND: descend where the vehicle is."""
        self.enter(Mode.LAND)
        return ACCEPTED

    def return_to_launch(self) -> int:
        """MAV_CMD_NAV_RETURN_TO_LAUNCH."""
        if not self.in_air and not self.armed:
            return self.firmware.refused
        self.enter(Mode.RTL)
        self.text("RTL: start return")
        return ACCEPTED

    def start_mission(self, first: int | None = None) -> int:
        """Switch to mission mode (MAV_CMD_MISSION_START or DO_SET_MODE AUTO.MISSION / AUTO)."""
        why = self.executor.refusal()
        if why is not None:
            self.text(f"Mission rejected: {why}", SEV_CRITICAL)
            return DENIED
        if self.deny_next_mission_start:
            self.deny_next_mission_start = False
            self.text("Switching to Mission is currently not available", SEV_CRITICAL)
            return DENIED
        if not self.executor.begin(first):
            return DENIED
        if self.mode is not Mode.MISSION:
            self.mode = Mode.MISSION
            self.mode_since_s = self.t_s
            self.body.limits = self._limits()
            self.emit(Event(EventKind.MODE))
        return ACCEPTED

    def set_mission_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / MAV_CMD_DO_SET_MISSION_CURRENT; False if out of range."""
        return self.executor.jump_to(seq)

    def set_mission(self, mission_type: int, items: list[MissionItem]) -> None:
        """Replace the stored items of one type (after a completed upload)."""
        self.executor.store(mission_type, items)
        if mission_type == MAV_MISSION_TYPE.MISSION and self.mode is Mode.MISSION:
            self.enter(self.firmware.goto_mode)

    def clear_mission(self, mission_type: int) -> None:
        """MISSION_CLEAR_ALL for one type."""
        self.set_mission(mission_type, [])

    def mission_for_download(self, mission_type: int) -> list[MissionItem]:
        """Items as a download returns them (ArduPilot: home in item 0)."""
        return self.executor.for_download(mission_type)

    def set_home(self, enu_m: np.ndarray | None = None) -> None:
        """MAV_CMD_DO_SET_HOME: home here (None) or at ``enu_m``."""
        self.home_enu_m = (self.body.pos_enu_m if enu_m is None else np.asarray(enu_m)).copy()
        self.emit(Event(EventKind.HOME))

    def reposition(self, lat_deg: float, lon_deg: float, alt_amsl_m: float,
                   speed_m_s: float | None = None) -> int:
        """MAV_CMD_DO_REPOSITION / goto: fly to a point and hold there."""
        if not self.armed or not self.in_air:
            return self.firmware.refused
        here = self.body.pos_enu_m
        if math.isfinite(lat_deg) and math.isfinite(lon_deg):
            e, n, _ = self.enu(lat_deg, lon_deg, self.origin.alt_m)
        else:
            e, n = here[0], here[1]
        up = alt_amsl_m - self.origin.alt_m if math.isfinite(alt_amsl_m) else here[2]
        self.enter(self.firmware.goto_mode)
        self.setpoints.clear()
        self.target_enu_m = np.array([float(e), float(n), max(float(up), 0.5)])
        if speed_m_s is not None and speed_m_s > 0:
            self.target_speed_m_s = speed_m_s
        return ACCEPTED

    def change_speed(self, speed_m_s: float) -> int:
        """MAV_CMD_DO_CHANGE_SPEED: horizontal speed for the current and later legs."""
        if not math.isfinite(speed_m_s) or speed_m_s == 0:
            return DENIED
        if speed_m_s < 0:
            return ACCEPTED  # -1: no change
        self.executor.set_speed(min(speed_m_s, self.settings.speed_h_m_s))
        self.target_speed_m_s = self.executor.speed_m_s
        return ACCEPTED

    def manual_input(self, x: float, y: float, z: float, r: float) -> None:
        """MANUAL_CONTROL, normalised: x forward, y right, r yaw in [-1, 1]; z throttle 0..1."""
        self.sticks.set(x, y, z, r)

    def offboard_setpoint(self, *, velocity_enu_m_s=None, position_enu_m=None,
                          accel_enu_m_s2=None) -> None:
        """SET_POSITION_TARGET_* in OFFBOARD (PX4) / GUIDED (ArduPilot): position, velocity
        (feed-forward with a position) and acceleration, ENU."""
        self.setpoints.set(velocity_enu_m_s=velocity_enu_m_s, position_enu_m=position_enu_m,
                           accel_enu_m_s2=accel_enu_m_s2)

    def low_battery(self) -> None:
        """Fault: the battery reads almost empty from now on."""
        self.body.battery_remaining = min(
            self.body.battery_remaining, 0.8 * self.settings.low_battery_fraction
        )

    # --- stepping ------------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance ``dt_s`` simulated seconds (call with dt <= 0.05 s)."""
        following = self._tracks_target
        if following != self._limits_following:
            # GUIDED starts or stops following setpoints without a mode change.
            self._limits_following = following
            self.body.limits = self._limits()
        vel_cmd, yaw_cmd = self._guidance(dt_s)
        self.body.step(dt_s, vel_cmd, yaw_cmd_rad=yaw_cmd, armed=self.armed)
        self._after_step()

    def _after_step(self) -> None:
        landed = self.body.landed
        if landed != self._was_landed:
            self._was_landed = landed
            self.emit(Event(EventKind.LANDED))
            if landed:
                self._landed_since_s = self.t_s
                self.text("Landing detected")
                if self.mode in (Mode.LAND, Mode.RTL):
                    self.rtl.stop()  # both autopilots stay in RTL / LAND once down, and disarm
            else:
                self._took_off_since_arm = True
                self.text("Takeoff detected")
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
        if self.mode in (Mode.GUIDED, Mode.HOLD) and self.target_enu_m is not None:
            return bool(self.target_enu_m[2] >= 0.3)
        if self.mode is Mode.MISSION:
            return self.executor.wants_liftoff()
        if self.mode in (Mode.POSCTL, Mode.ALTCTL):
            return self.sticks.wants_climb
        return False

    def _check_battery(self) -> None:
        s = self.settings
        if self.body.battery_remaining >= s.low_battery_fraction or self._low_battery_warned:
            return
        self._low_battery_warned = True
        self.failsafe_low_battery = True
        if self.in_air and s.low_battery_rtl and self.mode not in (Mode.RTL, Mode.LAND):
            self.text("Low battery level! Failsafe: returning to launch", SEV_CRITICAL)
            self.enter(Mode.RTL)
        else:
            self.text("Low battery level!", SEV_WARNING)

    # --- guidance: what velocity each mode asks for --------------------------------------------
    def _guidance(self, dt_s: float) -> Command:
        if not self.armed:
            return np.zeros(3), None
        mode = self.mode
        if mode in _POINT_MODES:
            return self._hold_point()
        if mode is Mode.LAND:
            return self.land_velocity(), None
        if mode is Mode.RTL:
            return self.rtl.velocity()
        if mode is Mode.MISSION:
            return self.executor.step(dt_s)
        if mode in _STICK_MODES:
            return self.sticks.velocity(dt_s)
        if mode is Mode.OFFBOARD:
            if self.setpoints.lost:
                return self._setpoints_lost()
            return self.setpoints.command(moving_target=False)
        return np.zeros(3), None

    def _setpoints_lost(self) -> Command:
        """PX4's offboard-loss failsafe (COM_OF_LOSS_T passed): COM_OBL_RC_ACT."""
        mode = self.setpoints.loss_mode()
        if mode is None:
            self.text("Failsafe: offboard lost: motors off", SEV_CRITICAL)
            self._disarm("Disarmed by failsafe")
            return np.zeros(3), None
        self.text(f"Failsafe: offboard lost: {self.firmware.mode_name(mode)}", SEV_CRITICAL)
        if mode in (Mode.RTL, Mode.LAND):
            self.set_mode(mode)
        else:
            self.enter(mode)
        return self._guidance(0.0)

    def _hold_point(self) -> Command:
        sp = self.setpoints
        if self.mode is Mode.GUIDED and self.in_air and self.following_setpoints:
            return sp.command(moving_target=True)  # ArduPilot GUIDED following setpoints
        pos = self.body.pos_enu_m
        target = self.target_enu_m if self.target_enu_m is not None else pos.copy()
        if self.body.landed and target[2] < 0.3:
            return np.zeros(3), None
        if self.mode is Mode.TAKEOFF:
            if abs(pos[2] - target[2]) >= 0.3:
                return self.climb_to(target), None
            self.text("Takeoff complete, holding")
            if self.firmware.holds_after_takeoff:
                self.enter(Mode.HOLD)
                self.target_enu_m = target
        return self.fly_to(target), self.yaw_towards(target)

    def climb_to(self, target: np.ndarray, speed_m_s: float | None = None) -> np.ndarray:
        """:meth:`fly_to` for a takeoff: up at the takeoff speed (MPC_TKO_SPEED, WPNAV_SPEED_UP)."""
        v = self.fly_to(target, speed_m_s)
        v[2] = min(v[2], self.settings.takeoff_speed_m_s)
        return v

    def fly_to(self, target: np.ndarray, speed_m_s: float | None = None,
               pass_speed_m_s: float = 0.0, pass_at_m: float = 0.0) -> np.ndarray:
        """Velocity that flies a straight line to ``target`` (see :func:`velocity_towards`)."""
        speed = speed_m_s or self.target_speed_m_s or self.settings.cruise_h_m_s
        return velocity_towards(
            self.body.pos_enu_m, target, speed_h_m_s=speed, limits=self.body.limits,
            pass_speed_m_s=min(pass_speed_m_s, speed), pass_at_m=pass_at_m,
        )  # fmt: skip

    def yaw_towards(self, target: np.ndarray) -> float | None:
        """Heading towards ``target`` (compass, rad), or None when close."""
        d = target[:2] - self.body.pos_enu_m[:2]
        if float(np.hypot(*d)) < 2.0:
            return None
        return math.atan2(d[0], d[1])  # compass heading: east over north

    def land_velocity(self) -> np.ndarray:
        """Descent over :attr:`target_enu_m`: fast down to 10 m above home, then land speed."""
        pos = self.body.pos_enu_m
        s = self.settings
        if self.target_enu_m is None:
            self.target_enu_m = pos.copy()
        v = np.zeros(3)
        v[:2] = (self.target_enu_m[:2] - pos[:2]) * 1.0
        v[2] = -(s.speed_down_m_s if pos[2] - self.home_enu_m[2] > 10.0 else s.land_speed_m_s)
        return v
