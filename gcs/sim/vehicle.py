"""The simulated vehicle's body: what the flight parts of the simulator may touch.

:class:`VehicleBody` is the narrow surface the mission executor, the waypoint navigation, the
setpoint follower, return to launch and the sticks work on: the airframe (its state and limits),
the autopilot's parameters as SI settings, home and the point the position controller holds,
the geodetic frame, the events queue, and the position controller's own laws (fly to a point,
brake to the stopping point, descend, turn towards). It knows nothing of modes or commands: that
is :class:`gcs.sim.autopilot.SimAutopilot`, which owns one. Pure: no I/O, no clock.

Positions are in the ENU frame of the vehicle's first home (``origin``); the ground is flat at
``up = 0``.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.autopilot import MAV_PARAM_TYPE, MAV_SEVERITY
from gcs.autopilot import Autopilot as Firmware
from gcs.core.profile import VehicleProfile
from gcs.core.trajectory import GeodeticOrigin
from gcs.sim.events import Event, EventKind
from gcs.sim.model import GRAVITY_M_S2, Environment, Limits, Multicopter, velocity_towards
from gcs.sim.params import default_params, settings_from_params

SEV_INFO = MAV_SEVERITY.INFO


class VehicleBody:
    """One simulated vehicle's airframe, parameters, frame and position controller.

    Parameters
    ----------
    firmware : gcs.autopilot.Autopilot
        The autopilot imitated (its parameter names and conventions).
    system_id : int
        MAVLink system id (also the ``MAV_SYS_ID`` / ``SYSID_THISMAV`` parameter).
    home : GeodeticOrigin
        Where the vehicle stands at boot (lat/lon degrees, AMSL metres); origin of its ENU frame.
    rng : numpy.random.Generator
        Noise source of the airframe.
    environment : Environment, optional
        Wind and GPS noise.
    """

    def __init__(self, firmware: Firmware, system_id: int, home: GeodeticOrigin,
                 rng: np.random.Generator, *, environment: Environment | None = None):
        self.firmware = firmware
        self.system_id = system_id
        self.origin = home
        self.params = default_params(firmware, system_id)
        self.settings = settings_from_params(firmware, self.params)
        #: The position controller follows a moving target (streamed setpoints, ArduCopter's
        #: waypoint navigation): only the tilt limits the airframe's acceleration then.
        self.tracking = False
        self.body = Multicopter(rng, limits=self.limits(), environment=environment)
        self.home_enu_m = np.zeros(3)
        #: The point HOLD / GUIDED / TAKEOFF / LAND hold or fly to, ENU m (None: where it is).
        self.target_enu_m: np.ndarray | None = None
        #: Speed of a goto (DO_REPOSITION / DO_CHANGE_SPEED), m/s; None: the cruise speed.
        self.target_speed_m_s: float | None = None
        #: Pilot / offboard input older than this (and half of it for offboard) counts as lost,
        #: simulated s. The fleet scales it with the speedup: clients send at wall-clock rates.
        self.manual_timeout_s = 1.0
        self._events: list[Event] = []

    # --- state ---------------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Simulated seconds since boot."""
        return self.body.t_s

    @property
    def in_air(self) -> bool:
        return not self.body.landed

    def geodetic(self, enu_m: np.ndarray) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m AMSL) of a point in this vehicle's ENU frame."""
        lat, lon, alt = self.origin.frame.to_geodetic(float(enu_m[0]), float(enu_m[1]),
                                                      float(enu_m[2]))
        return float(lat), float(lon), float(alt)

    def enu(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        """A geodetic point in this vehicle's ENU frame, m."""
        e, n, u = self.origin.frame.to_enu(float(lat_deg), float(lon_deg), float(alt_amsl_m))
        return np.array([float(e), float(n), float(u)])

    def set_home(self, enu_m: np.ndarray | None = None) -> None:
        """MAV_CMD_DO_SET_HOME: home here (None) or at ``enu_m``."""
        self.home_enu_m = (self.body.pos_enu_m if enu_m is None else np.asarray(enu_m)).copy()
        self.emit(Event(EventKind.HOME))

    def low_battery(self) -> None:
        """Fault: the battery reads almost empty from now on."""
        self.body.battery_remaining = min(self.body.battery_remaining,
                                          0.8 * self.settings.low_battery_fraction)

    # --- events --------------------------------------------------------------------------------
    def emit(self, event: Event) -> None:
        self._events.append(event)

    def text(self, text: str, severity: int = SEV_INFO) -> None:
        self.emit(Event(EventKind.TEXT, severity=severity, text=text))

    def pop_events(self) -> list[Event]:
        """Events since the last call, oldest first."""
        events, self._events = self._events, []
        return events

    # --- parameters ----------------------------------------------------------------------------
    def limits(self) -> Limits:
        """The airframe's limits from the parameters (and :attr:`tracking`)."""
        s = self.settings
        accel_h = s.accel_h_m_s2
        if self.tracking and s.tilt_max_deg is not None:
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

    def retune(self, *, tracking: bool | None = None) -> None:
        """Set the airframe's limits again (after a parameter or mode change)."""
        if tracking is not None:
            self.tracking = tracking
        self.body.limits = self.limits()

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter; False if there is no such parameter."""
        if name not in self.params:
            return False
        kind = self.params[name][1]
        self.params[name] = (int(value) if kind == MAV_PARAM_TYPE.INT32 else value, kind)
        self.settings = settings_from_params(self.firmware, self.params)
        self.retune()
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

    # --- the position controller ---------------------------------------------------------------
    def stopping_point(self) -> np.ndarray:
        """Where the vehicle comes to rest braking at its acceleration limits, ENU m."""
        p, v = self.body.pos_enu_m, self.body.vel_enu_m_s
        a_h = max(self.settings.accel_h_m_s2, 0.5)
        stop = p.copy()
        stop[:2] += v[:2] * float(np.hypot(*v[:2])) / (2 * a_h)
        stop[2] = max(0.0, p[2] + v[2] * abs(v[2]) / (2 * self.body.limits.accel_v_m_s2))
        return stop

    def fly_to(self, target: np.ndarray, speed_m_s: float | None = None,
               pass_speed_m_s: float = 0.0, pass_at_m: float = 0.0) -> np.ndarray:
        """Velocity that flies a straight line to ``target`` (see :func:`velocity_towards`)."""
        speed = speed_m_s or self.target_speed_m_s or self.settings.cruise_h_m_s
        return velocity_towards(
            self.body.pos_enu_m, target, speed_h_m_s=speed, limits=self.body.limits,
            pass_speed_m_s=min(pass_speed_m_s, speed), pass_at_m=pass_at_m,
        )  # fmt: skip

    def climb_to(self, target: np.ndarray, speed_m_s: float | None = None) -> np.ndarray:
        """:meth:`fly_to` for a takeoff: up at the takeoff speed (MPC_TKO_SPEED, WPNAV_SPEED_UP)."""
        v = self.fly_to(target, speed_m_s)
        v[2] = min(v[2], self.settings.takeoff_speed_m_s)
        return v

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
