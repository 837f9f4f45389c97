"""The simulated ArduCopter's waypoint navigation: the moving target its missions follow.

ArduCopter flies a mission's waypoints by moving a position / velocity / acceleration target
along each leg's own rest-to-rest S-curve and letting its position controller follow it; at a
pass-through waypoint the next leg's S-curve starts while this one slows down and the two add
up. Each leg is a :class:`~gcs.sim.scurve_leg.SCurveLeg` (WPNAV_ACCEL, WPNAV_JERK, jerk ramps
of ``2 ATC_INPUT_TC``), stepped on its own clock. This class keeps the three legs that matter
(the one ending, the current one, the next one) and their clocks:

- :meth:`WaypointNav.set_destination` starts a waypoint item: the preloaded next leg becomes
  the current one (keeping its clock), or, when the last destination was not reached (a jump,
  a mission started), a new leg from the stopping point;
- :meth:`WaypointNav.set_next` preloads the leg after it (a pass-through waypoint);
- :meth:`WaypointNav.step` advances the clocks — slowed as ArduCopter's ``track_dt_scalar``
  does when the vehicle lags its target along the track — starts the next leg when the corner
  check passes, and returns the velocity command (target velocity, position correction,
  acceleration feed-forward) and whether the destination counts as reached.

The corner check (ArduCopter's test for starting the next leg now): this leg is slowing down,
has no more time left than the next leg's speed-up lasts, and the motion at the middle of the
overlap that would follow (this leg ``rem / 2`` before its end, the next ``rem / 2`` into it,
``rem`` the time this one has left) is inside WPNAV_RADIUS of the waypoint, slower than both
legs' speed limits and within the cornering acceleration (WPNAV_ACCEL_C; 0: twice WPNAV_ACCEL)
horizontally and WPNAV_ACCEL_Z vertically. The waypoint counts as reached at the middle of
the overlap.

A speed change (DO_CHANGE_SPEED, item or command) plans legs not started yet again, and
reshapes the current one as ArduCopter does (``SCurve::set_speed_max``): early in its speed-up
it is planned again, in its cruise it gets a jerk-limited change to the new speed where what is
left of it has room for that and the slow-down (:meth:`SCurveLeg.reshaped`), and a
change asked for in between waits for the cruise (ArduCopter also reshapes a speed-up under
way; it tests the room in its own way). Pure, explicit ``dt_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.sim.scurve_leg import SCurveLeg
from gcs.sim.setpoints import ACCEL_LEAD_S, POSITION_GAIN_1_S, correction
from gcs.sim.vehicle import VehicleBody

#: AC_WPNav counts itself inactive when not updated for this long (s).
ACTIVE_S = 0.2
#: The lag test of ``track_dt_scalar`` divides by the target's speed; below this (m/s) the
#: simulated vehicle's gust-driven velocity (the truth, where ArduCopter reads its EKF's
#: smoother estimate) would decide it, and the leg's clock is left to run.
MIN_TRACK_SPEED_M_S = 1.0


def _along(unit: np.ndarray, h: float, up: float, down: float) -> float:
    """A horizontal / up / down limit along a direction (ArduPilot's ``kinematic_limit``)."""
    uh = float(np.hypot(unit[0], unit[1]))
    uz = float(unit[2])
    out = h / uh if uh > 1e-9 else math.inf
    if abs(uz) > 1e-9:
        out = min(out, (up if uz > 0 else down) / abs(uz))
    return out


@dataclass
class _Leg:
    origin: np.ndarray
    dest: np.ndarray
    unit: np.ndarray
    vmax_m_s: float
    curve: SCurveLeg
    t_s: float = 0.0
    started: bool = False

    @property
    def remaining_s(self) -> float:
        return self.curve.duration_s - self.t_s

    def at(self, t_s: float) -> tuple[float, float, float]:
        return self.curve.at(t_s)


class WaypointNav:
    """ArduCopter's AC_WPNav for one simulated vehicle (see the module docstring)."""

    def __init__(self, vehicle: VehicleBody):
        self.vehicle = vehicle
        self.prev: _Leg | None = None
        self.this: _Leg | None = None
        self.next: _Leg | None = None
        self.reached = True
        self._t_last = -math.inf
        self._track_scalar = 1.0
        #: A speed change waiting for the current leg's cruise (m/s).
        self._pending_m_s: float | None = None

    def _vmax(self, unit: np.ndarray, speed_m_s: float) -> float:
        s = self.vehicle.settings
        return min(_along(unit, speed_m_s, s.speed_up_m_s, s.speed_down_m_s),
                   _along(unit, s.speed_h_m_s, s.speed_up_m_s, s.speed_down_m_s))

    def _leg(self, origin: np.ndarray, dest: np.ndarray, speed_m_s: float) -> _Leg:
        s = self.vehicle.settings
        d = dest - origin
        length = float(np.linalg.norm(d))
        if length < 1e-6:  # no leg: ArduCopter's S-curve is empty and done at once
            unit, vmax, accel = np.zeros(3), max(speed_m_s, 0.1), s.accel_h_m_s2
        else:
            unit = d / length
            vmax = self._vmax(unit, speed_m_s)
            accel = _along(unit, s.accel_h_m_s2, s.accel_v_m_s2, s.accel_v_m_s2)
        c = SCurveLeg.rest_to_rest(max(length, 1e-6), vmax, accel, s.jerk_m_s3,
                                   2.0 * s.input_tc_s)
        return _Leg(origin.copy(), dest.copy(), unit, vmax, c)

    @property
    def active(self) -> bool:
        return self.this is not None and self.vehicle.t_s - self._t_last <= ACTIVE_S

    def set_destination(self, dest: np.ndarray, speed_m_s: float) -> None:
        """A waypoint item begins: fly to ``dest`` (ENU m) at ``speed_m_s`` (horizontal).

        A preloaded leg already under way keeps its clock; if it was planned at another speed
        (a speed command replanned it after it was preloaded) it changes to ``speed_m_s`` as
        for a DO_CHANGE_SPEED (:meth:`set_speed`)."""
        nxt = self.next
        replan = False
        if (self.active and self.reached and nxt is not None and self.this is not None
                and np.allclose(nxt.dest, dest)):
            self.prev, self.this = self.this, nxt
            # the leg was preloaded at the speed then in force (a speed command since
            # replanned it): this item's own speed (its DO_CHANGE_SPEED, run as the leg had
            # already started, so it could not reach it) reshapes it now
            replan = bool(np.any(nxt.unit)) and abs(
                nxt.vmax_m_s - self._vmax(nxt.unit, speed_m_s)) > 1e-6
        else:
            origin = (self.this.dest if self.active and self.reached and self.this is not None
                      else self.vehicle.stopping_point())
            if not (self.active and self.reached):
                self._track_scalar = 1.0  # AC_WPNav starts again from the stopping point
            self.prev = self.this if self.active and self.reached else None
            self.this = self._leg(origin, dest, speed_m_s)
        self.this.started = True
        self.next = None
        self.reached = False
        self._pending_m_s = None
        self._t_last = self.vehicle.t_s
        if replan:
            self.set_speed(speed_m_s)

    def hold(self) -> None:
        """The vehicle waits out a waypoint's delay at its destination. ArduCopter's waypoint
        navigation still runs meanwhile, so it stays active: the next leg starts from this
        destination with the clock scalar it had, not from the stopping point."""
        self._t_last = self.vehicle.t_s

    def set_next(self, dest: np.ndarray, speed_m_s: float) -> None:
        """Preload the leg after the current one (its waypoint is passed through)."""
        assert self.this is not None
        self.next = self._leg(self.this.dest, dest, speed_m_s)

    def set_speed(self, speed_m_s: float) -> None:
        """DO_CHANGE_SPEED: legs not started yet are planned again at ``speed_m_s``; the
        current leg too while that changes nothing yet (early in its speed-up), else it changes
        to the new speed once it cruises, if what is left of it has room for the change and
        the slow-down."""
        if self.next is not None and not self.next.started:
            self.next = self._leg(self.next.origin, self.next.dest, speed_m_s)
        this = self.this
        if this is None or self.reached:
            return
        # early in its speed-up the leg planned again at the new speed is where this one is
        # (the same first jerk ramp): it goes on along that one
        new = self._leg(this.origin, this.dest, speed_m_s)
        p0, v0, _ = this.at(this.t_s)
        p1, v1, _ = new.at(this.t_s)
        if abs(p1 - p0) < 0.05 and abs(v1 - v0) < 0.1:
            new.t_s, new.started = this.t_s, True
            self.this = new
            self._pending_m_s = None
            return
        self._pending_m_s = speed_m_s
        self._reshape()

    def _reshape(self) -> None:
        """Apply a pending speed change to the current leg once it cruises (until it slows
        down: then it is too late for this leg)."""
        this, speed = self.this, self._pending_m_s
        if this is None or speed is None or not np.any(this.unit):
            return
        if this.t_s >= this.curve.slow_down_from_s:
            self._pending_m_s = None
            return
        if this.t_s < this.curve.cruise_from_s:
            return  # a speed change under way: wait for its end
        self._pending_m_s = None
        s = self.vehicle.settings
        c = this.curve.reshaped(this.t_s, self._vmax(this.unit, speed),
                                _along(this.unit, s.accel_h_m_s2, s.accel_v_m_s2,
                                       s.accel_v_m_s2), s.jerk_m_s3, 2.0 * s.input_tc_s)
        if c is not None:
            this.curve, this.t_s, this.vmax_m_s = c, 0.0, c.peak_m_s

    def _check_corner(self, this: _Leg, nxt: _Leg) -> bool:
        """ArduCopter's test for starting the next leg now (see the module docstring)."""
        rem = this.remaining_s
        if this.t_s < this.curve.duration_s - this.curve.slow_down_s or \
                rem > nxt.curve.slow_down_s:
            return False
        half = 0.5 * max(rem, 0.0)
        pk, vk, ak = this.at(this.curve.duration_s - half)
        pn, vn, an = nxt.at(half)
        pos = nxt.unit * pn - this.unit * (this.curve.length_m - pk)
        vel = this.unit * vk + nxt.unit * vn
        acc = this.unit * ak + nxt.unit * an
        s = self.vehicle.settings
        corner_m_s2 = s.corner_accel_m_s2 if s.corner_accel_m_s2 > 0 else 2.0 * s.accel_h_m_s2
        return bool(float(np.linalg.norm(pos)) < s.acceptance_radius_m
                    and float(np.linalg.norm(vel)) < min(this.vmax_m_s, nxt.vmax_m_s)
                    and float(np.hypot(acc[0], acc[1])) < corner_m_s2
                    and abs(float(acc[2])) < s.accel_v_m_s2)

    def step(self, dt_s: float) -> tuple[np.ndarray, bool]:
        """Advance ``dt_s``: the velocity command (ENU m/s) and whether the destination is
        reached (a pass-through one at the middle of its overlap, a stop at the end of its
        S-curve once inside the acceptance radius)."""
        ap = self.vehicle
        this = self.this
        assert this is not None
        self._t_last = ap.t_s
        dt = dt_s * self._track_scalar
        self._reshape()
        this = self.this
        assert this is not None
        this.t_s += dt
        if self.prev is not None:
            self.prev.t_s += dt
        nxt = self.next
        if nxt is not None and not nxt.started and self._check_corner(this, nxt):
            nxt.started = True
        if nxt is not None and nxt.started:
            nxt.t_s += dt
        pos, vel, acc = this.origin.copy(), np.zeros(3), np.zeros(3)
        for leg, sign in ((self.prev, -1.0), (this, 1.0), (nxt, 1.0)):
            if leg is None or not leg.started:
                continue
            p, v, a = leg.at(leg.t_s)
            pos += leg.unit * (p - (leg.curve.length_m if sign < 0 else 0.0))
            vel += leg.unit * v
            acc += leg.unit * a
        self._track(pos, vel, dt_s)
        finished = this.remaining_s <= 0 or (
            nxt is not None and nxt.started and nxt.t_s >= this.remaining_s)
        if finished and not self.reached:
            s = ap.settings
            self.reached = nxt is not None or float(
                np.linalg.norm(ap.body.pos_enu_m - this.dest)) <= s.acceptance_radius_m
        err = pos - ap.body.pos_enu_m
        corr = correction(err, ap.settings.accel_h_m_s2, ap.body.limits.accel_v_m_s2)
        return vel + corr + acc * ACCEL_LEAD_S, self.reached

    def _track(self, target_pos: np.ndarray, target_vel: np.ndarray, dt_s: float) -> None:
        """ArduCopter slows the legs' clocks while the vehicle lags its target along the track
        (``track_dt_scalar``, filtered with the time constant WPNAV_ACCEL / WPNAV_JERK)."""
        speed = float(np.linalg.norm(target_vel))
        raw = 1.0
        if speed > MIN_TRACK_SPEED_M_S:
            u = target_vel / speed
            body = self.vehicle.body
            lag = float((target_pos - body.pos_enu_m) @ u)
            along = float(body.vel_enu_m_s @ u)
            raw = min(max(0.05 + (along - POSITION_GAIN_1_S * lag) / speed, 0.0), 1.0)
        s = self.vehicle.settings
        tc = s.accel_h_m_s2 / s.jerk_m_s3 if s.jerk_m_s3 > 0 else 1.0
        self._track_scalar += (raw - self._track_scalar) * min(dt_s / tc, 1.0)
