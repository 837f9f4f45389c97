"""The in-process vehicle link (gcs.sim.inprocess) in virtual time: what a ground station sees
through MAVSDK, without sockets, for both autopilots."""

from __future__ import annotations

import asyncio
import contextlib
import math
import time

import numpy as np
import pymap3d
import pytest

from gcs.autopilot import ARDUPILOT, MAV_CMD, MAV_FRAME, PX4, MissionItem, Mode, autopilot_for
from gcs.core.motion import fly
from gcs.core.profile import BUILTIN
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.errors import CommandRejected, LinkLost, VehicleTimeout
from gcs.export import mission_items
from gcs.sim import SimFleet
from gcs.sim.inprocess import InProcessLink, in_process_links

from .simtools import horizontal_distance_m, in_virtual_time

HOME = (47.397742, 8.545594, 488.0)
FLAVOURS = ["px4", "ardupilot"]


async def until(predicate, *, timeout_s: float, what: str, poll_s: float = 0.05) -> float:
    """Wait (loop time) until ``predicate()``; the loop time it became true."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not predicate():
        if loop.time() > deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(poll_s)
    return loop.time()


@contextlib.asynccontextmanager
async def running(*links: InProcessLink):
    """Links running (telemetry, stepping) until the block ends; waits for the first report."""
    async with asyncio.TaskGroup() as tg:
        tasks = [tg.create_task(link.run()) for link in links]
        try:
            await until(lambda: all(x.telemetry.state.link_alive and x.telemetry.state.has_position
                                    for x in links),
                        timeout_s=5, what="first telemetry")
            yield links
        finally:
            for t in tasks:
                t.cancel()


def at(east_m: float, north_m: float) -> tuple[int, int]:
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, 0.0, *HOME)
    return round(lat * 1e7), round(lon * 1e7)


def square(flavour: str) -> list[MissionItem]:
    """Takeoff, speed, waypoint (hold 2.7 s, z 3.099 m), waypoint, land, as export lays it out."""
    rel, mis = MAV_FRAME.GLOBAL_RELATIVE_ALT, MAV_FRAME.MISSION
    rows = [(rel, MAV_CMD.NAV_TAKEOFF, 0.0, 0.0, *at(0, 0), 3.0),
            (mis, MAV_CMD.DO_CHANGE_SPEED, 1.0, 5.0, 0, 0, 0.0),
            (rel, MAV_CMD.NAV_WAYPOINT, 2.7, 1.0, *at(0, 15), 3.099),
            (rel, MAV_CMD.NAV_WAYPOINT, 0.0, 1.0, *at(10, 15), 4.0),
            (rel, MAV_CMD.NAV_LAND, 0.0, 0.0, *at(10, 15), 0.0)]
    if autopilot_for(flavour).home_at_seq0:
        rows.insert(0, (MAV_FRAME.GLOBAL, MAV_CMD.NAV_WAYPOINT, 0.0, 0.0, *at(0, 0), HOME[2]))
    return [MissionItem(k, int(f), int(c), int(k == 0), 1, p1, p2, 0.0, 0.0, x, y, z)
            for k, (f, c, p1, p2, x, y, z) in enumerate(rows)]


async def take_off(link: InProcessLink, alt_m: float = 3.0) -> None:
    await until(lambda: link.telemetry.state.health_ok, timeout_s=10, what="armable")
    await link.action.arm()
    await link.action.takeoff(alt_m)
    await until(lambda: link.telemetry.state.rel_alt_m > alt_m - 0.5, timeout_s=10, what="takeoff")


@pytest.mark.parametrize("flavour", FLAVOURS)
@in_virtual_time
async def test_arm_takeoff_land(flavour):
    link = InProcessLink("a", flavour, HOME, ready_after_s=3.0, gps_noise_m=0.3)
    async with running(link):
        s = link.telemetry.state
        assert s.mode == autopilot_for(flavour).mode_name(autopilot_for(flavour).boot_mode)
        assert not s.health_ok and not s.armed
        assert horizontal_distance_m(s.lat_deg, s.lon_deg, *HOME[:2]) < 3.0
        await take_off(link, 4.0)
        assert s.in_air and s.armed and link.ap.true_state().enu_m[2] > 3.0
        assert s.vehicle_time is not None and s.vehicle_time[0] > 3.0
        await link.action.land()
        await until(lambda: not s.armed, timeout_s=30, what="landed and disarmed")
        assert not link.ap.vehicle.in_air


@in_virtual_time
async def test_arm_before_ready_is_refused_as_the_autopilot_answers():
    link = InProcessLink("a", "px4", HOME, ready_after_s=60.0)
    async with running(link):
        with pytest.raises(CommandRejected) as e:
            await link.action.arm()
        assert e.value.result == "TEMPORARILY_REJECTED"
        assert not link.ap.armed


@pytest.mark.parametrize("flavour", FLAVOURS)
@in_virtual_time
async def test_mission_read_back_is_what_the_autopilot_keeps_and_flies_to_the_end(flavour):
    fw = autopilot_for(flavour)
    link = InProcessLink("a", flavour, HOME, ready_after_s=1.0)
    async with running(link):
        items = square(flavour)
        await link.mission.upload(items)
        back = await link.mission.download()
        # Sent as the MAVSDK link sends (to_wire: ArduPilot gets a quarter centimetre more so
        # that its truncation keeps the centimetre meant), read back as the autopilot keeps it.
        sent = [link.autopilot.to_wire(it) for it in items]
        assert back[fw.compare_from_seq:] == [fw.quantise(it) for it in sent][
            fw.compare_from_seq:]
        wp = back[fw.first_mission_seq + 2]
        if fw is ARDUPILOT:
            assert wp.z == float(np.float32(3.1)) and wp.param1 == 2.0  # cm, whole seconds
            assert back[0].frame == MAV_FRAME.GLOBAL  # home in seq 0
        else:
            assert wp.z == float(np.float32(3.099)) and wp.param1 == float(np.float32(2.7))
        await take_off(link, 3.0)
        await link.mission.set_current_item(fw.first_mission_seq + 1)
        await link.mission.start()
        s = link.telemetry.state
        await until(lambda: s.mission_current == s.mission_total == len(items), timeout_s=60,
                    what="mission progress to the end")
        await until(lambda: not s.armed, timeout_s=30, what="disarmed after the land item")
        t = link.ap.true_state()
        e, n, _ = pymap3d.geodetic2enu(t.lat_deg, t.lon_deg, t.alt_m, *HOME)
        assert abs(e - 10) < 1.0 and abs(n - 15) < 1.0


@pytest.mark.parametrize("flavour", FLAVOURS)
@in_virtual_time
async def test_pause_resume_and_return_to_launch(flavour):
    fw = autopilot_for(flavour)
    link = InProcessLink("a", flavour, HOME, ready_after_s=1.0)
    async with running(link):
        await link.mission.upload(square(flavour))
        await take_off(link, 3.0)
        await link.mission.start()
        enu = link.ap.vehicle.body.pos_enu_m
        await until(lambda: enu[1] > 5.0, timeout_s=20, what="flying the first leg")
        await link.mission.pause()
        await asyncio.sleep(3.0)
        a = enu.copy()
        await asyncio.sleep(3.0)
        assert abs(enu[1] - a[1]) < 0.5 and enu[1] < 14.0, "a paused vehicle kept moving"
        await link.mission.start()
        await until(lambda: enu[0] > 5.0, timeout_s=30, what="resumed mission, second leg")
        await link.action.return_to_launch()
        await until(lambda: link.telemetry.state.mode == fw.mode_name(Mode.RTL), timeout_s=1,
                    what="RTL reported")
        await until(lambda: not link.telemetry.state.armed, timeout_s=60, what="landed home")
        assert math.hypot(enu[0], enu[1]) < 1.0


@pytest.mark.parametrize("flavour", FLAVOURS)
@in_virtual_time
async def test_position_control_sticks_move_and_centred_sticks_hold(flavour):
    link = InProcessLink("a", flavour, HOME, ready_after_s=1.0)
    async with running(link):
        await take_off(link, 4.0)
        await link.manual_control.start()
        enu = link.ap.vehicle.body.pos_enu_m
        start = enu.copy()
        for _ in range(40):  # forward stick for 2 s: the vehicle faces north after takeoff
            await link.manual_control.input(0.6, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.05)
        assert enu[1] - start[1] > 3.0
        for _ in range(60):
            await link.manual_control.input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.05)
        a = enu.copy()
        for _ in range(20):
            await link.manual_control.input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.05)
        assert abs(enu[1] - a[1]) < 0.3 and abs(enu[2] - start[2]) < 1.0


@pytest.mark.parametrize("flavour", FLAVOURS)
@in_virtual_time
async def test_goto_and_speed(flavour):
    link = InProcessLink("a", flavour, HOME, ready_after_s=1.0)
    async with running(link):
        await take_off(link, 3.0)
        await link.action.set_speed(2.0)
        lat, lon, _ = pymap3d.enu2geodetic(-15.0, 10.0, 0, *HOME)
        t0 = asyncio.get_running_loop().time()
        await link.action.goto(float(lat), float(lon), HOME[2] + 6.0)
        enu = link.ap.vehicle.body.pos_enu_m
        t1 = await until(lambda: float(np.linalg.norm(enu - [-15, 10, 6])) < 0.5, timeout_s=30,
                         what="arrival at the goto point")
        assert link.telemetry.state.mode == link.autopilot.mode_name(link.autopilot.goto_mode)
        assert t1 - t0 > 18.0 / 5.0  # no faster than the cruise speed (the goto resets it)


@in_virtual_time
async def test_link_silence_loses_heartbeat_and_commands_time_out():
    link = InProcessLink("a", "px4", HOME, ready_after_s=1.0)
    async with running(link):
        await take_off(link, 3.0)
        link.silence(10.0)
        await until(lambda: not link.telemetry.state.link_alive, timeout_s=5, what="link lost")
        assert link.telemetry.state.link_losses == 1
        with pytest.raises(LinkLost):
            await link.action.hold()
        await until(lambda: link.telemetry.state.link_alive, timeout_s=15, what="link back")
        await link.action.hold()


@in_virtual_time
async def test_a_silent_vehicle_does_not_answer_commands():
    link = InProcessLink("a", "px4", HOME, ready_after_s=1.0)
    async with running(link):
        link.silence(30.0)
        with pytest.raises(VehicleTimeout):
            await link.action.hold()  # heartbeat not timed out yet: each attempt times out


def planned_track() -> Trajectory:
    """Climb by t = 2 s, 30 m north in 6 s (5 m/s), hover 3 s, 20 m east in 5 s (4 m/s)."""
    t = np.array([0.0, 2.0, 8.0, 11.0, 16.0])
    enu = [(0, 0, 0), (0, 0, 5), (0, 30, 5), (0, 30, 5), (20, 30, 5)]
    return Trajectory(t, enu, GeodeticOrigin(*HOME), "leg")


@pytest.mark.parametrize("flavour", FLAVOURS)
@in_virtual_time
async def test_exported_mission_flies_with_the_planned_timing(flavour):
    mission = mission_items(planned_track(), autopilot=flavour, takeoff_alt_m=5.0, end="land")
    link = InProcessLink("a", flavour, HOME, ready_after_s=1.0, seed=8, gps_noise_m=0.3)
    async with running(link):
        await link.mission.upload(mission.items)
        await take_off(link, float(mission.items[mission.takeoff_seq].z))
        await link.mission.set_current_item(mission.start_seq)
        await link.mission.start()
        ap = link.ap
        t0 = ap.vehicle.t_s
        arrivals: dict[str, float] = {}
        north_leaving = pad_left = None
        while ap.armed:
            e, n, _ = ap.vehicle.body.pos_enu_m
            t = ap.vehicle.t_s - t0
            if pad_left is None and ap.executor.store.current > mission.start_seq:
                pad_left = t  # the hold over the pad has ended
            if "north" not in arrivals and abs(n - 30) < 1.0 and abs(e) < 1.0:
                arrivals["north"] = t
            if "north" in arrivals and north_leaving is None and e > 0.2:
                north_leaving = t
            if "east" not in arrivals and abs(e - 20) < 1.0 and abs(n - 30) < 1.0:
                arrivals["east"] = t
            await asyncio.sleep(0.02)
            assert t < 60, "mission not flown within 60 s"
    # Planned on the shared clock (t = 0 at the mission start): hover over the first point
    # until t = 2 s, north point at t = 8 s, hover 3 s, east point at t = 16 s. Starting and
    # stopping take time at the autopilot's acceleration and jerk (this mission is not
    # retimed), so arrivals lag; hovers
    # keep their length (ArduPilot keeps whole seconds: export writes whole-second holds).
    # ArduCopter's WPNAV_JERK (1 m/s³) makes each start and stop ~2 s longer; PX4 slows down
    # on its conservative envelope, speeds up at 0.6 of MPC_ACC_HOR and gets going 0.5 s after
    # the start (gcs.core.motion's PX4 notes), creeping into this mission's 1 m acceptance
    # radius: a little longer.
    assert north_leaving is not None and pad_left is not None
    if autopilot_for(flavour) is ARDUPILOT:
        # ArduCopter flies each leg as its own rest-to-rest S-curve (WPNAV_JERK 1 m/s³: the
        # last metre into the hold takes ~3 s): from the pad on, the times are the planner's
        # model of the same mission's items, within what tests/sim/test_wpnav.py allows.
        # Its first item, over the pad where the vehicle already is, is a leg of a few
        # millimetres, itself a rest-to-rest S-curve of ~0.6 s before the pad hold (the plan
        # has the hold start at t = 0)
        wait = float(mission.items[mission.start_seq].param1)
        assert wait <= pad_left <= wait + 1.0
        want = _model_arrivals(mission.items[mission.start_seq:])
        got = [arrivals["north"], north_leaving, arrivals["east"]]
        np.testing.assert_allclose(np.array(got) - pad_left, want, atol=0.5)
        return
    lag_s = 4.5
    assert 8.0 <= arrivals["north"] <= 8.0 + lag_s
    assert 3.0 <= north_leaving - arrivals["north"] <= 3.8
    assert 16.0 <= arrivals["east"] <= 16.0 + 1.75 * lag_s


def _model_arrivals(items: list[MissionItem]) -> list[float]:
    """When :func:`gcs.core.motion.fly` of the mission's waypoints (ArduPilot profile) first
    comes within 1 m of the north point, leaves it eastwards and reaches the east point, as the
    test above judges the simulated flight (s after leaving the first waypoint)."""
    pts, speeds, holds, speed = [], [], [], 0.0
    for it in items:
        if it.command == MAV_CMD.DO_CHANGE_SPEED:
            speed = float(it.param2)
        elif it.command == MAV_CMD.NAV_WAYPOINT:
            e, n, _ = pymap3d.geodetic2enu(it.x / 1e7, it.y / 1e7, HOME[2], *HOME)
            pts.append((e, n, float(it.z)))
            holds.append(float(it.param1) if pts[1:] else 0.0)
            if len(pts) > 1:
                speeds.append(speed)
    model = fly(np.array(pts), speeds, holds, BUILTIN["ardupilot"], takeoff=False)
    t = np.arange(0.0, model.t_s[-1], 0.01)
    e, n = (np.interp(t, model.t_s, model.enu_m[:, i]) for i in (0, 1))
    north = (np.abs(n - 30) < 1.0) & (np.abs(e) < 1.0)
    leaving = north.cumsum() > 0
    east = (np.abs(e - 20) < 1.0) & (np.abs(n - 30) < 1.0)
    return [float(t[np.argmax(north)]), float(t[np.argmax(leaving & (e > 0.2))]),
            float(t[np.argmax(east)])]


@in_virtual_time
async def test_fleet_without_sockets_runs_on_virtual_time():
    wall0 = time.monotonic()
    async with SimFleet(3, autopilot=["px4", "ardupilot", "px4"], home=HOME, udp=False,
                        ready_after_s=1.0) as fleet:
        links = fleet.links()
        assert [x.autopilot for x in links] == [PX4, ARDUPILOT, PX4]
        async with running(*links):
            async with asyncio.TaskGroup() as tg:
                for x in links:
                    tg.create_task(take_off(x, 5.0))
            await asyncio.sleep(30.0)
            assert all(abs(v.true_state().enu_m[2] - 5.0) < 0.5 for v in fleet.vehicles)
            fleet.vehicles[1].faults.link_silence(5.0)
            await until(lambda: not links[1].telemetry.state.link_alive, timeout_s=5,
                        what="link lost")
            assert links[0].telemetry.state.link_alive
        assert fleet.sim_time_s() >= 30.0
    assert time.monotonic() - wall0 < 10.0  # 30+ simulated seconds of three vehicles


@in_virtual_time
async def test_links_helper_names_and_system_ids():
    links = in_process_links([HOME, HOME], ["px4", "ardupilot"], names=["a", "b"])
    assert [(x.name, x.system_id, x.autopilot.name) for x in links] == [
        ("a", 1, "px4"), ("b", 2, "ardupilot")]
