"""The scripted pilot: flies the route through the sticks, imperfectly, and lands."""

import asyncio

import numpy as np
import pytest

from gcs.errors import InputError
from gcs.fly.fleet import Fleet
from gcs.record.pilot import PilotStyle, fly_route, route_from_text
from gcs.sim.ports import free_udp_base

SPEEDUP = 5.0


def test_route_from_text():
    r = route_from_text("0,0,5 10,0,5;10,10,8")
    assert r.shape == (3, 3) and r[2].tolist() == [10, 10, 8]
    with pytest.raises(InputError):
        route_from_text("1,2 3,4")
    with pytest.raises(InputError):
        route_from_text("a,b,c")


async def _fly_straight(seed):
    from gcs.sim import SimFleet

    truth = []
    async with SimFleet(1, base_port=free_udp_base(1), speedup=SPEEDUP, seed=0) as sim:
        async with Fleet(sim.endpoints, time_scale=SPEEDUP) as fleet:
            link = fleet.links[0]

            async def sample():
                while True:
                    s = sim.vehicles[0].true_state()
                    truth.append((s.t_s, *s.enu_m, s.mode, s.in_air))
                    await asyncio.sleep(0.02)

            task = asyncio.get_running_loop().create_task(sample())
            try:
                await fly_route(link, [(0, 0, 4), (30, 0, 4)], sleep=fleet.sleep,
                                rng=np.random.default_rng(seed),
                                style=PilotStyle(speed_m_s=3.0, wobble_m_s=0.6),
                                rate_hz=10.0, timeout_s=60)
            finally:
                task.cancel()
            assert not link.state.armed
    return truth


async def test_pilot_flies_route_with_human_imperfections():
    truth = await _fly_straight(seed=5)
    t = np.array([r[0] for r in truth])
    p = np.array([r[1:4] for r in truth], dtype=float)
    p -= p[0]
    manual = np.array([r[4] == "POSCTL" for r in truth])
    assert manual.sum() > 20, "the route is flown in position control (sticks)"
    pm, tm = p[manual], t[manual]
    assert pm[:, 0].max() > 29.0  # reached the far waypoint
    assert pm[:, 0].max() > 30.2  # ... and overshot it, like a person reacting late
    cruise = (pm[:, 0] > 5) & (pm[:, 0] < 25)
    assert np.std(pm[cruise, 1]) > 0.05  # not a ruler-straight line: sideways wobble
    v = np.hypot(*np.diff(pm[cruise, :2], axis=0).T) / np.diff(tm[cruise])
    assert np.std(v) > 0.1  # uneven speed
    assert 1.5 < np.median(v) < 4.5  # around the intended 3 m/s
    assert abs(p[-1, 2]) < 0.5  # landed
