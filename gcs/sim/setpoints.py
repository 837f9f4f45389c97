"""Streamed setpoints: PX4 OFFBOARD and ArduPilot GUIDED, each with its own rules.

A setpoint (SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, or the in-process link) carries a
position, a velocity and an acceleration, any of them absent (its ``type_mask``). The vehicle
follows it with its position controller — the velocity command is the velocity feed-forward, the
acceleration feed-forward times the velocity loop's lag, plus :data:`POSITION_GAIN_1_S` times the
position error (PX4's MPC_XY_P / ArduPilot's PSC_POSXY_P, about 1/s) — and the airframe's speed
and acceleration limits do the rest (:class:`~gcs.sim.model.Multicopter`). A position alone is
flown to on a straight line and held.

When the setpoints stop, the two autopilots differ:

- PX4 (OFFBOARD): switching in needs setpoints arriving (> 2 Hz) already; after
  ``COM_OF_LOSS_T`` seconds without one, the failsafe does ``COM_OBL_RC_ACT``
  (:meth:`SetpointFollower.loss_mode`): position / altitude / stabilised mode when the pilot's
  sticks are there, else Hold; Return; Land; Hold; or motors off (terminate, disarm).
- ArduPilot (GUIDED): a position target is kept and flown to; with a velocity (and
  acceleration) the target moves on along it (ArduCopter's pos-vel-accel target), and after
  ``GUID_TIMEOUT`` seconds without an update the velocity and acceleration are zeroed: the
  vehicle stops where the moving target had got to (a velocity-only target: where it can
  brake to) and holds there in GUIDED.

Times are the vehicle's; :attr:`VehicleBody.manual_timeout_s` stretches the timeouts when the
simulator runs faster than the clients that stream (they send at wall-clock rates). Pure.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.autopilot import POSITION_TARGET_TYPEMASK, Mode, OffboardLossAction
from gcs.sim.mission import RELATIVE_FRAMES
from gcs.sim.vehicle import VehicleBody

Command = tuple[np.ndarray, float | None]

#: Position error to velocity, 1/s (PX4 MPC_XY_P 0.95 / MPC_Z_P 1.0, ArduPilot PSC_POSXY_P 1).
POSITION_GAIN_1_S = 1.0
#: Lag of the airframe's velocity response the acceleration feed-forward makes up for, s
#: (about one physics step: the model reaches a velocity command at its acceleration limit).
ACCEL_LEAD_S = 0.05
#: Setpoints must have arrived this recently (vehicle s, before stretching) to switch to PX4
#: OFFBOARD: PX4 wants more than 2 Hz.
SWITCH_WINDOW_S = 0.5

_NO_POSITION = (POSITION_TARGET_TYPEMASK.X_IGNORE | POSITION_TARGET_TYPEMASK.Y_IGNORE
                | POSITION_TARGET_TYPEMASK.Z_IGNORE)
_NO_VELOCITY = (POSITION_TARGET_TYPEMASK.VX_IGNORE | POSITION_TARGET_TYPEMASK.VY_IGNORE
                | POSITION_TARGET_TYPEMASK.VZ_IGNORE)
_NO_ACCEL = (POSITION_TARGET_TYPEMASK.AX_IGNORE | POSITION_TARGET_TYPEMASK.AY_IGNORE
             | POSITION_TARGET_TYPEMASK.AZ_IGNORE)

_STICK_MODES = {
    OffboardLossAction.POSITION: Mode.POSCTL,
    OffboardLossAction.ALTITUDE: Mode.ALTCTL,
    OffboardLossAction.STABILIZED: Mode.STABILIZED,
}
_AUTO_MODES = {
    OffboardLossAction.RETURN: Mode.RTL,
    OffboardLossAction.LAND: Mode.LAND,
    OffboardLossAction.HOLD: Mode.HOLD,
}


class SetpointFollower:
    """The latest setpoint of one vehicle and how it is followed."""

    def __init__(self, vehicle: VehicleBody):
        self.vehicle = vehicle
        self.position_enu_m: np.ndarray | None = None
        self.velocity_enu_m_s: np.ndarray | None = None
        self.accel_enu_m_s2: np.ndarray | None = None
        self.t_s = -math.inf
        #: Where an ArduPilot target stopped after GUID_TIMEOUT (None: not timed out).
        self._stopped_enu_m: np.ndarray | None = None

    def set(self, *, velocity_enu_m_s=None, position_enu_m=None, accel_enu_m_s2=None) -> None:
        """A new setpoint (ENU m, m/s, m/s²; None: that part absent)."""

        def arr(v):
            return None if v is None else np.asarray(v, dtype=float).reshape(3)

        self.t_s = self.vehicle.t_s
        self.position_enu_m = arr(position_enu_m)
        self.velocity_enu_m_s = arr(velocity_enu_m_s)
        self.accel_enu_m_s2 = arr(accel_enu_m_s2)
        self._stopped_enu_m = None

    def clear(self) -> None:
        """Forget the setpoint (a goto or takeoff replaces it)."""
        self.position_enu_m = self.velocity_enu_m_s = self.accel_enu_m_s2 = None
        self.t_s = -math.inf
        self._stopped_enu_m = None

    @property
    def have(self) -> bool:
        return math.isfinite(self.t_s)

    @property
    def age_s(self) -> float:
        return self.vehicle.t_s - self.t_s

    @property
    def _stretch(self) -> float:
        return max(1.0, self.vehicle.manual_timeout_s)

    @property
    def streaming(self) -> bool:
        """Setpoints arrive often enough to switch to PX4 OFFBOARD."""
        return self.age_s <= SWITCH_WINDOW_S * self._stretch

    @property
    def timeout_s(self) -> float:
        """COM_OF_LOSS_T / GUID_TIMEOUT, stretched for clients slower than the vehicle's clock."""
        return self.vehicle.settings.setpoint_timeout_s * self._stretch

    @property
    def lost(self) -> bool:
        return self.age_s > self.timeout_s

    def loss_mode(self, *, pilot_alive: bool) -> Mode | None:
        """PX4's failsafe mode for COM_OBL_RC_ACT (None: motors off); ``pilot_alive``: manual
        control is arriving."""
        try:
            action = OffboardLossAction(self.vehicle.settings.setpoint_loss_action)
        except ValueError:
            action = OffboardLossAction.HOLD
        if action in _STICK_MODES:
            # Those need the pilot: without manual control PX4 falls back to Hold.
            return _STICK_MODES[action] if pilot_alive else Mode.HOLD
        if action in _AUTO_MODES:
            return _AUTO_MODES[action]
        return None

    # --- following -----------------------------------------------------------------------------
    def command(self, *, moving_target: bool) -> Command:
        """The velocity command that follows the setpoint.

        ``moving_target``: ArduPilot's semantics (the target moves on along the velocity and
        stops after the timeout); PX4 holds the sent position as it is.
        """
        ap = self.vehicle
        pos, vel, acc = self.position_enu_m, self.velocity_enu_m_s, self.accel_enu_m_s2
        if moving_target and (vel is not None or acc is not None) and self.lost:
            if self._stopped_enu_m is None:
                self._stopped_enu_m = (self._target_at(self.timeout_s) if pos is not None
                                       else ap.stopping_point())
            return ap.fly_to(self._stopped_enu_m), None
        if pos is None:
            v = np.zeros(3) if vel is None else vel.copy()
            if acc is not None:
                v += acc * ACCEL_LEAD_S
            return v, None
        if vel is None and acc is None:
            return ap.fly_to(pos), None
        age = self.age_s if moving_target else 0.0
        # ArduCopter shapes its way back to the target with WPNAV_ACCEL; PX4's position loop
        # has only the airframe's (tilt) limit.
        shaping = ap.settings.accel_h_m_s2 if moving_target else ap.body.limits.accel_h_m_s2
        v = (np.zeros(3) if vel is None else vel.copy()) + correction(
            self._target_at(age) - ap.body.pos_enu_m, shaping, ap.body.limits.accel_v_m_s2)
        if acc is not None:
            v += acc * (ACCEL_LEAD_S + age)
        return v, None

    def _target_at(self, age_s: float) -> np.ndarray:
        assert self.position_enu_m is not None
        target = self.position_enu_m.copy()
        if self.velocity_enu_m_s is not None:
            target += self.velocity_enu_m_s * age_s
        if self.accel_enu_m_s2 is not None:
            target += 0.5 * self.accel_enu_m_s2 * age_s**2
        return target


def correction(error_m: np.ndarray, accel_h_m_s2: float, accel_v_m_s2: float) -> np.ndarray:
    """Position-error velocity (m/s ENU) of the position controller: the gain times the error
    (m), never more than can be braked from at ``accel_h_m_s2`` / ``accel_v_m_s2`` (m/s²)
    before the error is gone (sqrt(2 a d), as PX4/ArduPilot limit it)."""
    out = np.zeros(3)
    d_h = float(np.hypot(error_m[0], error_m[1]))
    if d_h > 0:
        v_h = min(POSITION_GAIN_1_S * d_h, math.sqrt(2.0 * 0.8 * accel_h_m_s2 * d_h))
        out[:2] = error_m[:2] / d_h * v_h
    d_v = abs(float(error_m[2]))
    v_v = min(POSITION_GAIN_1_S * d_v, math.sqrt(2.0 * 0.8 * accel_v_m_s2 * d_v))
    out[2] = math.copysign(v_v, float(error_m[2]))
    return out


def _vector(msg, names: tuple[str, str, str], mask: int, ignore: int) -> np.ndarray | None:
    """A NED triple of the message as ENU, or None when its type_mask ignores it."""
    if mask & ignore == ignore:
        return None
    n, e, d = (getattr(msg, k) for k in names)
    return np.array([e, n, -d], dtype=float)


def from_local_ned(follower: SetpointFollower, msg) -> None:
    """SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED: the vehicle's home frame) into
    ``follower``."""
    mask = msg.type_mask
    follower.set(
        position_enu_m=_vector(msg, ("x", "y", "z"), mask, _NO_POSITION),
        velocity_enu_m_s=_vector(msg, ("vx", "vy", "vz"), mask, _NO_VELOCITY),
        accel_enu_m_s2=_vector(msg, ("afx", "afy", "afz"), mask, _NO_ACCEL),
    )


def from_global_int(follower: SetpointFollower, msg) -> None:
    """SET_POSITION_TARGET_GLOBAL_INT into ``follower`` (relative frames: altitude above
    home)."""
    ap = follower.vehicle
    mask = msg.type_mask
    pos = None
    if mask & _NO_POSITION != _NO_POSITION:
        alt = msg.alt
        if msg.coordinate_frame in RELATIVE_FRAMES:
            alt = alt + ap.origin.alt_m + float(ap.home_enu_m[2])
        pos = ap.enu(msg.lat_int / 1e7, msg.lon_int / 1e7, alt)
    follower.set(
        position_enu_m=pos,
        velocity_enu_m_s=_vector(msg, ("vx", "vy", "vz"), mask, _NO_VELOCITY),
        accel_enu_m_s2=_vector(msg, ("afx", "afy", "afz"), mask, _NO_ACCEL),
    )
