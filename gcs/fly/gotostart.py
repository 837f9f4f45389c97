"""``gcs fly --goto-start``: vehicles from where they stand to their plans' first points.

After a recorded flight the vehicles stand where they landed. :func:`goto_start` takes each one,
with setpoints, to above its plan's first point at takeoff height before the common start, on
routes deconflicted by altitude layers (:func:`layers`): every vehicle climbs to its own layer
(the takeoff does that), then all fly level in their layers to above their first points, then
all descend there to takeoff height. Each step waits for all, with a deadline.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Sequence

import numpy as np

from gcs.core.trajectory import GeodeticOrigin, enu_to_geodetic
from gcs.errors import VehicleTimeout
from gcs.fly.context import FleetClock, FlightPlans, position_enu_m
from gcs.fly.follow import SETPOINT_MAX_WALL_HZ
from gcs.link import VehicleLink
from gcs.link.retry import each


def layers(takeoff_alt_m: list[float], separation_v_m: float) -> list[float]:
    """Transit heights above home, m: one layer per vehicle, ``separation_v_m`` + 1.5 m apart,
    all above every takeoff height (so no transit crosses a climb or a descent)."""
    step = separation_v_m + 1.5
    base = max(takeoff_alt_m) + step
    return [base + k * step for k in range(len(takeoff_alt_m))]


def geo_of(origin: GeodeticOrigin, enu: np.ndarray) -> tuple[float, float, float]:
    """Latitude, longitude (deg) and AMSL altitude (m) of an ENU point of ``origin``'s frame."""
    lat, lon, alt = enu_to_geodetic(np.asarray(enu, float), origin)
    return float(lat), float(lon), float(alt)


async def goto_start(links: Sequence[VehicleLink], fleet: FleetClock, plans: FlightPlans,
                     takeoff_alt_m: Sequence[float], say: Callable[[str], None]) -> None:
    """Take every vehicle (``links[k]`` flies ``plans.tracks[k]``) to its plan's first point at
    its takeoff height (``takeoff_alt_m``, m above home; see the module docstring); the
    vehicles are airborne in their layers."""
    lay = layers(list(takeoff_alt_m), plans.separation.v_m)
    say("going to the start: " + ", ".join(
        f"{x.name} at {lay[k]:.1f} m" for k, x in enumerate(links)))
    home_alt = [float(p.enu_m[0][2]) for p in plans.tracks]
    above = [np.array([*p.enu_m[0][:2], h + lay[k]]) for k, (p, h) in
             enumerate(zip(plans.tracks, home_alt, strict=True))]
    pads = [np.array([*p.enu_m[0][:2], h + takeoff_alt_m[k]]) for k, (p, h) in
            enumerate(zip(plans.tracks, home_alt, strict=True))]
    origin = plans.origin
    await each(links, lambda x: x.param.configure_setpoint_loss())
    here = [position_enu_m(x.telemetry.state, origin) for x in links]
    await each(links, lambda x: x.offboard.start(geo_of(origin, here[list(links).index(x)]),
                                                  (0.0, 0.0, 0.0)))
    arrived: list[set[int]] = [set(), set()]
    failed = asyncio.Event()

    async def route(x: VehicleLink) -> None:
        k = list(links).index(x)
        try:
            for phase, target in enumerate((above[k], pads[k])):
                await move(x, fleet, origin, target)
                arrived[phase].add(k)
                # Wait for the others there, still sending setpoints (offboard / GUIDED
                # would time out otherwise); a vehicle that failed ends the wait.
                while len(arrived[phase]) < len(links) and not failed.is_set():
                    await x.offboard.send(geo_of(origin, target), (0.0, 0.0, 0.0))
                    await fleet.sleep(max(0.1, fleet.time_scale / SETPOINT_MAX_WALL_HZ))
                if failed.is_set():
                    return
        except BaseException:
            failed.set()
            raise

    await each(links, route)
    say("all at their start points")


async def move(link: VehicleLink, fleet: FleetClock, origin: GeodeticOrigin,
               target: np.ndarray, *, speed_m_s: float = 3.0, within_m: float = 1.0) -> None:
    """Fly ``link``'s vehicle in a straight line to ``target`` (ENU m in ``origin``'s frame)
    with setpoints."""
    start = position_enu_m(link.telemetry.state, origin)
    dist = float(np.linalg.norm(target - start))
    dur_s = max(dist / speed_m_s, 0.1)
    vel = (target - start) / dur_s
    t0 = fleet.now_s()
    deadline_s = dur_s + 60.0
    while True:
        t = fleet.now_s() - t0
        if t > deadline_s:
            raise VehicleTimeout(link.name, f"did not reach its start point within "
                                            f"{deadline_s:.0f} s")
        frac = min(t / dur_s, 1.0)
        sp = start + frac * (target - start)
        v = vel if frac < 1.0 else np.zeros(3)
        await link.offboard.send(geo_of(origin, sp), (float(v[1]), float(v[0]), float(-v[2])))
        if (frac >= 1.0
                and float(np.linalg.norm(position_enu_m(link.telemetry.state, origin) - target))
                < within_m):
            return
        await fleet.sleep(max(0.1, fleet.time_scale / SETPOINT_MAX_WALL_HZ))
