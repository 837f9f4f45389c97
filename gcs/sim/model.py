"""Point-mass multicopter physics for the simulator: pure, steppable, seeded.

The airframe is a point mass in the vehicle's local ENU frame (origin = its home, up = 0 is the
ground, which is flat). Its position controller is taken as given: the caller commands a ground
velocity, and the model reaches it with limited acceleration, like PX4's or ArduPilot's velocity
loop. Wind is felt through the controller's lag: the controller estimates the wind with a
first-order filter and flies the air velocity ``v_cmd - wind_estimate``, so a steady wind is
rejected after a transient while gusts (an Ornstein-Uhlenbeck process) push the vehicle off its
path. The filter's time constant is the velocity loop's (1 / its P gain, ``Limits.velocity_tau_s``:
~0.55 s for PX4's MPC_XY_VEL_P_ACC 1.8, 0.5 s for ArduCopter's PSC_VELXY_P 2), the rate at which
the real controllers remove a velocity error. That is still harsher than flight: a gust here moves
the vehicle with the air at once, where a real airframe feels it only through its drag.

Sensing is separated from truth: :meth:`Multicopter.reported_enu_m` adds a slowly wandering GPS
bias (another OU process) and any injected glitch to the true position, which stays exact for the
ground-truth record. The battery drains with time armed, more in the air and with speed.

Nothing here does I/O or reads a clock; every call takes ``dt_s`` and randomness comes from the
``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.core.limits import DEFAULT_KINEMATICS

GRAVITY_M_S2 = 9.80665
#: A height error below this (m) is corrected on its own rather than by slowing the
#: horizontal flight to stay on the straight 3D line (else centimetres of altitude error
#: would stop a vehicle flying through a waypoint).
LINE_TOLERANCE_M = 0.3


@dataclass
class Limits:
    """Speed and acceleration limits of the airframe, SI units.

    Defaults are :data:`gcs.core.limits.DEFAULT_KINEMATICS` (PX4's multicopter defaults) plus
    PX4's ``MPC_XY_CRUISE`` and ``MPC_LAND_SPEED``; the autopilot sets them from its parameters.
    """

    speed_h_m_s: float = DEFAULT_KINEMATICS.speed_h_m_s
    cruise_h_m_s: float = 5.0
    speed_up_m_s: float = DEFAULT_KINEMATICS.climb_m_s
    speed_down_m_s: float = DEFAULT_KINEMATICS.descent_m_s
    accel_h_m_s2: float = DEFAULT_KINEMATICS.accel_h_m_s2
    accel_v_m_s2: float = DEFAULT_KINEMATICS.accel_v_m_s2
    land_speed_m_s: float = 0.7
    yaw_rate_rad_s: float = math.radians(90.0)
    #: Time constant of the velocity loop, s: 1 / its P gain (PX4 MPC_XY_VEL_P_ACC 1.8,
    #: ArduCopter PSC_VELXY_P 2). A gust's velocity error decays at this rate.
    velocity_tau_s: float = 1.0 / 1.8


@dataclass
class Environment:
    """Wind and sensor noise.

    Parameters
    ----------
    wind_enu_m_s : (3,) array
        Steady wind (the velocity of the air over the ground), m/s, ENU.
    gust_std_m_s : float
        Standard deviation of the gust velocity per axis (vertical at a third), m/s.
    gust_tau_s : float
        Correlation time of gusts, s.
    gps_noise_h_m, gps_noise_v_m : float
        Standard deviation of the reported-position error, horizontal per axis / vertical, m.
    gps_noise_tau_s : float
        Correlation time of that error (GPS errors wander rather than jump), s.
    """

    wind_enu_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gust_std_m_s: float = 0.0
    gust_tau_s: float = 3.0
    gps_noise_h_m: float = 0.3
    gps_noise_v_m: float = 0.5
    gps_noise_tau_s: float = 20.0

    def __post_init__(self) -> None:
        self.wind_enu_m_s = np.asarray(self.wind_enu_m_s, dtype=float).reshape(3)

    @property
    def accuracy_h_m(self) -> float:
        """What a receiver reports as its horizontal accuracy: the error's horizontal RMS, m
        (two axes of ``gps_noise_h_m``)."""
        return math.sqrt(2.0) * self.gps_noise_h_m

    @property
    def accuracy_v_m(self) -> float:
        """What a receiver reports as its vertical accuracy: the error's std, m."""
        return self.gps_noise_v_m


@dataclass
class Battery:
    """Battery drain model: fractions of a full charge per second.

    ``hover_endurance_s`` is the time a full battery lasts in hover; armed on the ground drains
    ``idle_fraction`` of that rate; each m/s of airspeed adds ``speed_factor`` to the hover rate.
    """

    hover_endurance_s: float = 1500.0
    idle_fraction: float = 0.1
    speed_factor: float = 0.02
    cells: int = 4

    def voltage_v(self, remaining: float) -> float:
        """Pack voltage, V, for a remaining charge fraction (linear 3.5..4.2 V per cell)."""
        return self.cells * (3.5 + 0.7 * min(max(remaining, 0.0), 1.0))


def _limit_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.hypot(*v)) if v.shape == (2,) else float(np.linalg.norm(v))
    return v if n <= limit or n == 0.0 else v * (limit / n)


class Multicopter:
    """State and dynamics of one airframe.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of gusts and GPS noise.
    limits, environment, battery : optional
        Airframe limits, wind/noise, battery model.
    """

    def __init__(
        self,
        rng: np.random.Generator,
        *,
        limits: Limits | None = None,
        environment: Environment | None = None,
        battery: Battery | None = None,
    ):
        self.rng = rng
        self.limits = limits or Limits()
        self.env = environment or Environment()
        self.battery = battery or Battery()
        self.t_s = 0.0
        self.pos_enu_m = np.zeros(3)
        self.vel_enu_m_s = np.zeros(3)
        self.air_vel_enu_m_s = np.zeros(3)
        self.accel_enu_m_s2 = np.zeros(3)
        self.yaw_rad = 0.0  # heading, clockwise from north (compass convention)
        self.landed = True
        self.battery_remaining = 1.0
        self._gust_m_s = np.zeros(3)
        self._wind_estimate_m_s = self.env.wind_enu_m_s.copy()
        # The GPS error exists from the start: draw it from its stationary distribution.
        self._gps_bias_m = rng.standard_normal(3) * np.array(
            [self.env.gps_noise_h_m, self.env.gps_noise_h_m, self.env.gps_noise_v_m]
        )
        self.gps_offset_m = np.zeros(3)  # injected glitch, added to the reported position

    # --- derived quantities -------------------------------------------------------------------
    @property
    def wind_m_s(self) -> np.ndarray:
        """Air velocity over the ground now (steady + gust), m/s ENU."""
        return self.env.wind_enu_m_s + self._gust_m_s

    def attitude_rad(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) in radians, NED body convention, from the horizontal acceleration."""
        a_e, a_n = self.accel_enu_m_s2[0], self.accel_enu_m_s2[1]
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        forward = a_n * c + a_e * s
        right = -a_n * s + a_e * c
        if self.landed:
            return 0.0, 0.0, self.yaw_rad
        # Hovering against wind needs a tilt into it: include the drag term crudely.
        drag = 0.05 * (self.air_vel_enu_m_s[:2])
        forward += drag[1] * c + drag[0] * s
        right += -drag[1] * s + drag[0] * c
        pitch = -math.atan2(forward, GRAVITY_M_S2)
        roll = math.atan2(right, GRAVITY_M_S2)
        return roll, pitch, self.yaw_rad

    def reported_enu_m(self) -> np.ndarray:
        """Position as the GPS/estimator would report it: truth + wandering bias + glitch, m."""
        return self.pos_enu_m + self._gps_bias_m + self.gps_offset_m

    # --- dynamics ------------------------------------------------------------------------------
    def step(
        self,
        dt_s: float,
        vel_cmd_enu_m_s: np.ndarray,
        *,
        yaw_cmd_rad: float | None = None,
        armed: bool,
    ) -> None:
        """Advance the state by ``dt_s`` seconds.

        Parameters
        ----------
        dt_s : float
            Time step, s (keep it at or below ~0.05 s for smooth motion).
        vel_cmd_enu_m_s : (3,) array
            Ground velocity the position controller asks for, m/s ENU. It is clipped to the
            airframe limits here.
        yaw_cmd_rad : float, optional
            Heading to turn towards (clockwise from north), rad; ``None`` keeps the heading.
        armed : bool
            Motors running. A disarmed vehicle in the air falls (and lands at ground level).
        """
        if dt_s <= 0.0:
            return
        lim = self.limits
        self.t_s += dt_s
        self._step_noise(dt_s)

        cmd = np.asarray(vel_cmd_enu_m_s, dtype=float).copy()
        cmd[:2] = _limit_norm(cmd[:2], lim.speed_h_m_s)
        cmd[2] = min(max(cmd[2], -lim.speed_down_m_s), lim.speed_up_m_s)

        if self.landed:
            self.vel_enu_m_s[:] = 0.0
            # Standing still on the ground in the whole wind, gusts too: at liftoff the ground
            # velocity starts from zero (with the steady wind only, a downward or sideways gust
            # pushed it back onto the ground, sliding, for as long as the gust lasted).
            self.air_vel_enu_m_s = -self.wind_m_s.copy()
            self.accel_enu_m_s2[:] = 0.0
            if armed:
                self._drain(dt_s, airborne=False)
                if cmd[2] > 0.1:
                    self.landed = False
            if self.landed:
                return
        if not armed:
            # Motors off in the air: free fall with drag, stop at the ground.
            self.accel_enu_m_s2 = np.array([0.0, 0.0, -GRAVITY_M_S2])
            self.vel_enu_m_s += self.accel_enu_m_s2 * dt_s
            self.pos_enu_m += self.vel_enu_m_s * dt_s
            self._touch_ground()
            return

        # The controller tracks cmd in air-relative terms against its wind estimate, which
        # follows the wind as fast as the velocity loop removes a velocity error.
        alpha = min(1.0, dt_s / lim.velocity_tau_s)
        self._wind_estimate_m_s += alpha * (self.wind_m_s - self._wind_estimate_m_s)
        air_cmd = cmd - self._wind_estimate_m_s
        dv = air_cmd - self.air_vel_enu_m_s
        dv[:2] = _limit_norm(dv[:2], lim.accel_h_m_s2 * dt_s)
        dv[2] = min(max(dv[2], -lim.accel_v_m_s2 * dt_s), lim.accel_v_m_s2 * dt_s)
        self.air_vel_enu_m_s = self.air_vel_enu_m_s + dv
        new_vel = self.air_vel_enu_m_s + self.wind_m_s
        self.accel_enu_m_s2 = (new_vel - self.vel_enu_m_s) / dt_s
        self.pos_enu_m += 0.5 * (self.vel_enu_m_s + new_vel) * dt_s
        self.vel_enu_m_s = new_vel
        self._drain(dt_s, airborne=True)

        if yaw_cmd_rad is not None:
            err = (yaw_cmd_rad - self.yaw_rad + math.pi) % (2 * math.pi) - math.pi
            step = lim.yaw_rate_rad_s * dt_s
            self.yaw_rad = (self.yaw_rad + min(max(err, -step), step)) % (2 * math.pi)
        self._touch_ground()

    def _touch_ground(self) -> None:
        if self.pos_enu_m[2] <= 0.0 and self.vel_enu_m_s[2] <= 0.0:
            self.pos_enu_m[2] = 0.0
            self.vel_enu_m_s[:] = 0.0
            self.air_vel_enu_m_s[:] = 0.0
            self.accel_enu_m_s2[:] = 0.0
            self.landed = True

    def _drain(self, dt_s: float, *, airborne: bool) -> None:
        b = self.battery
        rate = 1.0 / b.hover_endurance_s
        if airborne:
            rate *= 1.0 + b.speed_factor * float(np.linalg.norm(self.air_vel_enu_m_s))
        else:
            rate *= b.idle_fraction
        self.battery_remaining = max(0.0, self.battery_remaining - rate * dt_s)

    def _step_noise(self, dt_s: float) -> None:
        env = self.env
        z = self.rng.standard_normal(6)
        if env.gust_std_m_s > 0.0:
            a = dt_s / env.gust_tau_s
            sigma = np.array([1.0, 1.0, 1.0 / 3.0]) * env.gust_std_m_s
            self._gust_m_s += -a * self._gust_m_s + sigma * math.sqrt(2.0 * a) * z[:3]
        a = dt_s / env.gps_noise_tau_s
        sigma = np.array([env.gps_noise_h_m, env.gps_noise_h_m, env.gps_noise_v_m])
        self._gps_bias_m += -a * self._gps_bias_m + sigma * math.sqrt(2.0 * a) * z[3:]


def velocity_towards(
    pos_enu_m: np.ndarray,
    target_enu_m: np.ndarray,
    *,
    speed_h_m_s: float,
    limits: Limits,
    gain_1_s: float = 1.0,
    pass_speed_m_s: float = 0.0,
    pass_at_m: float = 0.0,
) -> np.ndarray:
    """Ground velocity that flies a straight 3D line to ``target_enu_m`` and stops on it.

    The horizontal speed is ``speed_h_m_s``; the vertical component keeps the vehicle on the line
    (so both arrive together), and when that would exceed the vertical limit the horizontal speed
    is reduced instead. Near the target the speed ramps down so the vehicle can stop within its
    acceleration limit (``sqrt(2 a d)``) and then as ``gain_1_s * distance`` to settle.
    ``pass_speed_m_s`` > 0 is for a waypoint the vehicle flies through rather than stops at (the
    next leg goes on in about the same direction): the ramp ends at that speed instead of zero,
    ``pass_at_m`` before the target (where the turn onto the next leg begins).

    Returns
    -------
    (3,) array, m/s ENU.
    """
    d = np.asarray(target_enu_m, dtype=float) - pos_enu_m
    dist_h = math.hypot(float(d[0]), float(d[1]))
    dz = float(d[2])
    v_max_z = limits.speed_up_m_s if dz > 0 else limits.speed_down_m_s
    ramp_m = max(dist_h - pass_at_m, 0.0) if pass_speed_m_s > 0 else dist_h
    vh_cap = min(
        speed_h_m_s,
        limits.speed_h_m_s,
        math.sqrt(pass_speed_m_s**2 + 2.0 * 0.8 * limits.accel_h_m_s2 * ramp_m),
        pass_speed_m_s + gain_1_s * ramp_m,
    )
    if pass_speed_m_s > 0:
        # flown through: on the straight line up to the waypoint, no vertical stop there
        vz_cap = v_max_z
    else:
        vz_cap = min(v_max_z, math.sqrt(2.0 * 0.8 * limits.accel_v_m_s2 * abs(dz)),
                     gain_1_s * abs(dz))
    out = np.zeros(3)
    if dist_h > 0.05 and vh_cap > 1e-6:
        vz = dz * vh_cap / dist_h  # stay on the straight line: arrive together
        vh = vh_cap
        if abs(vz) > vz_cap:
            if abs(dz) > LINE_TOLERANCE_M:
                vh *= vz_cap / abs(vz)
            vz = math.copysign(vz_cap, dz)
        out[0], out[1] = d[0] / dist_h * vh, d[1] / dist_h * vh
        out[2] = vz
    else:
        out[0], out[1] = d[0] * gain_1_s, d[1] * gain_1_s
        out[2] = math.copysign(vz_cap, dz)
    return out
