"""The simulator keeps up: setpoints with each autopilot's semantics and failsafes, pass-through
waypoints, acceleration limits from the vehicle profile, its own clock on the wire, wind."""

from __future__ import annotations

import asyncio
import contextlib
import math

import numpy as np
import pymap3d
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.autopilot import ARDUPILOT, MAV_CMD, MAV_FRAME, PX4, Mode, OffboardLossAction
from gcs.core.motion import fly
from gcs.core.profile import BUILTIN
from gcs.core.trajectory import GeodeticOrigin
from gcs.sim import SimFleet
from gcs.sim.autopilot import ACCEPTED, DENIED, SimAutopilot
from gcs.sim.events import EventKind
from gcs.sim.mission import MissionItem
from gcs.sim.model import Environment

from .simtools import RawClient, in_virtual_time

DT = 0.02
HOME = GeodeticOrigin(47.397742, 8.545594, 488.0)


def hovering(fw=PX4, alt_m: float = 5.0, **env) -> SimAutopilot:
    """A vehicle hovering at ``alt_m`` over home, in its goto mode (HOLD / GUIDED)."""
    ap = SimAutopilot(fw, 1, HOME, np.random.default_rng(0), ready_after_s=0.0,
                      environment=Environment(gps_noise_h_m=0.0, gps_noise_v_m=0.0, **env))
    if fw is ARDUPILOT:
        assert ap.set_mode(Mode.GUIDED) == ACCEPTED
    assert ap.arm() == ACCEPTED
    assert ap.takeoff(HOME.alt_m + alt_m if fw is PX4 else alt_m) == ACCEPTED
    run(ap, 8.0)
    assert abs(ap.vehicle.body.pos_enu_m[2] - alt_m) < 0.3
    return ap


def run(ap: SimAutopilot, seconds: float, each=None) -> None:
    for _ in range(round(seconds / DT)):
        if each is not None:
            each(ap)
        ap.step(DT)


# --- PX4 offboard --------------------------------------------------------------------------------
def test_offboard_needs_a_setpoint_stream_before_the_switch():
    ap = hovering()
    assert ap.set_mode(Mode.OFFBOARD) == DENIED
    ap.setpoints.set(position_enu_m=[0, 0, 5])
    assert ap.set_mode(Mode.OFFBOARD) == ACCEPTED
    assert ap.mode is Mode.OFFBOARD


def moving_setpoint(speed_m_s: float, accel_ff: bool = True):
    """A setpoint flying north at ``speed_m_s`` from the origin, sent every step."""
    def send(ap):
        t = ap.vehicle.t_s - t0[0]
        ap.setpoints.set(position_enu_m=[0, speed_m_s * t, 5],
                             velocity_enu_m_s=[0, speed_m_s, 0],
                             accel_enu_m_s2=[0, 0, 0] if accel_ff else None)
    t0 = [0.0]
    return send, t0


@pytest.mark.parametrize("fw", [PX4, ARDUPILOT])
def test_position_and_velocity_feed_forward_track_a_moving_setpoint(fw):
    ap = hovering(fw)
    send, t0 = moving_setpoint(5.0)
    t0[0] = ap.vehicle.t_s
    send(ap)
    assert ap.set_mode(fw.setpoint_mode) == ACCEPTED
    run(ap, 12.0, send)
    t = ap.vehicle.t_s - t0[0]
    err = ap.vehicle.body.pos_enu_m - [0, 5.0 * t, 5]
    assert float(np.linalg.norm(err)) < 0.3, err  # steady state: on the moving setpoint
    assert ap.vehicle.body.vel_enu_m_s[1] == pytest.approx(5.0, abs=0.1)


def test_position_only_setpoint_is_flown_to_and_held():
    ap = hovering()
    ap.setpoints.set(position_enu_m=[20, 0, 8])
    assert ap.set_mode(Mode.OFFBOARD) == ACCEPTED
    run(ap, 15.0, lambda a: a.setpoints.set(position_enu_m=[20, 0, 8]))
    assert np.allclose(ap.vehicle.body.pos_enu_m, [20, 0, 8], atol=0.2)


@pytest.mark.parametrize("fw", [PX4, ARDUPILOT])
def test_position_velocity_and_acceleration_follow_an_accelerating_setpoint(fw):
    ap = hovering(fw)
    t0 = ap.vehicle.t_s

    def send(a):
        t = a.vehicle.t_s - t0
        a.setpoints.set(position_enu_m=[0, 0.5 * 1.5 * t * t, 5],
                            velocity_enu_m_s=[0, 1.5 * t, 0], accel_enu_m_s2=[0, 1.5, 0])

    send(ap)
    assert ap.set_mode(fw.setpoint_mode) == ACCEPTED
    run(ap, 4.0, send)
    t = ap.vehicle.t_s - t0
    assert ap.vehicle.body.pos_enu_m[1] == pytest.approx(0.5 * 1.5 * t * t, abs=0.3)
    assert ap.vehicle.body.vel_enu_m_s[1] == pytest.approx(1.5 * t, abs=0.2)


def test_offboard_brakes_at_the_tilt_limit_not_mpc_acc_hor():
    # PX4 offboard bypasses the trajectory generator: MPC_ACC_HOR (3 m/s²) does not bound it.
    ap = hovering()
    ap.setpoints.set(velocity_enu_m_s=[0, 8, 0])
    ap.set_mode(Mode.OFFBOARD)
    run(ap, 0.5, lambda a: a.setpoints.set(velocity_enu_m_s=[0, 8, 0]))
    assert ap.vehicle.body.vel_enu_m_s[1] > 0.5 * 3.0 * 1.5  # faster than 3 m/s² would allow
    assert ap.vehicle.body.limits.accel_h_m_s2 == pytest.approx(9.80665, rel=1e-3)  # tan(45°) g
    ap.set_mode(Mode.HOLD)
    assert ap.vehicle.body.limits.accel_h_m_s2 == pytest.approx(3.0)


@pytest.mark.parametrize(("action", "sticks", "expect"), [
    (OffboardLossAction.POSITION, False, Mode.HOLD),  # no RC: Hold instead
    (OffboardLossAction.POSITION, True, Mode.POSCTL),
    (OffboardLossAction.RETURN, False, Mode.RTL),
    (OffboardLossAction.LAND, False, Mode.LAND),
    (OffboardLossAction.HOLD, False, Mode.HOLD),
    (OffboardLossAction.DISARM, False, None),
])
def test_offboard_loss_failsafe_after_com_of_loss_t(action, sticks, expect):
    ap = hovering()
    assert ap.vehicle.set_param("COM_OF_LOSS_T", 1.5)
    assert ap.vehicle.set_param("COM_OBL_RC_ACT", int(action))
    ap.setpoints.set(position_enu_m=[0, 0, 5])
    ap.set_mode(Mode.OFFBOARD)
    last = ap.vehicle.t_s

    def pilot(a):
        if sticks:
            a.sticks.set(0.0, 0.0, 0.5, 0.0)

    run(ap, 1.4, pilot)
    assert ap.mode is Mode.OFFBOARD  # within COM_OF_LOSS_T
    run(ap, 0.3, pilot)
    assert ap.vehicle.t_s - last > 1.5
    if expect is None:
        assert not ap.armed
    else:
        assert ap.mode is expect and ap.armed
    assert any("offboard lost" in e.text for e in ap.vehicle.pop_events())


# --- ArduPilot GUIDED ----------------------------------------------------------------------------
def test_guided_moving_target_stops_after_guid_timeout_and_holds():
    ap = hovering(ARDUPILOT)
    assert ap.vehicle.settings.setpoint_timeout_s == 3.0  # GUID_TIMEOUT default
    ap.setpoints.set(position_enu_m=[0, 0, 5], velocity_enu_m_s=[0, 2, 0])
    run(ap, 2.0)
    assert ap.vehicle.body.vel_enu_m_s[1] > 1.5  # the target moves on along its velocity
    run(ap, 12.0)
    # Stopped where the moving target had got to at the timeout (2 m/s * 3 s), held in GUIDED.
    assert ap.vehicle.body.pos_enu_m[1] == pytest.approx(6.0, abs=0.3)
    assert float(np.hypot(*ap.vehicle.body.vel_enu_m_s[:2])) < 0.05 and ap.mode is Mode.GUIDED


def test_guided_velocity_only_target_stops_after_the_timeout():
    ap = hovering(ARDUPILOT)
    ap.setpoints.set(velocity_enu_m_s=[3, 0, 0])
    run(ap, 2.9)
    assert ap.vehicle.body.vel_enu_m_s[0] == pytest.approx(3.0, abs=0.1)
    run(ap, 6.0)
    assert abs(ap.vehicle.body.vel_enu_m_s[0]) < 0.05
    here = ap.vehicle.body.pos_enu_m.copy()
    run(ap, 3.0)
    assert np.allclose(ap.vehicle.body.pos_enu_m, here, atol=0.05)


def test_guided_position_target_is_kept_without_updates():
    ap = hovering(ARDUPILOT)
    ap.setpoints.set(position_enu_m=[-10, 10, 7])
    run(ap, 20.0)
    assert np.allclose(ap.vehicle.body.pos_enu_m, [-10, 10, 7], atol=0.2)


def test_guided_setpoints_correct_with_the_lean_angle_not_wpnav_accel():
    # ArduCopter's position controller adds its correction to the target's acceleration up to
    # the lean angle (ANGLE_MAX 30°): a vehicle 1.5 m behind a target that accelerates at
    # WPNAV_ACCEL (2.5 m/s², what plans use) still catches up. A goto (WP navigation) is
    # bounded by WPNAV_ACCEL.
    ap = hovering(ARDUPILOT)
    assert ap.vehicle.body.limits.accel_h_m_s2 == pytest.approx(2.5)
    t0 = ap.vehicle.t_s

    def send(a):
        t = a.vehicle.t_s - t0
        a.setpoints.set(position_enu_m=[0, 1.5 + 0.5 * 2.5 * t * t, 5],
                            velocity_enu_m_s=[0, 2.5 * t, 0], accel_enu_m_s2=[0, 2.5, 0])

    send(ap)
    run(ap, 0.1, send)
    tilt_m_s2 = 9.80665 * math.tan(math.radians(30))
    assert ap.vehicle.body.limits.accel_h_m_s2 == pytest.approx(tilt_m_s2)
    run(ap, 2.9, send)
    t = ap.vehicle.t_s - t0
    assert ap.vehicle.body.pos_enu_m[1] == pytest.approx(1.5 + 0.5 * 2.5 * t * t, abs=0.3)
    lat, lon, _ = pymap3d.enu2geodetic(0, 0, 0, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    assert ap.reposition(lat, lon, HOME.alt_m + 5) == ACCEPTED
    run(ap, 0.1)
    assert ap.vehicle.body.limits.accel_h_m_s2 == pytest.approx(2.5)


def test_a_goto_replaces_guided_setpoints():
    ap = hovering(ARDUPILOT)
    ap.setpoints.set(velocity_enu_m_s=[3, 0, 0])
    run(ap, 1.0)
    lat, lon, _ = pymap3d.enu2geodetic(0, -10, 0, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    assert ap.reposition(lat, lon, HOME.alt_m + 5) == ACCEPTED
    run(ap, 15.0)
    assert np.allclose(ap.vehicle.body.pos_enu_m, [0, -10, 5], atol=0.3)


# --- setpoints on the wire -----------------------------------------------------------------------
@contextlib.asynccontextmanager
async def vehicle_and_client(port: int, **kw):
    client = await RawClient.listen(port)
    try:
        async with SimFleet(1, base_port=port, home=(HOME.lat_deg, HOME.lon_deg, HOME.alt_m),
                            ready_after_s=0.5,
                            gps_noise_m=0.0, **kw) as fleet:
            await client.recv("HEARTBEAT")
            yield fleet, client
    finally:
        client.close()


IGNORE_ACCEL = (mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
                | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
                | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
IGNORE_YAW = (mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
              | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)


@in_virtual_time
async def test_local_ned_and_global_int_setpoints_over_mavlink(base_port_for):
    async with vehicle_and_client(base_port_for(1), speedup=5.0) as (fleet, c):
        ap = fleet.vehicles[0].autopilot
        await asyncio.sleep(0.2)
        assert (await c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)).result == 0
        assert (await c.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan,
                                math.nan, HOME.alt_m + 5)).result == 0
        await asyncio.sleep(2.0)
        # position (north 10 m, 6 m up) + velocity feed-forward, no acceleration, NED
        for _ in range(5):
            c.send(c.mav.set_position_target_local_ned_encode(
                0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, IGNORE_ACCEL | IGNORE_YAW,
                10.0, 0.0, -6.0, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0))
            await asyncio.sleep(0.02)
        ack = await c.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6)  # PX4 OFFBOARD
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        sp = ap.setpoints
        assert np.allclose(sp.position_enu_m, [0, 10, 6]) and sp.accel_enu_m_s2 is None
        for _ in range(60):
            c.send(c.mav.set_position_target_local_ned_encode(
                0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, IGNORE_ACCEL | IGNORE_YAW,
                10.0, 0.0, -6.0, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0))
            await asyncio.sleep(0.1)
        assert np.allclose(ap.vehicle.body.pos_enu_m, [0, 10, 6], atol=0.3)
        # GLOBAL_INT, relative altitude, with velocity and acceleration
        lat, lon, _ = pymap3d.enu2geodetic(5, 10, 0, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
        c.send(c.mav.set_position_target_global_int_encode(
            0, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, IGNORE_YAW,
            round(lat * 1e7), round(lon * 1e7), 7.0, 1.0, 2.0, -0.5, 0.1, 0.2, 0.3, 0, 0))
        await asyncio.sleep(0.01)
        assert np.allclose(sp.position_enu_m, [5, 10, 7], atol=0.02)
        assert np.allclose(sp.velocity_enu_m_s, [2.0, 1.0, 0.5])
        assert np.allclose(sp.accel_enu_m_s2, [0.2, 0.1, -0.3])
        # the stream stops: COM_OF_LOSS_T later PX4's failsafe holds (no RC)
        await asyncio.sleep(1.0)
        hb = await c.recv("HEARTBEAT", cond=lambda m: m.custom_mode == (4 << 16) | (3 << 24))
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


# --- pass-through waypoints ----------------------------------------------------------------------
def item(seq, command, *, p1=0.0, p2=0.0, east=0.0, north=0.0, z=5.0) -> MissionItem:
    lat, lon, _ = pymap3d.enu2geodetic(east, north, 0.0, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    frame = MAV_FRAME.MISSION if command == MAV_CMD.DO_CHANGE_SPEED else (
        MAV_FRAME.GLOBAL_RELATIVE_ALT)
    x, y = (0, 0) if frame == MAV_FRAME.MISSION else (round(lat * 1e7), round(lon * 1e7))
    return MissionItem(seq, int(frame), int(command), 0, 1, p1, p2, 0.0, 0.0, x, y, z)


def corner_speed(fw, turn_east_m: float, hold_s: float = 0.0) -> float:
    """Speed when passing the corner waypoint (30 m north), then on to (turn_east_m, 60)."""
    ap = hovering(fw)
    items = [item(0, MAV_CMD.DO_CHANGE_SPEED, p1=1, p2=8.0),
             item(1, MAV_CMD.NAV_WAYPOINT, p1=hold_s, p2=2.0, north=30.0),
             item(2, MAV_CMD.NAV_WAYPOINT, p2=2.0, east=turn_east_m, north=30.0 + (
                 30.0 if turn_east_m == 0 else 0.0)),
             item(3, MAV_CMD.NAV_LAND, east=turn_east_m, north=60.0)]
    if fw is ARDUPILOT:
        items = [item(0, MAV_CMD.NAV_WAYPOINT), *[MissionItem(**{**vars(i), "seq": i.seq + 1})
                                                  for i in items]]
    ap.set_mission(0, items)
    assert ap.start_mission() == ACCEPTED
    corner = fw.first_mission_seq + 1
    at_corner = []

    def watch(a):
        for ev in a.vehicle.pop_events():
            if ev.kind is EventKind.REACHED and ev.seq == corner:
                at_corner.append(float(np.hypot(*a.vehicle.body.vel_enu_m_s[:2])))

    run(ap, 20.0, watch)
    assert at_corner, "corner waypoint not reached"
    return at_corner[0]


def test_arducopter_passes_corners_by_its_overlapping_s_curves():
    # ArduCopter: each 30 m leg its own rest-to-rest S-curve (peak 5.8 m/s, not the 8 asked),
    # the next one overlapping it at the corner: the speed there is the model's
    def model(east):
        pts = [[0, 0, 5], [0, 30, 5], [east, 30 + (30 if east == 0 else 0), 5]]
        return float(fly(pts, [8.0, 8.0], [0, 0, 0], BUILTIN["ardupilot"],
                         takeoff=False).node_speed_m_s[1])

    assert model(0.0) == pytest.approx(5.84, abs=0.01)  # straight on: the legs' own peak
    assert corner_speed(ARDUPILOT, 0.0) == pytest.approx(model(0.0), abs=0.3)
    assert corner_speed(ARDUPILOT, 30.0) == pytest.approx(model(30.0), abs=0.3)
    assert 1.0 < model(30.0) < model(0.0)
    assert corner_speed(ARDUPILOT, 30.0, hold_s=1.0) < 0.5  # a hold: reached at rest


def test_px4_passes_waypoints_corner_at_the_acceleration_limit():
    # (ArduCopter corners by its overlapping S-curves: the test above)
    straight = corner_speed(PX4, 0.0)
    right_angle = corner_speed(PX4, 30.0)
    stop = corner_speed(PX4, 30.0, hold_s=1.0)
    assert straight > 7.0  # flown through at the leg speed
    # PX4 turns at MPC_XY_TRAJ_P (0.5) times MPC_ACC_HOR (3 m/s²)
    a = 0.5 * 3.0
    # PX4 computeMaxSpeedInWaypoint: sqrt(a r tan(alpha / 2)), alpha = 90°, r = 2 m
    # (reached on entering the acceptance radius, at the corner speed)
    assert right_angle == pytest.approx(math.sqrt(a * 2.0), abs=0.3)
    assert stop < 1.0  # stopping: it enters the radius slowing down (and holds there)


# --- acceleration limits from the vehicle profile -----------------------------------------------
@in_virtual_time
async def test_vehicle_profile_sets_the_airframe_limits():
    slow = BUILTIN["px4"].replace(accel_h_m_s2=1.5, speed_h_m_s=6.0, accel_v_m_s2=2.0)
    apm = BUILTIN["ardupilot"]
    async with SimFleet(2, autopilot=["px4", "ardupilot"], udp=False,
                        profiles=[slow, apm]) as fleet:
        px4, ardu = (v.autopilot for v in fleet.vehicles)
        assert px4.vehicle.params["MPC_ACC_HOR"][0] == pytest.approx(1.5)
        assert px4.vehicle.body.limits.accel_h_m_s2 == pytest.approx(1.5)
        assert px4.vehicle.settings.speed_h_m_s == pytest.approx(6.0)
        assert ardu.vehicle.params["WPNAV_ACCEL_Z"][0] == pytest.approx(100.0)
        assert ardu.vehicle.body.limits.accel_v_m_s2 == pytest.approx(1.0)
    with pytest.raises(Exception, match="profile"):
        SimFleet(1, autopilot="px4", profiles=[apm], udp=False)


def test_airframe_acceleration_never_exceeds_the_profile():
    ap = hovering()
    ap.vehicle.apply_profile(BUILTIN["px4"].replace(accel_h_m_s2=1.5))
    lat, lon, _ = pymap3d.enu2geodetic(0, 40, 0, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    ap.reposition(lat, lon, HOME.alt_m + 5)
    peaks = []
    run(ap, 10.0, lambda a: peaks.append(float(np.hypot(*a.vehicle.body.accel_enu_m_s2[:2]))))
    assert max(peaks) <= 1.5 + 1e-6


# --- the vehicle's own clock ---------------------------------------------------------------------
@in_virtual_time
async def test_time_boot_ms_system_time_and_timesync_on_the_vehicle_clock(base_port_for):
    async with vehicle_and_client(base_port_for(1), speedup=4.0) as (fleet, c):
        loop = asyncio.get_running_loop()
        c.drain()
        st1 = await c.recv("SYSTEM_TIME")
        g1 = await c.recv("GLOBAL_POSITION_INT")
        t1 = loop.time()
        await asyncio.sleep(5.0)
        c.drain()
        st2 = await c.recv("SYSTEM_TIME")
        g2 = await c.recv("GLOBAL_POSITION_INT")
        t2 = loop.time()
        # 4 vehicle seconds per loop second, in every stamp
        assert (g2.time_boot_ms - g1.time_boot_ms) / 1000 / (t2 - t1) == pytest.approx(4, rel=0.03)
        assert (st2.time_boot_ms - st1.time_boot_ms) / 1000 / (t2 - t1) == pytest.approx(
            4, rel=0.03)
        # Unix time runs on the same clock: unix - boot is constant
        assert (st2.time_unix_usec - st2.time_boot_ms * 1000) == pytest.approx(
            st1.time_unix_usec - st1.time_boot_ms * 1000, abs=1000)
        c.drain()
        c.send(c.mav.timesync_encode(0, 123456789))
        ts = await c.recv("TIMESYNC")
        assert ts.ts1 == 123456789
        assert ts.tc1 / 1e9 == pytest.approx(fleet.vehicles[0].autopilot.vehicle.t_s, abs=0.1)
        c.send(c.mav.timesync_encode(5, 6))  # an answer is not answered
        with pytest.raises(pytest.fail.Exception):
            await c.recv("TIMESYNC", timeout_s=0.5)


# --- wind ----------------------------------------------------------------------------------------
def test_three_metre_wind_with_one_metre_gusts_is_settable_and_held_against():
    ap = hovering(wind_enu_m_s=[3.0, 0.0, 0.0], gust_std_m_s=1.0)
    assert np.allclose(ap.vehicle.body.env.wind_enu_m_s, [3, 0, 0])
    winds, offsets = [], []
    run(ap, 120.0, lambda a: (winds.append(a.vehicle.body.wind_m_s.copy()),
                              offsets.append(float(np.hypot(*a.vehicle.body.pos_enu_m[:2])))))
    w = np.array(winds)
    assert w[:, 0].mean() == pytest.approx(3.0, abs=0.5)
    assert w[:, :2].std(axis=0).mean() == pytest.approx(1.0, abs=0.4)
    assert max(offsets) > 0.2  # gusts push it off
    assert np.median(offsets) < 2.0  # the position controller holds it near the point


@in_virtual_time
async def test_fleet_and_cli_take_wind_and_gusts():
    from gcs.sim.cli import register  # noqa: F401  (the flags: --wind E N, --gust-m-s)

    async with SimFleet(1, udp=False, wind_enu_m_s=(0.0, 3.0, 0.0), gust_std_m_s=1.0) as f:
        env = f.vehicles[0].autopilot.vehicle.body.env
        assert np.allclose(env.wind_enu_m_s, [0, 3, 0]) and env.gust_std_m_s == 1.0
