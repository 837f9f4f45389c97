"""A scripted pilot: flies a route on a vehicle through manual-control sticks, imperfectly.

To produce recordings like the paper's (an inexperienced pilot, wind, GPS error) without a
person at the sticks, :func:`fly_route` arms and takes off, switches to position control
(MAVSDK ManualControl: ``set_manual_control_input`` + ``start_position_control``) and steers
toward each waypoint of the route in turn, the way a person does: speed that drifts up and down,
a sideways wobble, a late reaction at each waypoint (so it overshoots and comes back), and
altitude held only roughly. It lands at the end.

Imperfections come from an explicit ``numpy.random.Generator``: the same seed flies the same
stick inputs.

Every wait has a deadline (``timeout_s`` for the whole flight); on any exit other than a normal
landing — an error, the deadline, Ctrl-C — a vehicle still in the air is told to land. A link
that goes away ends that vehicle's flight with one :class:`~gcs.errors.LinkLost` line, not an
error per stick message. ArduCopter accepts MANUAL_CONTROL only from the GCS id in its
``MAV_GCS_SYSID`` parameter: the link sets it (:attr:`gcs.autopilot.Autopilot.gcs_sysid_params`).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gcs.core.limits import is_airborne
from gcs.core.trajectory import GeodeticOrigin, geodetic_to_enu
from gcs.errors import GcsError, InputError, LinkLost, VehicleError, VehicleTimeout

#: Lowest height above where it took off that the scripted pilot flies a route at, m.
ROUTE_FLOOR_M = 1.5


@dataclass(frozen=True)
class PilotStyle:
    """How the scripted pilot flies.

    Parameters
    ----------
    speed_m_s : float
        Intended cruise ground speed, m/s.
    speed_jitter : float
        Relative spread of the drifting speed factor (0.2 = +-20 %).
    wobble_m_s : float
        Sideways velocity noise, m/s.
    reaction_s : float
        Delay before the pilot notices a waypoint was reached (overshoot), vehicle seconds.
    accept_m : float
        A waypoint counts as reached within this horizontal distance, metres.
    stick_full_m_s : float
        Horizontal speed at full stick in position control (PX4 MPC_VEL_MANUAL-like), m/s.
    climb_full_m_s : float
        Vertical speed at full throttle deflection, m/s.
    """

    speed_m_s: float = 3.0
    speed_jitter: float = 0.2
    wobble_m_s: float = 0.4
    reaction_s: float = 0.6
    accept_m: float = 1.5
    stick_full_m_s: float = 10.0
    climb_full_m_s: float = 3.0


def route_from_text(text: str) -> np.ndarray:
    """``"E,N,U E,N,U ..."`` (metres from the takeoff point) -> (K, 3) array."""
    try:
        pts = [tuple(float(v) for v in p.split(",")) for p in text.replace(";", " ").split()]
    except ValueError as e:
        raise InputError(f"route must be 'E,N,U E,N,U ...' in metres: {e}") from None
    if not pts or any(len(p) != 3 for p in pts):
        raise InputError("route must be 'E,N,U E,N,U ...' in metres (3 numbers per point)")
    return np.array(pts, dtype=float)


def route_from_track(track, *, min_spacing_m: float = 4.0) -> np.ndarray:
    """Waypoints (ENU m relative to the track's first point) from a recorded/planned track."""
    p = np.asarray(track.enu_m) - np.asarray(track.enu_m)[0]
    keep = [0]
    for k in range(1, len(p)):
        if np.linalg.norm(p[k] - p[keep[-1]]) >= min_spacing_m:
            keep.append(k)
    if keep[-1] != len(p) - 1:
        keep.append(len(p) - 1)
    return p[keep]


async def fly_route(
    link,
    route_enu_m: np.ndarray | Sequence,
    *,
    sleep: Callable[[float], Awaitable[object]],
    style: PilotStyle = PilotStyle(),
    rng: np.random.Generator | None = None,
    takeoff_alt_m: float | None = None,
    rate_hz: float = 20.0,
    timeout_s: float = 600.0,
    land: bool = True,
) -> None:
    """Fly ``route_enu_m`` (metres from where the vehicle stands) with the sticks, then land.

    Parameters
    ----------
    link : VehicleLink
        Connected vehicle, on the ground.
    route_enu_m : array_like, shape (K, 3)
        Waypoints: east, north, up metres relative to the vehicle's position at the start
        (``up`` is height above that point).
    sleep : callable
        ``await sleep(vehicle_seconds)`` (the fleet's clock, so the simulator's speedup counts).
    style : PilotStyle
    rng : numpy.random.Generator
    takeoff_alt_m : float, optional
        Takeoff height, metres; default: the first waypoint's height (at least 2 m).
    rate_hz : float
        Stick updates per vehicle second.
    timeout_s : float
        Deadline for the whole flight, wall seconds.
    land : bool
        Land and wait for disarm at the end.
    """
    rng = rng or np.random.default_rng(0)
    route = np.asarray(route_enu_m, dtype=float).reshape(-1, 3)
    st = link.telemetry.state
    dt = 1.0 / rate_hz
    alt0 = takeoff_alt_m if takeoff_alt_m is not None else max(2.0, float(route[0, 2]))

    try:
        async with asyncio.timeout(timeout_s):
            # ArduCopter needs ~40 s after boot for a position and its pre-arm checks.
            while not (st.has_position and st.health_ok):
                await sleep(0.2)
            origin = GeodeticOrigin(st.lat_deg, st.lon_deg, st.alt_amsl_m)
            await _fly(link, route, sleep=sleep, style=style, rng=rng, alt0=alt0, dt=dt,
                       origin=origin, rate_hz=rate_hz, land=land)
    except TimeoutError:
        await _land_if_flying(link, "deadline")
        raise VehicleTimeout(link.name, f"route not flown within {timeout_s:g} s: landing") \
            from None
    except BaseException as e:
        await _land_if_flying(link, type(e).__name__)
        raise
    finally:
        # The manual-input GCS id was set for this flight only.
        with contextlib.suppress(Exception):
            async with asyncio.timeout(10.0):
                await link.param.restore()


async def _land_if_flying(link, why: str) -> None:
    """Best effort, bounded: a vehicle left in the air after an abort is told to land."""
    st = link.telemetry.state
    if not (st.in_air and st.link_alive):
        return
    try:
        async with asyncio.timeout(5.0):
            await asyncio.shield(link.action.land())
        link.event(f"pilot stopped ({why}): landing")
    except (TimeoutError, GcsError, asyncio.CancelledError):
        link.event(f"pilot stopped ({why}): could not send land")


def _sticks(ve_m_s: float, vn_m_s: float, up_m: float, heading_deg: float,
            style: PilotStyle) -> tuple[float, float, float]:
    """Stick positions (forward, right in [-1, 1], throttle in [0, 1], 0.5 = hold height) that
    fly east / north at ``ve_m_s`` / ``vn_m_s`` and climb towards a point ``up_m`` above."""
    # Body frame from heading (position control sticks are body-relative).
    yaw = math.radians(heading_deg if math.isfinite(heading_deg) else 0.0)
    fwd = vn_m_s * math.cos(yaw) + ve_m_s * math.sin(yaw)
    right = -vn_m_s * math.sin(yaw) + ve_m_s * math.cos(yaw)
    x = max(-1.0, min(1.0, fwd / style.stick_full_m_s))
    y = max(-1.0, min(1.0, right / style.stick_full_m_s))
    climb = max(-style.climb_full_m_s, min(style.climb_full_m_s, 0.8 * up_m))
    z = 0.5 + 0.5 * climb / style.climb_full_m_s
    return x, y, z


async def _fly(link, route, *, sleep, style, rng, alt0, dt, origin, rate_hz, land) -> None:
    st = link.telemetry.state

    def alive() -> None:
        if not st.link_alive:
            raise LinkLost(link.name, "link lost while flying the route")

    def flying() -> None:
        alive()
        if not st.armed:
            raise VehicleError(link.name, "disarmed before the end of the route (landed?)")

    await link.action.arm()
    await link.action.takeoff(alt0)
    while not is_airborne(st.in_air, st.rel_alt_m, alt0):
        alive()
        await sleep(0.1)
    await link.manual_control.start()

    speed_factor = 1.0
    wobble = 0.0
    direction = (0.0, 0.0)  # unit vector the pilot is steering along (E, N)
    for wp in route:
        # A recorded track ends on the ground; the sticks never fly the vehicle below
        # ROUTE_FLOOR_M (it lands with `land` at the end): flown down to its last point, a
        # late position on a loaded machine put it on the ground mid-route, where PX4 disarms
        # and the pilot waited for its deadline.
        wp = np.array([wp[0], wp[1], max(float(wp[2]), ROUTE_FLOOR_M)])
        overshoot_left = None
        while True:
            flying()
            here = geodetic_to_enu(st.lat_deg, st.lon_deg, st.alt_amsl_m, origin)
            to = wp - here
            dist_h = math.hypot(to[0], to[1])
            if overshoot_left is None and dist_h < style.accept_m:
                overshoot_left = style.reaction_s * (0.5 + rng.random())
            if overshoot_left is not None:
                overshoot_left -= dt
                if overshoot_left <= 0:
                    break
            # Speed drifts (Ornstein-Uhlenbeck), the sideways wobble too.
            speed_factor += (1.0 - speed_factor) * 0.5 * dt + \
                style.speed_jitter * math.sqrt(dt) * rng.normal()
            speed_factor = min(max(speed_factor, 0.4), 1.6)
            wobble += -wobble * 0.8 * dt + style.wobble_m_s * math.sqrt(dt) * rng.normal()
            if overshoot_left is None:
                # Slow down near the waypoint, like a person lining up.
                v = style.speed_m_s * speed_factor * min(1.0, dist_h / 4.0 + 0.3)
                ux, uy = (to[0] / dist_h, to[1] / dist_h) if dist_h > 1e-6 else (0.0, 0.0)
                direction = (ux, uy)
            else:
                v = style.speed_m_s * speed_factor  # keeps going: overshoot
            ve = v * direction[0] - wobble * direction[1]
            vn = v * direction[1] + wobble * direction[0]
            await link.manual_control.input(*_sticks(ve, vn, float(to[2]), st.heading_deg, style),
                                            0.0)
            await sleep(dt)
    # Centre the sticks: the vehicle holds position.
    for _ in range(int(rate_hz)):
        alive()
        await link.manual_control.input(0.0, 0.0, 0.5, 0.0)
        await sleep(dt)
    if land:
        await link.action.land()
        while st.in_air or st.armed:
            alive()
            await sleep(0.2)
