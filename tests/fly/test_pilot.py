"""The scripted pilot: flies the route through the sticks, imperfectly, and lands."""

import asyncio

import numpy as np
import pytest

from gcs.errors import InputError
from gcs.fly.pilot import PilotStyle, fly_route, route_from_text


def test_route_from_text():
    r = route_from_text("0,0,5 10,0,5;10,10,8")
    assert r.shape == (3, 3) and r[2].tolist() == [10, 10, 8]
    with pytest.raises(InputError):
        route_from_text("1,2 3,4")
    with pytest.raises(InputError):
        route_from_text("a,b,c")


def _fly_straight(seed, autopilot="px4"):
    """Fly 30 m east with the sticks on an in-process vehicle in virtual time; true track."""
    from gcs.core.clock import run_virtual
    from gcs.fly.fleet import LinkFleet
    from tests.fly.inprocess import SimLink

    truth = []

    async def main():
        link = SimLink("v1", autopilot, (47.3977, 8.5456, 488.0), seed=0)
        async with LinkFleet([link]) as fleet:

            async def sample():
                while True:
                    s = link.ap.true_state()
                    truth.append((s.t_s, *s.enu_m, s.mode, s.in_air))
                    await asyncio.sleep(0.02)

            async with asyncio.TaskGroup() as tg:
                task = tg.create_task(sample())
                try:
                    await fly_route(link, [(0, 0, 4), (30, 0, 4)], sleep=fleet.sleep,
                                    rng=np.random.default_rng(seed),
                                    style=PilotStyle(speed_m_s=3.0, wobble_m_s=0.6),
                                    rate_hz=10.0, timeout_s=60)
                finally:
                    task.cancel()
            assert not link.telemetry.state.armed

    run_virtual(main)
    return truth


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_pilot_flies_route_with_human_imperfections(autopilot):
    truth = _fly_straight(seed=5, autopilot=autopilot)
    t = np.array([r[0] for r in truth])
    p = np.array([r[1:4] for r in truth], dtype=float)
    p -= p[0]
    manual = np.array([r[4] in ("POSCTL", "POSHOLD") for r in truth])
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


def test_link_lost_mid_route_ends_with_one_error_and_no_hang():
    from gcs.core.clock import run_virtual
    from gcs.errors import LinkLost
    from gcs.fly.fleet import LinkFleet
    from tests.fly.inprocess import SimLink

    async def main():
        link = SimLink("v1", "ardupilot", (47.3977, 8.5456, 488.0), seed=0)
        async with LinkFleet([link]) as fleet:

            async def cut():
                await fleet.wait_for(lambda: link.telemetry.state.rel_alt_m > 3.5, what="up",
                                     timeout_s=60)
                await fleet.sleep(3.0)
                link.silence(1e6)

            async with asyncio.TaskGroup() as tg:
                tg.create_task(cut())
                with pytest.raises(LinkLost) as ei:
                    await fly_route(link, [(0, 0, 4), (60, 0, 4)], sleep=fleet.sleep,
                                    rng=np.random.default_rng(0), rate_hz=10.0, timeout_s=120)
            return ei.value, fleet.now_s()

    err, t_s = run_virtual(main)
    assert err.vehicle == "v1" and "link lost" in str(err) and "\n" not in str(err)
    assert t_s < 60.0  # ended at the loss, not at the deadline
