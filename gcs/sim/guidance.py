"""Guidance of the simulated autopilot's own flight modes: return to launch and the sticks.

Each class works on the vehicle's body (:class:`~gcs.sim.vehicle.VehicleBody`), turns one mode
into velocity commands for the airframe and keeps that mode's state
(:class:`RtlPhase` for the return, the held point for the sticks). Pure, explicit ``dt_s``.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from gcs.sim.vehicle import VehicleBody

Command = tuple[np.ndarray, float | None]  # (velocity ENU m/s, yaw rad or None)

#: Stick deflection (of full scale) below which a stick counts as centred.
STICK_DEADZONE = 0.05
#: Sticks as they rest: centred, throttle at mid (hold altitude).
CENTRED = (0.0, 0.0, 0.5, 0.0)


class RtlPhase(enum.Enum):
    """Where a return to launch is."""

    IDLE = enum.auto()  # not returning (or down and done)
    CLIMB = enum.auto()  # up to the return altitude where it is
    RETURN = enum.auto()  # level flight over home
    LAND = enum.auto()  # descent onto home


class ReturnToLaunch:
    """Climb to the return altitude (RTL_RETURN_ALT / RTL_ALT), fly home, land."""

    def __init__(self, vehicle: VehicleBody):
        self.vehicle = vehicle
        self.phase = RtlPhase.IDLE
        self._alt_m = 0.0

    @property
    def landing(self) -> bool:
        return self.phase is RtlPhase.LAND

    def start(self) -> None:
        self.phase = RtlPhase.CLIMB

    def stop(self) -> None:
        self.phase = RtlPhase.IDLE

    def velocity(self) -> Command:
        v = self.vehicle
        pos = v.body.pos_enu_m
        home = v.home_enu_m
        rtl_alt = home[2] + v.settings.rtl_alt_m
        if v.body.landed:
            return np.zeros(3), None
        over_home = float(np.hypot(*(pos[:2] - home[:2]))) < 1
        if self.phase is RtlPhase.CLIMB:
            if pos[2] >= rtl_alt - 0.5 or over_home:
                self.phase = RtlPhase.RETURN
                self._alt_m = pos[2] if over_home else max(pos[2], rtl_alt)
            else:
                return v.fly_to(np.array([pos[0], pos[1], max(rtl_alt, pos[2])])), None
        if self.phase is RtlPhase.RETURN:
            target = np.array([home[0], home[1], self._alt_m])
            if float(np.hypot(*(pos[:2] - home[:2]))) >= 0.5:
                return v.fly_to(target), v.yaw_towards(target)
            v.target_enu_m = target
            v.text("RTL: landing")
        self.phase = RtlPhase.LAND
        if v.target_enu_m is None:
            v.target_enu_m = home.copy()
        return v.land_velocity(), None


class Sticks:
    """MANUAL_CONTROL flying (POSCTL, ALTCTL, MANUAL/STABILIZED)."""

    def __init__(self, vehicle: VehicleBody):
        self.vehicle = vehicle
        self.input = CENTRED
        self.t_s = -math.inf
        self.hold_enu_m: np.ndarray | None = None

    def set(self, x: float, y: float, z: float, r: float) -> None:
        self.input = (x, y, z, r)
        self.t_s = self.vehicle.t_s

    @property
    def alive(self) -> bool:
        """The pilot's input is arriving (MANUAL_CONTROL within the timeout)."""
        return self.vehicle.t_s - self.t_s <= self.vehicle.manual_timeout_s

    @property
    def wants_climb(self) -> bool:
        return self.input[2] > 0.5 + STICK_DEADZONE

    def velocity(self, dt_s: float, *, hold_position: bool) -> Command:
        """The velocity the sticks ask for; ``hold_position``: POSCTL (centred sticks hold the
        position), else only the altitude is held (ALTCTL, MANUAL / STABILIZED)."""
        vb = self.vehicle
        x, y, z, r = self.input
        if vb.t_s - self.t_s > vb.manual_timeout_s:
            x, y, z, r = CENTRED  # no pilot input: sticks taken as centred

        def dz(v: float) -> float:
            return 0.0 if abs(v) < STICK_DEADZONE else v

        x, y, r, thr = dz(x), dz(y), dz(r), dz(z - 0.5) * 2.0
        s = vb.settings
        yaw = vb.body.yaw_rad
        c, sn = math.cos(yaw), math.sin(yaw)
        v = np.zeros(3)
        speed = s.manual_speed_h_m_s
        v[0] = (x * sn + y * c) * speed  # east
        v[1] = (x * c - y * sn) * speed  # north
        v[2] = thr * (s.speed_up_m_s if thr > 0 else s.speed_down_m_s)
        yaw_cmd = None
        if r != 0.0:
            yaw_cmd = yaw + r * vb.body.limits.yaw_rate_rad_s * max(dt_s, 0.02) * 2.0
        if vb.body.landed:
            return (np.array([0.0, 0.0, v[2]]) if v[2] > 0 else np.zeros(3)), None
        pos = vb.body.pos_enu_m
        if hold_position:
            if x == 0.0 and y == 0.0 and thr == 0.0:
                if self.hold_enu_m is None:
                    self.hold_enu_m = vb.stopping_point()
                return vb.fly_to(self.hold_enu_m, s.manual_speed_h_m_s), yaw_cmd
            self.hold_enu_m = None
        elif thr == 0.0:
            if self.hold_enu_m is None:
                self.hold_enu_m = vb.stopping_point()
            v[2] = (self.hold_enu_m[2] - pos[2]) * 1.0
        else:
            self.hold_enu_m = None
        return v, yaw_cmd
