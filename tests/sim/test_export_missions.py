"""Missions as gcs.export encodes them, flown by the simulator: legs keep the planned timing."""

from __future__ import annotations

import numpy as np
import pytest
from mavsdk.asyncio.plugins.mission_raw import MissionItem as RawItem

from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.sim import SimFleet

from .simtools import wait_until
from .test_mavsdk import HOME, SPEEDUP, connected

export = pytest.importorskip("gcs.export", reason="gcs.export (the mission encoder) is absent")


def planned_track() -> Trajectory:
    """Climb by t = 2 s, 30 m north in 6 s (5 m/s), hover 3 s, 20 m east in 5 s (4 m/s)."""
    t = np.array([0.0, 2.0, 8.0, 11.0, 16.0])
    enu = [(0, 0, 0), (0, 0, 5), (0, 30, 5), (0, 30, 5), (20, 30, 5)]
    return Trajectory(t, enu, GeodeticOrigin(*HOME), "leg")


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
async def test_exported_mission_flies_with_the_planned_timing(flavour, base_port_for):
    track = planned_track()
    mission = export.mission_items(track, autopilot=flavour, takeoff_alt_m=5.0, end="land")
    items = [RawItem(i.seq, i.frame, i.command, i.current, i.autocontinue, i.param1, i.param2,
                     i.param3, i.param4, i.x, i.y, i.z, i.mission_type) for i in mission.items]
    async with SimFleet(1, autopilot=flavour, base_port=base_port_for(1), home=HOME,
                        speedup=SPEEDUP, seed=8) as fleet, connected(fleet) as (c,):
        v = fleet.vehicles[0]
        await c.mission.upload_mission(items)
        await c.wait_armable()
        await c.action.set_takeoff_altitude(float(mission.items[mission.takeoff_seq].z))
        await c.action.arm()
        await c.action.takeoff()

        async def at_altitude():
            return v.true_state().enu_m[2] > 4.6

        await wait_until(at_altitude, timeout_s=5, what="takeoff altitude")
        await c.mission.set_current_mission_item(mission.start_seq)
        await c.mission.start_mission()
        t0 = v.true_state().t_s
        arrivals: dict[str, float] = {}
        north_leaving = None

        async def done():
            nonlocal north_leaving
            s = v.true_state()
            e, n, _ = s.enu_m
            t = s.t_s - t0
            if "north" not in arrivals and abs(n - 30) < 1.0 and abs(e) < 1.0:
                arrivals["north"] = t
            if "north" in arrivals and north_leaving is None and e > 0.2:
                north_leaving = t
            if "east" not in arrivals and abs(e - 20) < 1.0 and abs(n - 30) < 1.0:
                arrivals["east"] = t
            return not s.armed

        await wait_until(done, timeout_s=20, what="mission flown and landed", poll_s=0.01)
    # Planned on the shared clock (t = 0 at the mission start): hover over the first point
    # until t = 2 s, north point at t = 8 s, hover 3 s, east point at t = 16 s. Starting and
    # stopping take time at 3 m/s^2 (PX4's MPC_ACC_HOR), so arrivals lag by about
    # v / (2 a) + v / (1.6 a) ~ 1-2 s; hovers keep their length.
    assert 8.0 <= arrivals["north"] <= 10.0
    assert 3.0 <= north_leaving - arrivals["north"] <= 3.8  # + accelerating off the point
    assert 16.0 <= arrivals["east"] <= 19.0
