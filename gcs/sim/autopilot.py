"""The simulated autopilot: modes and commands over the vehicle's body.

:class:`SimAutopilot` is what a PX4 or ArduPilot Copter does between the MAVLink link and the
motors, reduced to what a ground station can observe: it accepts or refuses commands (returning
the MAV_RESULT it would ACK with), flies its modes by commanding velocities to the airframe,
auto-disarms, and falls back to RTL on low battery. How each autopilot differs comes from its
:class:`gcs.autopilot.Autopilot` (``firmware``). The parts live apart and see only the
vehicle's body (:class:`~gcs.sim.vehicle.VehicleBody`: airframe, settings, home, frame, events
and the position controller): the mission (:mod:`gcs.sim.executor`), return to launch and the
sticks (:mod:`gcs.sim.guidance`), streamed setpoints (:mod:`gcs.sim.setpoints`).

It does no I/O and reads no clock: the link calls :meth:`SimAutopilot.step` with an explicit
``dt_s`` and sends what ``vehicle.pop_events()`` returns.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.autopilot import (
    MAV_LANDED_STATE,
    MAV_MISSION_TYPE,
    MAV_RESULT,
    MAV_SEVERITY,
    Mode,
)
from gcs.autopilot import Autopilot as Firmware
from gcs.core.trajectory import GeodeticOrigin
from gcs.sim.events import Event, EventKind, TrueState
from gcs.sim.executor import MissionExecutor
from gcs.sim.guidance import ReturnToLaunch, Sticks
from gcs.sim.mission import MissionItem
from gcs.sim.model import Environment
from gcs.sim.setpoints import SetpointFollower
from gcs.sim.vehicle import VehicleBody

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

#: Modes that hold (or fly to) the vehicle's ``target_enu_m``.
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
        self.vehicle = VehicleBody(firmware, system_id, home, rng, environment=environment)
        self.mode = firmware.boot_mode
        self.setpoints = SetpointFollower(self.vehicle)
        self.ready_after_s = ready_after_s
        self.armed = False
        self.failsafe_low_battery = False
        #: Fault: refuse the next switch to mission mode once (as PX4 sometimes does right
        #: after an upload).
        self.deny_next_mission_start = False
        self.rtl = ReturnToLaunch(self.vehicle)
        self.executor = MissionExecutor(self.vehicle, self.rtl)
        self.sticks = Sticks(self.vehicle)
        #: When the current mode was entered, simulated s.
        self.mode_since_s = 0.0
        self._landed_since_s = 0.0
        self._took_off_since_arm = False
        self._was_landed = True
        self._low_battery_warned = False

    # --- state --------------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """Estimator converged (armable unless something else forbids it)."""
        return self.vehicle.t_s >= self.ready_after_s

    @property
    def _tracks_target(self) -> bool:
        """The position controller follows a moving target: streamed setpoints, or
        ArduCopter's waypoint navigation flying mission legs."""
        return self.following_setpoints or (self.mode is Mode.MISSION
                                            and self.executor.tracks_target)

    @property
    def following_setpoints(self) -> bool:
        """Streamed setpoints fly the vehicle: PX4 OFFBOARD, or ArduPilot GUIDED with a
        setpoint received since GUIDED was entered (a goto or takeoff replaces them)."""
        if self.mode is Mode.OFFBOARD:
            return True
        sp = self.setpoints
        return bool(self.mode is self.firmware.setpoint_mode is Mode.GUIDED and sp.have
                    and sp.t_s >= self.mode_since_s)

    def landed_state(self) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        body = self.vehicle.body
        if body.landed:
            return MAV_LANDED_STATE.ON_GROUND
        vz = body.vel_enu_m_s[2]
        if body.pos_enu_m[2] < 1.0 and vz > 0.2:
            return MAV_LANDED_STATE.TAKEOFF
        if self.mode is Mode.LAND or (self.mode is Mode.RTL and self.rtl.landing):
            return MAV_LANDED_STATE.LANDING
        return MAV_LANDED_STATE.IN_AIR

    def true_state(self) -> TrueState:
        """Exact state (no sensor noise)."""
        v = self.vehicle
        lat, lon, alt = v.geodetic(v.body.pos_enu_m)
        return TrueState(
            t_s=v.t_s,
            system_id=self.system_id,
            lat_deg=lat,
            lon_deg=lon,
            alt_m=alt,
            enu_m=v.body.pos_enu_m.copy(),
            velocity_enu_m_s=v.body.vel_enu_m_s.copy(),
            mode=self.firmware.mode_name(self.mode),
            armed=self.armed,
            in_air=v.in_air,
            battery_remaining=v.body.battery_remaining,
        )

    # --- commands -----------------------------------------------------------------------------
    def arm(self, *, force: bool = False) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM(1): refused until ready, on low battery, in some modes."""
        v = self.vehicle
        if self.armed:
            return ACCEPTED
        if not force:
            if not self.ready:
                v.text("Arming denied: system not ready (estimator)", SEV_CRITICAL)
                return TEMPORARILY_REJECTED
            if v.body.battery_remaining < v.settings.low_battery_fraction:
                v.text("Arming denied: low battery", SEV_CRITICAL)
                return DENIED
            if self.mode in self.firmware.unarmable_modes:
                v.text("Arm: Mode not armable", SEV_CRITICAL)
                return FAILED
        self.armed = True
        self._landed_since_s = v.t_s
        self._took_off_since_arm = False
        if v.body.landed:
            v.set_home()
        v.text("Armed by external command")
        v.emit(Event(EventKind.MODE))
        return ACCEPTED

    def disarm(self, *, force: bool = False, why: str = "Disarmed by external command") -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM(0): refused in the air unless forced."""
        if not self.armed:
            return ACCEPTED
        if self.vehicle.in_air and not force:
            self.vehicle.text("Disarming denied: not landed", SEV_CRITICAL)
            return DENIED
        self.armed = False
        self.vehicle.text(why)
        self.vehicle.emit(Event(EventKind.MODE))
        return ACCEPTED

    def set_mode(self, mode: Mode) -> int:
        """MAV_CMD_DO_SET_MODE / mode switch; ACCEPTED or DENIED."""
        if mode is Mode.MISSION:
            return self.start_mission()
        if mode is Mode.OFFBOARD and not self.setpoints.streaming:
            self.vehicle.text("Switching to Offboard is currently not available", SEV_CRITICAL)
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
        v = self.vehicle
        if mode is not self.mode:
            self._switch(mode)
        v.target_speed_m_s = None
        if mode in (Mode.HOLD, Mode.GUIDED, Mode.READY, Mode.LAND):
            v.target_enu_m = v.stopping_point()
        elif mode in _STICK_MODES:
            self.sticks.hold_enu_m = None
        if mode is Mode.RTL:
            self.rtl.start()

    def _switch(self, mode: Mode) -> None:
        self.mode = mode
        self.mode_since_s = self.vehicle.t_s
        self.vehicle.retune(tracking=self._tracks_target)
        self.vehicle.emit(Event(EventKind.MODE))

    def takeoff(self, param7_m: float | None) -> int:
        """MAV_CMD_NAV_TAKEOFF with ``param7_m`` as each autopilot reads it.

        PX4 reads param7 as AMSL metres (NaN/None: ``MIS_TAKEOFF_ALT`` above home, never lower)
        and switches to AUTO.TAKEOFF even when disarmed (it lifts off once armed). ArduPilot
        reads it as metres above home and needs GUIDED and armed.
        """
        v = self.vehicle
        s = v.settings
        fw = self.firmware
        given = param7_m is not None and math.isfinite(param7_m)
        if fw.takeoff_needs_guided and (
                self.mode is not Mode.GUIDED or not self.armed or v.in_air):
            v.text("Takeoff: not armed, not in GUIDED or already flying", SEV_WARNING)
            return fw.refused
        if fw.takeoff_alt_is_amsl:
            floor = v.home_enu_m[2] + s.takeoff_alt_m
            up = param7_m - v.origin.alt_m if given and param7_m is not None else floor
            if up < floor:
                v.text(f"Using minimum takeoff altitude: {s.takeoff_alt_m:.2f} m", SEV_WARNING)
                up = floor
        else:
            up = v.home_enu_m[2] + (param7_m if given and param7_m is not None
                                    else s.takeoff_alt_m)
        if not fw.takeoff_needs_guided:
            if v.in_air and self.mode is not Mode.TAKEOFF:
                return fw.refused
            self.enter(Mode.TAKEOFF)
        here = v.body.pos_enu_m
        self.setpoints.clear()
        v.target_enu_m = np.array([here[0], here[1], max(up, 0.5)])
        v.text(f"Takeoff to {v.target_enu_m[2]:.1f} m above home")
        return ACCEPTED

    def land(self) -> int:
        """MAV_CMD_NAV_LAND: descend where the vehicle is."""
        self.enter(Mode.LAND)
        return ACCEPTED

    def return_to_launch(self) -> int:
        """MAV_CMD_NAV_RETURN_TO_LAUNCH."""
        if not self.vehicle.in_air and not self.armed:
            return self.firmware.refused
        self.enter(Mode.RTL)
        self.vehicle.text("RTL: start return")
        return ACCEPTED

    def start_mission(self, first: int | None = None) -> int:
        """Switch to mission mode (MAV_CMD_MISSION_START or DO_SET_MODE AUTO.MISSION / AUTO)."""
        why = self.executor.store.refusal()
        if why is not None:
            self.vehicle.text(f"Mission rejected: {why}", SEV_CRITICAL)
            return DENIED
        if self.deny_next_mission_start:
            self.deny_next_mission_start = False
            self.vehicle.text("Switching to Mission is currently not available", SEV_CRITICAL)
            return DENIED
        if not self.executor.begin(first):
            return DENIED
        if self.mode is not Mode.MISSION:
            self._switch(Mode.MISSION)
        return ACCEPTED

    def set_mission(self, mission_type: int, items: list[MissionItem]) -> None:
        """Replace the stored items of one type (after a completed upload; [] clears them)."""
        self.executor.store.replace(mission_type, items)
        if mission_type == MAV_MISSION_TYPE.MISSION and self.mode is Mode.MISSION:
            self.enter(self.firmware.goto_mode)

    def reposition(self, lat_deg: float, lon_deg: float, alt_amsl_m: float,
                   speed_m_s: float | None = None) -> int:
        """MAV_CMD_DO_REPOSITION / goto: fly to a point and hold there."""
        v = self.vehicle
        if not self.armed or not v.in_air:
            return self.firmware.refused
        here = v.body.pos_enu_m
        if math.isfinite(lat_deg) and math.isfinite(lon_deg):
            e, n, _ = v.enu(lat_deg, lon_deg, v.origin.alt_m)
        else:
            e, n = here[0], here[1]
        up = alt_amsl_m - v.origin.alt_m if math.isfinite(alt_amsl_m) else here[2]
        self.enter(self.firmware.goto_mode)
        self.setpoints.clear()
        v.target_enu_m = np.array([float(e), float(n), max(float(up), 0.5)])
        if speed_m_s is not None and speed_m_s > 0:
            v.target_speed_m_s = speed_m_s
        return ACCEPTED

    def change_speed(self, speed_m_s: float) -> int:
        """MAV_CMD_DO_CHANGE_SPEED: horizontal speed for the current and later legs."""
        if not math.isfinite(speed_m_s) or speed_m_s == 0:
            return DENIED
        if speed_m_s < 0:
            return ACCEPTED  # -1: no change
        self.executor.set_speed(min(speed_m_s, self.vehicle.settings.speed_h_m_s))
        self.vehicle.target_speed_m_s = self.executor.speed_m_s
        return ACCEPTED

    # --- stepping ------------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance ``dt_s`` simulated seconds (call with dt <= 0.05 s)."""
        v = self.vehicle
        following = self._tracks_target
        if following != v.tracking:
            # GUIDED starts or stops following setpoints without a mode change.
            v.retune(tracking=following)
        vel_cmd, yaw_cmd = self._guidance(dt_s)
        v.body.step(dt_s, vel_cmd, yaw_cmd_rad=yaw_cmd, armed=self.armed)
        self._after_step()

    def _after_step(self) -> None:
        v = self.vehicle
        landed = v.body.landed
        if landed != self._was_landed:
            self._was_landed = landed
            v.emit(Event(EventKind.LANDED))
            if landed:
                self._landed_since_s = v.t_s
                v.text("Landing detected")
                if self.mode in (Mode.LAND, Mode.RTL):
                    self.rtl.stop()  # both autopilots stay in RTL / LAND once down, and disarm
            else:
                self._took_off_since_arm = True
                v.text("Takeoff detected")
        if self.armed and landed:
            s = v.settings
            wait = s.disarm_after_land_s if self._took_off_since_arm else s.disarm_preflight_s
            if v.t_s - self._landed_since_s >= wait and not self._wants_liftoff():
                self.disarm(why="Disarmed by auto disarm on land" if self._took_off_since_arm
                            else "Disarmed by auto preflight disarming")
        self._check_battery()

    def _wants_liftoff(self) -> bool:
        target = self.vehicle.target_enu_m
        if self.mode is Mode.TAKEOFF:
            return True
        if self.mode in (Mode.GUIDED, Mode.HOLD) and target is not None:
            return bool(target[2] >= 0.3)
        if self.mode is Mode.MISSION:
            return self.executor.wants_liftoff()
        if self.mode in (Mode.POSCTL, Mode.ALTCTL):
            return self.sticks.wants_climb
        return False

    def _check_battery(self) -> None:
        v = self.vehicle
        s = v.settings
        if v.body.battery_remaining >= s.low_battery_fraction or self._low_battery_warned:
            return
        self._low_battery_warned = True
        self.failsafe_low_battery = True
        if v.in_air and s.low_battery_rtl and self.mode not in (Mode.RTL, Mode.LAND):
            v.text("Low battery level! Failsafe: returning to launch", SEV_CRITICAL)
            self.enter(Mode.RTL)
        else:
            v.text("Low battery level!", SEV_WARNING)

    # --- guidance: what velocity each mode asks for --------------------------------------------
    def _guidance(self, dt_s: float) -> Command:
        if not self.armed:
            return np.zeros(3), None
        mode = self.mode
        if mode in _POINT_MODES:
            return self._hold_point()
        if mode is Mode.LAND:
            return self.vehicle.land_velocity(), None
        if mode is Mode.RTL:
            return self.rtl.velocity()
        if mode is Mode.MISSION:
            return self.executor.step(dt_s)
        if mode in _STICK_MODES:
            return self.sticks.velocity(dt_s, hold_position=mode is Mode.POSCTL)
        if mode is Mode.OFFBOARD:
            if self.setpoints.lost:
                return self._setpoints_lost()
            return self.setpoints.command(moving_target=False)
        return np.zeros(3), None

    def _setpoints_lost(self) -> Command:
        """PX4's offboard-loss failsafe (COM_OF_LOSS_T passed): COM_OBL_RC_ACT."""
        mode = self.setpoints.loss_mode(pilot_alive=self.sticks.alive)
        if mode is None:
            self.vehicle.text("Failsafe: offboard lost: motors off", SEV_CRITICAL)
            self.disarm(force=True, why="Disarmed by failsafe")
            return np.zeros(3), None
        self.vehicle.text(f"Failsafe: offboard lost: {self.firmware.mode_name(mode)}",
                          SEV_CRITICAL)
        if mode in (Mode.RTL, Mode.LAND):
            self.set_mode(mode)
        else:
            self.enter(mode)
        return self._guidance(0.0)

    def _hold_point(self) -> Command:
        v = self.vehicle
        if self.mode is Mode.GUIDED and v.in_air and self.following_setpoints:
            return self.setpoints.command(moving_target=True)  # ArduPilot GUIDED following
        pos = v.body.pos_enu_m
        target = v.target_enu_m if v.target_enu_m is not None else pos.copy()
        if v.body.landed and target[2] < 0.3:
            return np.zeros(3), None
        if self.mode is Mode.TAKEOFF:
            if abs(pos[2] - target[2]) >= 0.3:
                return v.climb_to(target), None
            v.text("Takeoff complete, holding")
            if self.firmware.holds_after_takeoff:
                self.enter(Mode.HOLD)
                v.target_enu_m = target
        return v.fly_to(target), v.yaw_towards(target)
