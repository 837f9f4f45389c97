"""``gcs fly --goto-start``: vehicles from where they stand to their plans' first points.

After a recorded flight the vehicles stand where they landed. :func:`goto_start` takes each one,
with setpoints, to above its plan's first point at takeoff height before the common start, on
routes deconflicted by altitude layers (:func:`layers`): every vehicle climbs to its own layer
(the takeoff does that), then all fly level in their layers to above their first points, then
all descend there to takeoff height. Each step waits for all, with a deadline.
"""

from __future__ import annotations

import asyncio
from typing import TYPE_CHECKING

import numpy as np

from gcs.core.trajectory import enu_to_geodetic
from gcs.errors import VehicleTimeout
from gcs.fly.follow import SETPOINT_MAX_WALL_HZ
from gcs.link import VehicleLink
from gcs.link.retry import each

if TYPE_CHECKING:
    from gcs.fly.fly import Flight


def layers(takeoff_alt_m: list[float], separation_v_m: float) -> list[float]:
    """Transit heights above home, m: one layer per vehicle, ``separation_v_m`` + 1.5 m apart,
    all above every takeoff height (so no transit crosses a climb or a descent)."""
    step = separation_v_m + 1.5
    base = max(takeoff_alt_m) + step
    return [base + k * step for k in range(len(takeoff_alt_m))]


def geo_of(flight: Flight, enu: np.ndarray) -> tuple[float, float, float]:
    """Latitude, longitude (deg) and AMSL altitude (m) of an ENU point of the flight's frame."""
    lat, lon, alt = enu_to_geodetic(np.asarray(enu, float), flight.origin)
    return float(lat), float(lon), float(alt)


async def goto_start(flight: Flight) -> None:
    """Take every vehicle of ``flight`` to its plan's first point at takeoff height (see the
    module docstring); the vehicles are airborne in their layers."""
    f = flight
    lay = layers(f.takeoff_alt_m, f.V)
    f.say("going to the start: " + ", ".join(
        f"{x.name} at {lay[k]:.1f} m" for k, x in enumerate(f.links)))
    home_alt = [float(p.enu_m[0][2]) for p in f.plans]
    above = [np.array([*p.enu_m[0][:2], h + lay[k]]) for k, (p, h) in
             enumerate(zip(f.plans, home_alt, strict=True))]
    pads = [np.array([*p.enu_m[0][:2], h + f.takeoff_alt_m[k]]) for k, (p, h) in
            enumerate(zip(f.plans, home_alt, strict=True))]
    await each(f.links, lambda x: x.param.configure_setpoint_loss())
    here = [f.position(k) for k in range(len(f.links))]
    await each(f.links, lambda x: x.offboard.start(
        geo_of(f, here[f.links.index(x)]), (0.0, 0.0, 0.0)))
    arrived: list[set[int]] = [set(), set()]
    failed = asyncio.Event()

    async def route(x: VehicleLink) -> None:
        k = f.links.index(x)
        try:
            for phase, target in enumerate((above[k], pads[k])):
                await move(f, k, target)
                arrived[phase].add(k)
                # Wait for the others there, still sending setpoints (offboard / GUIDED
                # would time out otherwise); a vehicle that failed ends the wait.
                while len(arrived[phase]) < len(f.links) and not failed.is_set():
                    await x.offboard.send(geo_of(f, target), (0.0, 0.0, 0.0))
                    await f.fleet.sleep(max(0.1, f.fleet.time_scale / SETPOINT_MAX_WALL_HZ))
                if failed.is_set():
                    return
        except BaseException:
            failed.set()
            raise

    await each(f.links, route)
    f.say("all at their start points")


async def move(flight: Flight, k: int, target: np.ndarray, *, speed_m_s: float = 3.0,
               within_m: float = 1.0) -> None:
    """Fly vehicle ``k`` in a straight line to ``target`` (ENU, m) with setpoints."""
    f = flight
    link = f.links[k]
    start = f.position(k)
    dist = float(np.linalg.norm(target - start))
    dur_s = max(dist / speed_m_s, 0.1)
    vel = (target - start) / dur_s
    t0 = f.fleet.now_s()
    deadline_s = dur_s + 60.0
    while True:
        t = f.fleet.now_s() - t0
        if t > deadline_s:
            raise VehicleTimeout(link.name, f"did not reach its start point within "
                                            f"{deadline_s:.0f} s")
        frac = min(t / dur_s, 1.0)
        sp = start + frac * (target - start)
        v = vel if frac < 1.0 else np.zeros(3)
        await link.offboard.send(geo_of(f, sp), (float(v[1]), float(v[0]), float(-v[2])))
        if frac >= 1.0 and float(np.linalg.norm(f.position(k) - target)) < within_m:
            return
        await f.fleet.sleep(max(0.1, f.fleet.time_scale / SETPOINT_MAX_WALL_HZ))
