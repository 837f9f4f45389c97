"""A raw pymavlink client against the simulator: mission protocol, commands, streams, faults."""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import math

import pymap3d
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.sim import SimFleet
from gcs.sim.fleet import TICK_S

from .simtools import RawClient, horizontal_distance_m, in_virtual_time, wait_until

HOME = (47.397742, 8.545594, 488.0)
SPEEDUP = 10.0
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
REL_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


@contextlib.asynccontextmanager
async def sim_and_client(port: int, **kw):
    kw.setdefault("speedup", SPEEDUP)
    client = await RawClient.listen(port)
    try:
        async with SimFleet(1, base_port=port, home=HOME, **kw) as fleet:
            await client.recv("HEARTBEAT")
            yield fleet, client
    finally:
        client.close()


def latlon(east_m: float, north_m: float) -> tuple[float, float]:
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, 0.0, *HOME)
    return float(lat), float(lon)


async def upload(c: RawClient, items: list[tuple], *, mission_type=0, legacy=False) -> int:
    """Upload (frame, command, p1, p2, lat_deg, lon_deg, z) rows; returns the MISSION_ACK type."""
    c.drain()
    c.send(c.mav.mission_count_encode(1, 1, len(items), mission_type))
    while True:
        m = await c.recv(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"))
        if m.get_type() == "MISSION_ACK":
            return m.type
        assert m.mission_type == mission_type
        frame, cmd, p1, p2, lat, lon, z = items[m.seq]
        if legacy:
            c.send(c.mav.mission_item_encode(1, 1, m.seq, frame, cmd, 0, 1, p1, p2, 0, 0,
                                             lat, lon, z, mission_type))
        else:
            c.send(c.mav.mission_item_int_encode(1, 1, m.seq, frame, cmd, 0, 1, p1, p2, 0, 0,
                                                 round(lat * 1e7), round(lon * 1e7), z,
                                                 mission_type))


async def download(c: RawClient, *, mission_type=0, legacy=False) -> list:
    c.drain()
    c.send(c.mav.mission_request_list_encode(1, 1, mission_type))
    count = (await c.recv("MISSION_COUNT")).count
    items = []
    for seq in range(count):
        if legacy:
            c.send(c.mav.mission_request_encode(1, 1, seq, mission_type))
            items.append(await c.recv("MISSION_ITEM", cond=lambda m, s=seq: m.seq == s))
        else:
            c.send(c.mav.mission_request_int_encode(1, 1, seq, mission_type))
            items.append(await c.recv("MISSION_ITEM_INT", cond=lambda m, s=seq: m.seq == s))
    c.send(c.mav.mission_ack_encode(1, 1, mavlink.MAV_MISSION_ACCEPTED, mission_type))
    return items


def square_mission() -> list[tuple]:
    a, b = latlon(0, 10), latlon(10, 10)
    return [
        (REL, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, *latlon(0, 0), 4.0),
        (REL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1.0, *a, 4.0),
        (mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 3.0, 0, 0, 0),
        (REL, mavlink.MAV_CMD_NAV_LOITER_TIME, 2.0, 0, *b, 4.0),
        (mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_NAV_DELAY, 1.0, 0, 0, 0, 0),
        (REL, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0),
    ]


@in_virtual_time
async def test_legacy_float_mission_round_trip(base_port_for):
    async with sim_and_client(base_port_for(1)) as (_fleet, c):
        items = square_mission()
        assert await upload(c, items, legacy=True) == mavlink.MAV_MISSION_ACCEPTED
        back_float = await download(c, legacy=True)
        back_int = await download(c)
        assert [m.command for m in back_float] == [row[1] for row in items]
        for row, f, i in zip(items, back_float, back_int, strict=True):
            if row[0] == REL:
                assert f.x == pytest.approx(row[4], abs=1e-5)  # float32 degrees: ~0.4 m
                assert abs(i.x - round(row[4] * 1e7)) <= 40 and i.frame == REL_INT
            assert f.z == pytest.approx(row[6])


@in_virtual_time
async def test_fence_and_rally_are_stored_apart_and_clear(base_port_for):
    async with sim_and_client(base_port_for(1)) as (_fleet, c):
        fence = [(mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 50.0, 0,
                  *latlon(0, 0), 0.0)]
        rally = [(REL, mavlink.MAV_CMD_NAV_RALLY_POINT, 0, 0, *latlon(5, 5), 10.0)] * 2
        assert await upload(c, square_mission()) == mavlink.MAV_MISSION_ACCEPTED
        assert await upload(c, fence, mission_type=1) == mavlink.MAV_MISSION_ACCEPTED
        assert await upload(c, rally, mission_type=2) == mavlink.MAV_MISSION_ACCEPTED
        assert len(await download(c)) == 6
        assert len(await download(c, mission_type=1)) == 1
        assert len(await download(c, mission_type=2)) == 2
        c.send(c.mav.mission_clear_all_encode(1, 1, 0))
        assert (await c.recv("MISSION_ACK")).type == mavlink.MAV_MISSION_ACCEPTED
        assert await download(c) == []
        assert len(await download(c, mission_type=2)) == 2


@in_virtual_time
async def test_unsupported_frame_is_refused(base_port_for):
    async with sim_and_client(base_port_for(1)) as (_fleet, c):
        bad = [(mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 5.0)]
        assert await upload(c, bad) == mavlink.MAV_MISSION_UNSUPPORTED_FRAME


@in_virtual_time
async def test_set_current_and_mission_flown_with_items_reached_in_order(base_port_for):
    async with sim_and_client(base_port_for(1)) as (fleet, c):
        items = square_mission()
        assert await upload(c, items) == mavlink.MAV_MISSION_ACCEPTED
        c.send(c.mav.mission_set_current_encode(1, 1, 3))
        assert (await c.recv("MISSION_CURRENT", cond=lambda m: m.seq == 3)).seq == 3
        c.send(c.mav.mission_set_current_encode(1, 1, 0))
        await c.recv("MISSION_CURRENT", cond=lambda m: m.seq == 0)
        await asyncio.sleep(0.5)  # 5 simulated s: past the 3 s until armable
        ack = await c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        ack = await c.command(mavlink.MAV_CMD_MISSION_START, 0, 0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        reached = []
        while len(reached) < len(items):
            m = await c.recv("MISSION_ITEM_REACHED", timeout_s=10)
            reached.append(m.seq)
        assert reached == list(range(len(items)))
        hb = await c.recv("HEARTBEAT", cond=lambda m: not m.base_mode & 128, timeout_s=5)
        assert hb.custom_mode >> 16 & 0xFF == 4  # PX4 AUTO: RTL landed and disarmed
        assert abs(fleet.vehicles[0].true_state().enu_m[:2]).max() < 1.0


@in_virtual_time
async def test_commands_ack_unknown_unsupported_and_autopilot_version(base_port_for):
    async with sim_and_client(base_port_for(1)) as (_fleet, c):
        ack = await c.command(mavlink.MAV_CMD_DO_SET_SERVO, 5, 1500)
        assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED
        ack = await c.command(mavlink.MAV_CMD_REQUEST_MESSAGE,
                              mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        av = await c.recv("AUTOPILOT_VERSION")
        assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        ack = await c.command(mavlink.MAV_CMD_NAV_LAND)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        ack = await c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED


@in_virtual_time
async def test_message_interval_and_sim_timestamps(base_port_for):
    async with sim_and_client(base_port_for(1)) as (_fleet, c):
        ack = await c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                              mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 500_000)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        await c.recv("GLOBAL_POSITION_INT")
        c.drain()
        msgs = [await c.recv("GLOBAL_POSITION_INT") for _ in range(20)]
        dt_ms = sorted(b.time_boot_ms - a.time_boot_ms for a, b in itertools.pairwise(msgs))
        # Messages go out on fleet ticks (10 ms wall = 100 ms simulated at 10x), so each
        # interval is 500 ms give or take a tick; a loaded machine may stall a tick now and then.
        tick_ms = 1000 * SPEEDUP * TICK_S
        assert abs(dt_ms[len(dt_ms) // 2] - 500) <= tick_ms + 5, dt_ms
        # After a stall (a loaded machine) the vehicle catches up, but never closer than half
        # an interval.
        assert dt_ms[0] >= 250 - tick_ms - 5, dt_ms
        # Simulated time runs SPEEDUP times faster than the wall clock (arrival times).
        sim = (msgs[-1].time_boot_ms - msgs[0].time_boot_ms) / 1000.0
        wall = msgs[-1]._wall - msgs[0]._wall
        assert sim / wall == pytest.approx(SPEEDUP, rel=0.25)


@in_virtual_time
async def test_params_list_and_set(base_port_for):
    async with sim_and_client(base_port_for(1), autopilot="ardupilot") as (fleet, c):
        c.send(c.mav.param_request_list_encode(1, 1))
        first = await c.recv("PARAM_VALUE")
        names = {first.param_id}
        while len(names) < first.param_count:
            names.add((await c.recv("PARAM_VALUE")).param_id)
        assert {"WPNAV_SPEED", "RTL_ALT", "SYSID_THISMAV"} <= names
        c.send(c.mav.param_set_encode(1, 1, b"WPNAV_SPEED", 700.0,
                                      mavlink.MAV_PARAM_TYPE_REAL32))
        m = await c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "WPNAV_SPEED")
        assert m.param_value == pytest.approx(700.0)
        assert fleet.vehicles[0].autopilot.vehicle.settings.cruise_h_m_s == pytest.approx(7.0)


@in_virtual_time
async def test_ardupilot_answers_the_gcs_sysid_parameter_it_has(base_port_for):
    # ArduCopter 4.5 names the GCS whose manual input it takes SYSID_MYGCS (default 255): gcs
    # sets it before `gcs pilot` flies, which timed out on the simulator
    from gcs.autopilot import ArduPilot

    assert "SYSID_MYGCS" in ArduPilot.gcs_sysid_params
    async with sim_and_client(base_port_for(1), autopilot="ardupilot") as (_fleet, c):
        c.send(c.mav.param_request_read_encode(1, 1, b"SYSID_MYGCS", -1))
        m = await c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "SYSID_MYGCS")
        assert m.param_value == 255
        c.send(c.mav.param_set_encode(1, 1, b"SYSID_MYGCS", 245, mavlink.MAV_PARAM_TYPE_INT32))
        m = await c.recv("PARAM_VALUE", cond=lambda m: m.param_id == "SYSID_MYGCS")
        assert m.param_value == 245


@in_virtual_time
async def test_ardupilot_home_at_seq0_and_custom_modes(base_port_for):
    async with sim_and_client(base_port_for(1), autopilot="ardupilot") as (_fleet, c):
        hb = await c.recv("HEARTBEAT")
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        placeholder = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 0)
        items = [placeholder, *square_mission()]
        assert await upload(c, items) == mavlink.MAV_MISSION_ACCEPTED
        back = await download(c)
        assert back[0].x == round(HOME[0] * 1e7) and back[0].z == pytest.approx(HOME[2], abs=0.1)
        for mode in (4, 5, 16, 6, 9):  # GUIDED LOITER POSHOLD RTL LAND
            ack = await c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, mode)
            if mode in (6,):
                assert ack.result == mavlink.MAV_RESULT_FAILED  # RTL needs to be armed
                continue
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED
            await c.recv("HEARTBEAT", cond=lambda m, k=mode: m.custom_mode == k)


@in_virtual_time
async def test_ardupilot_quiet_until_streams_requested(base_port_for):
    async with sim_and_client(base_port_for(1), autopilot="ardupilot",
                              quiet_streams=True) as (_fleet, c):
        c.drain()
        await asyncio.sleep(0.3)
        kinds = set()
        while not c.queue.empty():
            kinds.add(c.queue.get_nowait().get_type())
        assert "GLOBAL_POSITION_INT" not in kinds and "HEARTBEAT" in kinds
        c.send(c.mav.request_data_stream_encode(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 5, 1))
        await c.recv("GLOBAL_POSITION_INT", timeout_s=2)


@in_virtual_time
async def test_fault_link_silence(base_port_for):
    async with sim_and_client(base_port_for(1)) as (fleet, c):
        fleet.vehicles[0].faults.link_silence(10.0)  # simulated s = 1 wall s at 10x
        await asyncio.sleep(0.05)
        c.drain()
        t0 = asyncio.get_running_loop().time()
        await c.recv("HEARTBEAT", timeout_s=5)
        gap = asyncio.get_running_loop().time() - t0
        assert 0.7 < gap < 2.0, gap


@in_virtual_time
async def test_fault_gps_glitch_moves_reported_not_true_position(base_port_for):
    async with sim_and_client(base_port_for(1)) as (fleet, c):
        v = fleet.vehicles[0]
        before = await c.recv("GLOBAL_POSITION_INT")
        v.faults.gps_glitch(50.0, 5.0)
        await asyncio.sleep(0.05)
        c.drain()
        during = await c.recv("GLOBAL_POSITION_INT")
        _e, n, _ = pymap3d.geodetic2enu(during.lat / 1e7, during.lon / 1e7, HOME[2],
                                       before.lat / 1e7, before.lon / 1e7, HOME[2])
        assert n == pytest.approx(50.0, abs=3.0)
        assert abs(v.true_state().enu_m[1]) < 1e-6
        await asyncio.sleep(0.6)
        c.drain()
        after = await c.recv("GLOBAL_POSITION_INT")
        assert abs(after.lat - before.lat) < 50  # within ~0.5 m again


@in_virtual_time
async def test_every_offered_message_can_be_requested(base_port_for):
    async with sim_and_client(base_port_for(1)) as (fleet, c):
        ids = sorted(fleet.vehicles[0].endpoint.telemetry.builders)
        assert len(ids) >= 20
        for msg_id in ids:
            ack = await c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, msg_id)
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED
            await c.recv(mavlink.mavlink_map[msg_id].msgname)
        ack = await c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_DEBUG)
        assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED


@in_virtual_time
async def test_upload_survives_a_lost_item_and_a_lost_ack(base_port_for):
    async with sim_and_client(base_port_for(1)) as (fleet, c):
        items = square_mission()[:3]
        c.drain()
        c.send(c.mav.mission_count_encode(1, 1, len(items), 0))
        first = await c.recv("MISSION_REQUEST_INT")
        assert first.seq == 0
        t0 = asyncio.get_running_loop().time()
        again = await c.recv("MISSION_REQUEST_INT")  # we "lost" it: the vehicle asks again
        assert again.seq == 0 and asyncio.get_running_loop().time() - t0 >= 0.2

        def item_msg(seq):
            frame, cmd, p1, p2, lat, lon, z = items[seq]
            return c.mav.mission_item_int_encode(1, 1, seq, frame, cmd, 0, 1, p1, p2, 0, 0,
                                                 round(lat * 1e7), round(lon * 1e7), z, 0)

        for seq in range(len(items)):
            c.send(item_msg(seq))
            if seq < len(items) - 1:
                await c.recv("MISSION_REQUEST_INT", cond=lambda m, s=seq: m.seq == s + 1)
        assert (await c.recv("MISSION_ACK")).type == mavlink.MAV_MISSION_ACCEPTED
        c.send(item_msg(len(items) - 1))  # as if our ACK was lost
        assert (await c.recv("MISSION_ACK")).type == mavlink.MAV_MISSION_ACCEPTED
        assert len(fleet.vehicles[0].autopilot.executor.store.items) == len(items)


@in_virtual_time
async def test_target_host_by_name_and_bad_host(base_port_for):
    from gcs.errors import SimError

    async with sim_and_client(base_port_for(1), target_host="localhost") as (_fleet, c):
        assert (await c.recv("HEARTBEAT")).autopilot == mavlink.MAV_AUTOPILOT_PX4
    with pytest.raises(SimError, match="cannot resolve"):
        SimFleet(1, target_host="no-such-host.invalid")


async def armed_in_air(fleet, c, alt_m: float = 4.0) -> None:
    """Arm and take off (PX4: NAV_TAKEOFF in a relative frame via COMMAND_INT), wait for it."""
    v = fleet.vehicles[0]
    await wait_until(lambda: _now(v.autopilot.ready), timeout_s=5, what="armable")
    assert (await c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)).result == 0
    c.send(c.mav.command_int_encode(1, 1, REL_INT, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0,
                                    math.nan, 0, 0, alt_m))
    assert (await c.recv("COMMAND_ACK")).result == mavlink.MAV_RESULT_ACCEPTED
    await wait_until(lambda: _now(v.true_state().enu_m[2] >= alt_m - 0.3), timeout_s=5,
                     what="takeoff altitude")


async def _now(value: bool) -> bool:
    return bool(value)


@in_virtual_time
async def test_fault_rejected_upload_then_accepted(base_port_for):
    async with sim_and_client(base_port_for(1)) as (fleet, c):
        fleet.vehicles[0].faults.reject_next_upload()
        assert await upload(c, square_mission()) == mavlink.MAV_MISSION_DENIED
        assert await upload(c, square_mission()) == mavlink.MAV_MISSION_ACCEPTED


@in_virtual_time
async def test_fault_denied_mission_start_once(base_port_for):
    async with sim_and_client(base_port_for(1)) as (fleet, c):
        assert await upload(c, square_mission()) == mavlink.MAV_MISSION_ACCEPTED
        await armed_in_air(fleet, c)
        fleet.vehicles[0].faults.deny_next_mission_start()
        assert (await c.command(mavlink.MAV_CMD_MISSION_START)).result == \
            mavlink.MAV_RESULT_DENIED
        assert (await c.command(mavlink.MAV_CMD_MISSION_START)).result == \
            mavlink.MAV_RESULT_ACCEPTED
        assert fleet.vehicles[0].true_state().mode == "AUTO.MISSION"


@in_virtual_time
async def test_fault_low_battery_in_the_air_returns_to_launch(base_port_for):
    async with sim_and_client(base_port_for(1)) as (fleet, c):
        await armed_in_air(fleet, c)
        fleet.vehicles[0].faults.low_battery()
        hb = await c.recv("HEARTBEAT", cond=lambda m: m.custom_mode == (4 << 16) | (5 << 24))
        assert hb.system_status == mavlink.MAV_STATE_CRITICAL
        bat = await c.recv("BATTERY_STATUS")
        assert bat.battery_remaining < 15


@in_virtual_time
async def test_ground_truth_is_exact_while_the_reported_position_wanders(base_port_for):
    async with sim_and_client(base_port_for(1), gps_noise_m=3.0, seed=9) as (fleet, c):
        ack = await c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                              mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 200_000)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        errors = []
        for _ in range(10):
            p = await c.recv("GLOBAL_POSITION_INT")
            errors.append(horizontal_distance_m(p.lat / 1e7, p.lon / 1e7, *HOME[:2]))
            await asyncio.sleep(0.1)
        assert max(errors) > 0.5
        g = await c.recv("HIL_STATE_QUATERNION")
        t = fleet.vehicles[0].true_state()
        assert horizontal_distance_m(g.lat / 1e7, g.lon / 1e7, t.lat_deg, t.lon_deg) < 0.01


@pytest.mark.parametrize(("flavour", "altctl"), [("px4", (1, 2, 0)), ("ardupilot", (1, 2, 0))])
@in_virtual_time
async def test_altitude_control_throttle_climbs_and_centred_holds(flavour, altctl,
                                                                 base_port_for):
    async with sim_and_client(base_port_for(1), autopilot=flavour) as (fleet, c):
        v = fleet.vehicles[0]
        if flavour == "ardupilot":
            assert (await c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)).result == 0  # GUIDED
        await armed_in_air(fleet, c, 3.0)
        assert (await c.command(mavlink.MAV_CMD_DO_SET_MODE, *altctl)).result == 0
        assert v.true_state().mode in ("ALTCTL", "ALT_HOLD")
        start = v.true_state().enu_m[2]
        for _ in range(10):  # throttle up for 1 simulated s a tick
            c.send(c.mav.manual_control_encode(1, 0, 0, 900, 0, 0))
            await asyncio.sleep(0.01)
        assert v.true_state().enu_m[2] - start > 0.3
        for _ in range(30):
            c.send(c.mav.manual_control_encode(1, 0, 0, 500, 0, 0))
            await asyncio.sleep(0.01)
        a = v.true_state().enu_m[2]
        await asyncio.sleep(0.3)
        assert abs(v.true_state().enu_m[2] - a) < 0.3
