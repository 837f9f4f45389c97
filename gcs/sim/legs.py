"""How each simulated autopilot flies a mission's legs: one base class, one class per flavour.

The mission executor (:mod:`gcs.sim.executor`) walks the items; flying from one waypoint-like
item to the next is a :class:`LegFlight`'s, chosen by :func:`leg_flight_for` from the
:class:`gcs.autopilot.Autopilot` imitated:

- :class:`LegFlight` (any autopilot): a straight line to the waypoint with the speed command
  jerk-limited (speeding up at the jerk limit, slowing down into the leg's end on the fastest
  speed from which a jerk-limited change still reaches it), flown through at the speed the
  turn onto the next leg allows (:meth:`LegFlight.pass_speed_m_s`);
- :class:`Px4LegFlight`: PX4's flight task as real PX4 SIH flew it: it slows on its
  conservative envelope, passes a waypoint no faster than it could stop on the next leg,
  speeds up at a share of its acceleration limit and keeps its corner speed while it turns onto
  a leg, and climbs on the same envelope;
- :class:`ArduCopterLegFlight`: its NAV_WAYPOINTs follow the moving target of ArduCopter's
  waypoint navigation (:class:`~gcs.sim.wpnav.WaypointNav`); other items as the base class.

Each works on the vehicle's body only (:class:`~gcs.sim.vehicle.VehicleBody`). Pure, explicit
``dt_s``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gcs.autopilot import MAV_CMD, ArduPilot, Autopilot, Px4
from gcs.autopilot.px4 import MPC_ACC_UP_MAX_M_S2
from gcs.sim.mission import MissionItem, item_target_enu_m
from gcs.sim.vehicle import VehicleBody
from gcs.sim.wpnav import WaypointNav

Command = tuple[np.ndarray, float | None]  # (velocity ENU m/s, yaw rad or None)

#: Of MPC_ACC_HOR, what PX4 speeds up along a leg with (real PX4 SIH reached its mission speed
#: later than the jerk-limited change at the full limit would: its trajectory generator asks
#: for less than the limit while the position loop catches up).
PX4_SPEEDUP_SHARE = 0.6


def reach_m_s(speed_m_s: float, length_m: float, accel_m_s2: float, jerk_m_s3: float) -> float:
    """Fastest speed (m/s) a jerk-limited change from ``speed_m_s`` reaches in ``length_m``.

    A change by ``dv`` at acceleration ``a`` and jerk ``j``: with ``dv >= a^2 / j`` it lasts
    ``dv / a + a / j``, else ``2 sqrt(dv / j)``; its speed is point-symmetric about its middle,
    so it covers the mean of its two speeds times its duration.
    """
    v, a, j = speed_m_s, accel_m_s2, jerk_m_s3
    if length_m <= 0:
        return v
    # full acceleration: dv^2 / (2 a) + dv (v / a + a / (2 j)) + v a / j - L = 0
    qa, qb, qc = 1.0 / (2.0 * a), v / a + a / (2.0 * j), v * a / j - length_m
    dv = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
    if dv >= a * a / j:
        return v + dv
    # a short change, x = sqrt(dv): (2 v + x^2) x / sqrt(j) = L, increasing in x
    lo, hi = 0.0, (length_m * math.sqrt(j)) ** (1.0 / 3.0)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if (2.0 * v + mid * mid) * mid <= length_m * math.sqrt(j):
            lo = mid
        else:
            hi = mid
    return v + lo * lo


def px4_brake_speed_m_s(end_m_s: float, distance_m: float, accel_m_s2: float,
                        jerk_m_s3: float) -> float:
    """PX4's ``computeMaxSpeedFromDistance``: the fastest speed (m/s) it flies ``distance_m``
    before a point it must pass at ``end_m_s``: the positive root of
    ``v^2 + (4 a^2 / j) v - (2 a d + v_end^2) = 0``, never below ``end_m_s``."""
    b = 4.0 * accel_m_s2 * accel_m_s2 / jerk_m_s3
    c = -2.0 * accel_m_s2 * distance_m - end_m_s * end_m_s
    return max(0.5 * (-b + math.sqrt(b * b - 4.0 * c)), end_m_s)


class LegFlight:
    """Flying one mission leg at a time to a waypoint-like item (see the module docstring).

    :meth:`begin` is called as each navigation item starts, :meth:`fly` each step until it
    says the item's position is reached, :meth:`hold` each step of a hold there.
    """

    #: DO_ items run in the same step as the navigation item after them (ArduPilot), rather
    #: than taking a step of their own (PX4).
    do_items_with_next = False

    def __init__(self, vehicle: VehicleBody):
        self.vehicle = vehicle
        self._start = np.zeros(3)
        self._target = np.zeros(3)
        self._after: Sequence[MissionItem] = ()
        #: The leg's jerk-limited horizontal speed command (m/s) and its rate (m/s²).
        self._v_cmd_m_s = 0.0
        self._a_cmd_m_s2 = 0.0

    @property
    def tracks_target(self) -> bool:
        """The position controller follows a moving target of the autopilot's own."""
        return False

    def begin(self, item: MissionItem, start: np.ndarray, target: np.ndarray,
              after: Sequence[MissionItem], speed_m_s: float) -> None:
        """A navigation item starts at ``start`` towards ``target`` (ENU m); ``after`` the
        items after it, ``speed_m_s`` the mission speed now."""
        self._start, self._target, self._after = start, target, after
        self._v_cmd_m_s = float(np.hypot(*self.vehicle.body.vel_enu_m_s[:2]))
        self._a_cmd_m_s2 = 0.0

    def set_speed(self, speed_m_s: float) -> None:
        """DO_CHANGE_SPEED (item or command) in force from now on."""

    def hold(self) -> None:
        """A step of waiting out a hold at the item's position."""

    def fly(self, item: MissionItem, pos: np.ndarray, dt_s: float,
            speed_m_s: float) -> tuple[Command | None, bool]:
        """This step's command towards the item (None: the executor's own) and whether the
        item's position counts as reached."""
        v = self.vehicle
        s = v.settings
        target = self._target
        cmd = item.command
        radius = s.acceptance_radius_m
        if cmd == MAV_CMD.NAV_WAYPOINT and item.param2 > 0:
            radius = item.param2
        hold_s = item.param1 if cmd in (MAV_CMD.NAV_WAYPOINT, MAV_CMD.NAV_LOITER_TIME) else 0.0
        if cmd == MAV_CMD.NAV_LOITER_UNLIM:
            hold_s = math.inf
        d_h = float(np.hypot(*(target[:2] - pos[:2])))
        pass_speed = 0.0 if hold_s > 0 else self.pass_speed_m_s(speed_m_s, radius)
        inside = d_h <= radius and abs(target[2] - pos[2]) <= max(s.alt_acceptance_m, 0.3)
        if inside and pass_speed <= 0 and v.firmware.reaches_waypoint_at_rest:
            # ArduCopter: a stop is reached when its S-curve has ended there
            inside = float(np.hypot(*v.body.vel_enu_m_s[:2])) <= 1.0
        if inside:
            return None, True
        speed = self._leg_speed_m_s(pos, speed_m_s, pass_speed, dt_s)
        vel = v.fly_to(target, speed, pass_speed, pass_at_m=radius)
        return (self._climb(vel, pos), v.yaw_towards(target)), False

    def _climb(self, vel: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """The velocity command's climb (the position controller's own by default)."""
        return vel

    def _goal_m_s(self, cruise_m_s: float, end_m_s: float, left_m: float, pos: np.ndarray,
                  a_m_s2: float, j_m_s3: float) -> tuple[float, float]:
        """The leg's speed goal now (m/s) and the acceleration it speeds up with (m/s²): the
        fastest from which a jerk-limited change still reaches ``end_m_s`` in ``left_m``."""
        return min(cruise_m_s, reach_m_s(end_m_s, left_m, a_m_s2, j_m_s3)), a_m_s2

    def _leg_speed_m_s(self, pos: np.ndarray, cruise_m_s: float, end_m_s: float,
                       dt_s: float) -> float:
        """The leg's horizontal speed command now, with jerk-limited speed changes.

        Both autopilots plan a leg's speed with a jerk limit (PX4: MPC_JERK_AUTO with
        MPC_ACC_HOR; ArduCopter: S-curves from WPNAV_JERK and WPNAV_ACCEL): a change by
        ``dv`` takes ``dv / a + a / j`` seconds, not ``dv / a``. Speeding up (to the mission
        speed, or after a DO_CHANGE_SPEED) ramps the command's rate at the jerk limit; slowing
        down into the leg's end follows :meth:`_goal_m_s`, measured where the vehicle really is.
        """
        s = self.vehicle.settings
        a, j = s.accel_h_m_s2, s.jerk_m_s3
        if a <= 0 or j <= 0:
            return cruise_m_s
        left = float(np.hypot(*(self._target - pos)[:2]))
        goal, a = self._goal_m_s(cruise_m_s, end_m_s, left, pos, a, j)
        v, acc = self._v_cmd_m_s, self._a_cmd_m_s2
        dv = goal - v
        if dv <= 0:
            # slowing down: the envelope is already jerk-limited
            v, acc = goal, 0.0
        else:
            want = min(a, math.sqrt(2.0 * j * dv))  # ends the change with no rate left
            acc = min(acc + j * dt_s, want) if acc < want else want
            v = min(v + acc * dt_s, goal)
        self._v_cmd_m_s, self._a_cmd_m_s2 = v, acc
        return max(v, 0.05)

    def _corner_cap_m_s(self, corner_m_s: float, next_m: float) -> float:
        """The corner speed as the autopilot limits it further, given the next leg's length."""
        return corner_m_s

    def pass_speed_m_s(self, speed_m_s: float, radius_m: float | None = None) -> float:
        """Speed to fly through the current waypoint at (0: stop there).

        A waypoint with no hold time followed by another waypoint is flown through (PX4: its
        acceptance radius; ArduPilot: a "fast waypoint", delay 0, cornered within
        WPNAV_RADIUS). The corner speed is PX4's ``computeMaxSpeedInWaypoint``: the tangential
        speed on the circle inscribed in the corner of opening angle alpha between the legs,
        touching both at ``radius_m`` from the waypoint, at the autopilot's share of the
        horizontal acceleration limit (PX4: MPC_XY_TRAJ_P = 0.5 of MPC_ACC_HOR,
        :attr:`~gcs.autopilot.Autopilot.corner_accel_fraction`):
        ``sqrt(share * a * r * tan(alpha / 2))`` (unlimited on a straight line, 0 for a
        reversal), and never more than the leg's speed. ArduCopter's S-curves corner by jerk
        and acceleration alike; the same formula stands in for them.
        """
        v = self.vehicle
        s = v.settings
        prev, target = self._start, self._target
        radius = s.acceptance_radius_m if radius_m is None else radius_m
        for nxt in self._after:
            if nxt.command == MAV_CMD.DO_CHANGE_SPEED and nxt.param2 > 0:
                speed_m_s = min(speed_m_s, nxt.param2)
                continue
            if nxt.command != MAV_CMD.NAV_WAYPOINT:
                return 0.0
            after = item_target_enu_m(nxt, v.origin, target)
            a, b = (target - prev)[:2], (after - target)[:2]
            na, nb = float(np.hypot(*a)), float(np.hypot(*b))
            if na < 0.5 or nb < 0.5:
                return 0.0
            cos_turn = float(np.clip(a @ b / (na * nb), -1.0, 1.0))
            half_opening = 0.5 * (math.pi - math.acos(cos_turn))
            share = v.firmware.corner_accel_fraction
            corner = math.inf if half_opening >= math.pi / 2 - 1e-6 else math.sqrt(
                max(0.0, share * s.accel_h_m_s2 * radius * math.tan(half_opening)))
            return min(speed_m_s, self._corner_cap_m_s(corner, nb))
        return 0.0


class Px4LegFlight(LegFlight):
    """PX4's mission legs (see the module docstring)."""

    def __init__(self, vehicle: VehicleBody):
        super().__init__(vehicle)
        #: The speed a leg began with, kept while turning onto it (m/s; inf: free).
        self._lock_m_s = math.inf

    def begin(self, item: MissionItem, start: np.ndarray, target: np.ndarray,
              after: Sequence[MissionItem], speed_m_s: float) -> None:
        super().begin(item, start, target, after, speed_m_s)
        # (a leg from a standstill has nothing to turn from)
        self._lock_m_s = self._v_cmd_m_s if self._v_cmd_m_s > 1.0 else math.inf

    def _goal_m_s(self, cruise_m_s: float, end_m_s: float, left_m: float, pos: np.ndarray,
                  a_m_s2: float, j_m_s3: float) -> tuple[float, float]:
        """PX4's leg speed now and the acceleration it speeds up with: its conservative
        slow-down envelope (:func:`px4_brake_speed_m_s`) and :data:`PX4_SPEEDUP_SHARE` of
        MPC_ACC_HOR; while it turns onto a leg it keeps the speed the leg began with."""
        allowed = px4_brake_speed_m_s(end_m_s, left_m, a_m_s2, j_m_s3)
        goal = min(cruise_m_s, allowed)
        if self._lock_m_s < math.inf:
            if self._turning(pos, left_m):
                goal = min(goal, self._lock_m_s)
            else:
                self._lock_m_s = math.inf  # pointing along the leg: free to speed up
        return goal, PX4_SPEEDUP_SHARE * a_m_s2

    def _turning(self, pos: np.ndarray, left_m: float) -> bool:
        """PX4's PositionSmoothing::_isTurning: flying more than ~11° off the direction to
        the waypoint (cos < 0.98) at over 0.2 m/s, outside its acceptance radius. Meanwhile
        it keeps the speed it had when the leg began (a leg after a corner starts at the
        corner speed until the vehicle points along it: real PX4 SIH held ~4 m/s for 1.5 s
        after a 34° turn)."""
        vel = self.vehicle.body.vel_enu_m_s[:2]
        speed = float(np.hypot(*vel))
        if speed <= 1.0 or left_m <= self.vehicle.settings.acceptance_radius_m:
            return False
        to = (self._target - pos)[:2]
        return float(vel @ to) / (speed * left_m) < 0.98

    def _climb(self, vel: np.ndarray, pos: np.ndarray) -> np.ndarray:
        s = self.vehicle.settings
        up = self._target[2] - pos[2]
        if up > 0 and s.jerk_m_s3 > 0:
            # PX4 climbs on its slow-down envelope too (MPC_ACC_UP_MAX, MPC_JERK_AUTO)
            vel[2] = min(vel[2], px4_brake_speed_m_s(0.0, up, MPC_ACC_UP_MAX_M_S2, s.jerk_m_s3))
        return vel

    def _corner_cap_m_s(self, corner_m_s: float, next_m: float) -> float:
        s = self.vehicle.settings
        if s.jerk_m_s3 <= 0:
            return corner_m_s
        # PX4 plans to stop at the waypoint after: no faster than it could on the leg
        return min(corner_m_s, px4_brake_speed_m_s(0.0, next_m, s.accel_h_m_s2, s.jerk_m_s3))


class ArduCopterLegFlight(LegFlight):
    """ArduCopter's mission legs: NAV_WAYPOINTs on its waypoint navigation's moving target."""

    do_items_with_next = True

    def __init__(self, vehicle: VehicleBody):
        super().__init__(vehicle)
        self.nav = WaypointNav(vehicle)
        self._on_nav = False

    @property
    def tracks_target(self) -> bool:
        return self.nav.active

    def begin(self, item: MissionItem, start: np.ndarray, target: np.ndarray,
              after: Sequence[MissionItem], speed_m_s: float) -> None:
        super().begin(item, start, target, after, speed_m_s)
        self._on_nav = item.command == MAV_CMD.NAV_WAYPOINT
        if self._on_nav:
            self.nav.set_destination(target, speed_m_s)
            nxt = self._next_leg(item, speed_m_s)
            if nxt is not None:
                self.nav.set_next(*nxt)

    def set_speed(self, speed_m_s: float) -> None:
        self.nav.set_speed(speed_m_s)

    def hold(self) -> None:
        if self._on_nav:
            self.nav.hold()

    def fly(self, item: MissionItem, pos: np.ndarray, dt_s: float,
            speed_m_s: float) -> tuple[Command | None, bool]:
        """NAV_WAYPOINT: follow the waypoint navigation's target until it counts the waypoint
        reached (passing through: its command goes on, the next leg's target with it)."""
        if not self._on_nav:
            return super().fly(item, pos, dt_s, speed_m_s)
        vel, reached = self.nav.step(dt_s)
        if not reached:
            return (vel, self.vehicle.yaw_towards(self._target)), False
        return (vel, None), True

    def _next_leg(self, item: MissionItem, speed_m_s: float) -> tuple[np.ndarray, float] | None:
        """ArduCopter's next leg after a waypoint it passes through (no hold, a waypoint
        next): its end (ENU m) and speed (the DO_CHANGE_SPEED before it, m/s); None: stop."""
        if item.param1 > 0:
            return None
        for nxt in self._after:
            if nxt.command == MAV_CMD.DO_CHANGE_SPEED:
                if nxt.param2 > 0:
                    speed_m_s = min(nxt.param2, self.vehicle.settings.speed_h_m_s)
                continue
            if nxt.command != MAV_CMD.NAV_WAYPOINT:
                return None
            return item_target_enu_m(nxt, self.vehicle.origin, self._target), speed_m_s
        return None


#: Each autopilot's way of flying mission legs (the nearest class up its tree counts).
LEG_FLIGHTS: dict[type[Autopilot], type[LegFlight]] = {
    Autopilot: LegFlight,
    Px4: Px4LegFlight,
    ArduPilot: ArduCopterLegFlight,
}


def leg_flight_for(vehicle: VehicleBody) -> LegFlight:
    """The :class:`LegFlight` of the autopilot ``vehicle`` imitates."""
    for kind in type(vehicle.firmware).__mro__:
        if kind in LEG_FLIGHTS:
            return LEG_FLIGHTS[kind](vehicle)
    raise TypeError(f"no mission flight for {type(vehicle.firmware).__name__}")
