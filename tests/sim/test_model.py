"""The pure simulator core stepped by hand: airframe model and autopilot logic, no sockets."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.autopilot import ARDUPILOT, PX4, Mode
from gcs.core.motion import fly
from gcs.core.profile import ARDUPILOT as ARDUPILOT_PROFILE
from gcs.core.profile import PX4 as PX4_PROFILE
from gcs.core.trajectory import GeodeticOrigin
from gcs.sim.autopilot import ACCEPTED, TEMPORARILY_REJECTED
from gcs.sim.autopilot import SimAutopilot as Autopilot
from gcs.sim.events import EventKind
from gcs.sim.mission import MissionItem
from gcs.sim.model import Environment, Limits, Multicopter, velocity_towards

DT = 0.02
HOME = GeodeticOrigin(47.397742, 8.545594, 488.0)


def airborne(rng_seed=0, **env) -> Multicopter:
    body = Multicopter(np.random.default_rng(rng_seed), environment=Environment(**env))
    body.landed = False
    body.pos_enu_m[:] = (0.0, 0.0, 10.0)
    return body


def run(body: Multicopter, seconds: float, cmd) -> list[np.ndarray]:
    out = []
    for _ in range(round(seconds / DT)):
        c = cmd(body) if callable(cmd) else cmd
        body.step(DT, np.asarray(c, dtype=float), armed=True)
        out.append(body.pos_enu_m.copy())
    return out


def test_velocity_response_is_acceleration_limited():
    body = airborne()
    lim = body.limits
    speeds = []
    for _ in range(round(3.0 / DT)):
        body.step(DT, np.array([5.0, 0.0, 0.0]), armed=True)
        speeds.append(body.vel_enu_m_s[0])
    accel = np.diff(speeds) / DT
    assert accel.max() <= lim.accel_h_m_s2 + 1e-6
    assert speeds[round(1.0 / DT) - 1] == pytest.approx(lim.accel_h_m_s2 * 1.0, abs=0.1)
    assert speeds[-1] == pytest.approx(5.0, abs=1e-6)


def test_speed_limits_clip_commands():
    body = airborne()
    run(body, 10.0, [50.0, 0.0, 20.0])
    assert np.hypot(*body.vel_enu_m_s[:2]) == pytest.approx(body.limits.speed_h_m_s)
    assert body.vel_enu_m_s[2] == pytest.approx(body.limits.speed_up_m_s)


def test_flies_a_straight_line_to_the_target_and_stops():
    body = airborne()
    target = np.array([30.0, 40.0, 16.0])  # 50 m horizontally, 6 m up
    lim = Limits()

    def cmd(b):
        return velocity_towards(b.pos_enu_m, target, speed_h_m_s=5.0, limits=lim)

    path = np.array(run(body, 25.0, cmd))
    assert np.linalg.norm(path[-1] - target) < 0.1
    # On the line from start to target: distance to the line stays small.
    start = np.array([0.0, 0.0, 10.0])
    u = (target - start) / np.linalg.norm(target - start)
    off_line = np.linalg.norm((path - start) - np.outer((path - start) @ u, u), axis=1)
    assert off_line.max() < 0.5  # axes accelerate separately: a little off at the start
    speeds = np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1) / DT
    assert speeds.max() <= 5.0 + 1e-6
    # Cruise at the asked speed for most of the leg: 50 m at 5 m/s is 10 s plus ramps.
    arrive = np.argmax(np.linalg.norm(path - target, axis=1) < 0.5) * DT
    assert 10.0 < arrive < 13.0


def test_steady_wind_is_rejected_gusts_push_off():
    calm = airborne(wind_enu_m_s=[5.0, 0.0, 0.0])
    path = np.array(run(calm, 20.0, [0.0, 0.0, 0.0]))
    assert 0.2 < np.abs(path[:, 0]).max() < 10.0  # blown off while the estimate catches up
    assert np.abs(calm.vel_enu_m_s).max() < 0.05  # ... then it holds against the wind
    gusty = airborne(rng_seed=3, gust_std_m_s=2.0)
    target = np.array([0.0, 0.0, 10.0])
    lim = Limits()
    path = np.array(run(gusty, 30.0, lambda b: velocity_towards(
        b.pos_enu_m, target, speed_h_m_s=5.0, limits=lim)))
    dev = np.linalg.norm(path - target, axis=1)
    assert dev.max() > 0.1


@pytest.mark.parametrize(("fw", "param", "gain"), [(PX4, "MPC_XY_VEL_P_ACC", 1.8),
                                                   (ARDUPILOT, "PSC_VELXY_P", 2.0)])
def test_a_wind_step_is_rejected_at_the_velocity_loops_rate(fw, param, gain):
    # The velocity error a wind change causes decays as fast as the autopilot's velocity loop
    # removes it: time constant 1 / its P gain (PX4 MPC_XY_VEL_P_ACC, ArduCopter PSC_VELXY_P).
    ap = Autopilot(fw, 1, HOME, np.random.default_rng(0), ready_after_s=0.0,
                   environment=Environment(gps_noise_h_m=0.0, gps_noise_v_m=0.0))
    assert ap.vehicle.params[param][0] == pytest.approx(gain)
    for g in (gain, 1.0):
        assert ap.vehicle.set_param(param, g)
        assert ap.vehicle.body.limits.velocity_tau_s == pytest.approx(1.0 / g)
        body = ap.vehicle.body
        body.landed = False
        body.pos_enu_m[:] = (0.0, 0.0, 10.0)
        body.env.wind_enu_m_s = np.zeros(3)
        run(body, 5.0, [0.0, 0.0, 0.0])
        # a 0.5 m/s step (a bigger one is slowed by the acceleration limit as well)
        body.env.wind_enu_m_s = np.array([0.5, 0.0, 0.0])
        run(body, 1.0 / g, [0.0, 0.0, 0.0])
        # blown along at once, then e^-1 of it left after one time constant
        assert body.vel_enu_m_s[0] == pytest.approx(0.5 * np.exp(-1.0), rel=0.15)
        run(body, 5.0 / g, [0.0, 0.0, 0.0])
        assert abs(body.vel_enu_m_s[0]) < 0.01


def test_gps_noise_is_on_reported_position_only_and_seeded():
    a = airborne(rng_seed=7, gps_noise_h_m=1.0, gps_noise_v_m=0.3, gps_noise_tau_s=2.0)
    b = airborne(rng_seed=7, gps_noise_h_m=1.0, gps_noise_v_m=0.3, gps_noise_tau_s=2.0)
    errors = []
    for _ in range(round(200.0 / DT)):
        for body in (a, b):
            body.step(DT, np.zeros(3), armed=True)
        errors.append(a.reported_enu_m() - a.pos_enu_m)
        assert np.array_equal(a.reported_enu_m(), b.reported_enu_m())
    errors = np.array(errors)
    assert np.allclose(a.pos_enu_m, [0.0, 0.0, 10.0])
    assert errors[:, 0].std() == pytest.approx(1.0, rel=0.4)
    assert errors[:, 2].std() == pytest.approx(0.3, rel=0.4)


def test_battery_drains_faster_in_the_air():
    ground = Multicopter(np.random.default_rng(0))
    air = airborne()
    for _ in range(round(60.0 / DT)):
        ground.step(DT, np.zeros(3), armed=True)
        air.step(DT, np.zeros(3), armed=True)
    assert 1.0 > ground.battery_remaining > air.battery_remaining
    assert air.battery_remaining == pytest.approx(1.0 - 60.0 / air.battery.hover_endurance_s)


# --- autopilot ---------------------------------------------------------------------------------
def step_for(ap: Autopilot, seconds: float):
    events = []
    for _ in range(round(seconds / DT)):
        ap.step(DT)
        events.extend(ap.vehicle.pop_events())
    return events


def item(seq, command, *, p1=0.0, p2=0.0, east=0.0, north=0.0, z=0.0, frame=None):
    lat, lon, _ = pymap3d.enu2geodetic(east, north, 0.0, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    if frame is None:
        frame = (mavlink.MAV_FRAME_MISSION if command == mavlink.MAV_CMD_DO_CHANGE_SPEED
                 else mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
    x, y = (0, 0) if frame == mavlink.MAV_FRAME_MISSION else (round(lat * 1e7), round(lon * 1e7))
    return MissionItem(seq, frame, command, 0, 1, p1, p2, -1.0, 0.0, x, y, z)


def test_arming_waits_for_ready_and_takeoff_reaches_mis_takeoff_alt():
    ap = Autopilot(PX4, 1, HOME, np.random.default_rng(0), ready_after_s=2.0)
    assert ap.arm() == TEMPORARILY_REJECTED
    step_for(ap, 2.0)
    assert ap.arm() == ACCEPTED
    ap.vehicle.set_param("MIS_TAKEOFF_ALT", 6.0)
    assert ap.takeoff(None) == ACCEPTED
    step_for(ap, 6.0)
    assert ap.vehicle.body.pos_enu_m[2] == pytest.approx(6.0, abs=0.3)
    assert ap.mode is Mode.HOLD and ap.vehicle.in_air


def test_auto_disarm_when_armed_and_never_taking_off():
    ap = Autopilot(PX4, 1, HOME, np.random.default_rng(0), ready_after_s=0.0)
    assert ap.arm() == ACCEPTED
    step_for(ap, 9.0)
    assert ap.armed
    step_for(ap, 2.0)
    assert not ap.armed  # COM_DISARM_PRFLT = 10 s


@pytest.mark.parametrize("fl", [PX4, ARDUPILOT])
def test_mission_timing_speed_hold_and_reached_order(fl):
    ap = Autopilot(fl, 1, HOME, np.random.default_rng(0), ready_after_s=0.0)
    cmds = mavlink
    items = [
        item(0, cmds.MAV_CMD_NAV_TAKEOFF, z=5.0),
        item(1, cmds.MAV_CMD_DO_CHANGE_SPEED, p1=1, p2=4.0),
        item(2, cmds.MAV_CMD_NAV_WAYPOINT, p1=3.0, p2=0.5, north=40.0, z=5.0),
        item(3, cmds.MAV_CMD_NAV_DELAY, p1=2.0, frame=cmds.MAV_FRAME_MISSION),
        item(4, cmds.MAV_CMD_NAV_LAND, north=40.0),
    ]
    if fl is ARDUPILOT:
        items = [item(0, cmds.MAV_CMD_NAV_WAYPOINT), *[i.with_seq(i.seq + 1) for i in items]]
    ap.set_mission(0, items)
    ap.arm()
    if fl is ARDUPILOT:
        assert ap.set_mode(Mode.GUIDED) == ACCEPTED
    assert ap.start_mission() == ACCEPTED
    reached_at = {}
    arrived_at = None
    for _ in range(round(60.0 / DT)):
        ap.step(DT)
        for ev in ap.vehicle.pop_events():
            if ev.kind is EventKind.REACHED:
                reached_at[ev.seq] = ap.vehicle.t_s
        # The hold starts inside the acceptance radius: param2 on PX4; on ArduPilot (which
        # does not keep param2) inside WPNAV_RADIUS once its S-curve has ended: at rest.
        radius = 0.5 if fl is PX4 else ap.vehicle.settings.acceptance_radius_m
        at_rest = fl is PX4 or float(np.hypot(*ap.vehicle.body.vel_enu_m_s[:2])) <= 0.05
        if (arrived_at is None and at_rest
                and np.hypot(*(ap.vehicle.body.pos_enu_m[:2] - [0, 40.0])) < radius):
            arrived_at = ap.vehicle.t_s
    first = 1 if fl is ARDUPILOT else 0
    assert sorted(reached_at) == list(range(first, len(items)))
    t_wp, t_delay = reached_at[first + 2], reached_at[first + 3]
    leg_s = arrived_at - reached_at[first + 1]
    # 40 m at 4 m/s + jerk-limited speed-up and stop: as the profile's model flies it
    prof = {PX4: PX4_PROFILE, ARDUPILOT: ARDUPILOT_PROFILE}[fl]
    if fl is PX4:  # PX4 counts the stop reached inside param2 (0.5 m), slowly on its envelope
        prof = prof.replace(acceptance_radius_m=0.5)
    model_s = float(fly([[0, 0, 5], [0, 40, 5]], [4.0], [0.0, 0.0], prof, takeoff=False).leg_s[0])
    # (PX4: arrival counted inside the radius; ArduCopter: its S-curve flown to the end)
    assert leg_s == pytest.approx(model_s, abs=1.5 if fl is PX4 else 0.5)
    # hold time (ArduCopter's S-curve ends up to 0.4 s after the speed is under 0.05 m/s)
    assert t_wp - arrived_at == pytest.approx(3.0, abs=0.1 if fl is PX4 else 0.4)
    assert t_delay - t_wp == pytest.approx(2.0, abs=0.1)  # NAV_DELAY
    assert not ap.armed and not ap.vehicle.in_air
    assert np.hypot(*(ap.vehicle.body.pos_enu_m[:2] - [0, 40.0])) < 0.5


def test_rtl_climbs_to_return_altitude_then_lands_home():
    ap = Autopilot(PX4, 1, HOME, np.random.default_rng(0), ready_after_s=0.0)
    ap.arm()
    ap.takeoff(HOME.alt_m + 5.0)
    step_for(ap, 5.0)
    ap.reposition(*pymap3d.enu2geodetic(30.0, 0.0, 5.0, HOME.lat_deg, HOME.lon_deg,
                                        HOME.alt_m))
    step_for(ap, 15.0)
    assert ap.vehicle.body.pos_enu_m[0] == pytest.approx(30.0, abs=0.5)
    ap.return_to_launch()
    alts, easts = [], []
    for _ in range(round(90.0 / DT)):
        ap.step(DT)
        alts.append(ap.vehicle.body.pos_enu_m[2])
        easts.append(ap.vehicle.body.pos_enu_m[0])
    alts, easts = np.array(alts), np.array(easts)
    assert alts.max() == pytest.approx(30.0, abs=0.6)  # RTL_RETURN_ALT
    assert easts[alts < 29.0][: np.argmax(alts > 29.0)].min() > 29.0  # climbed before going
    assert not ap.armed and np.abs(ap.vehicle.body.pos_enu_m).max() < 0.5


def test_low_battery_in_flight_returns_home():
    ap = Autopilot(ARDUPILOT, 1, HOME, np.random.default_rng(0), ready_after_s=0.0)
    ap.set_mode(Mode.GUIDED)
    ap.arm()
    assert ap.takeoff(4.0) == ACCEPTED
    step_for(ap, 5.0)
    ap.vehicle.low_battery()
    events = step_for(ap, 0.1)
    assert ap.mode is Mode.RTL
    assert any(e.kind is EventKind.TEXT and "battery" in e.text.lower() for e in events)
    assert ap.arm() == ACCEPTED  # still armed: arming again is a no-op


def test_lifts_off_at_once_in_a_gust_without_sliding_on_the_ground():
    """A downward, sideways gust at the moment of liftoff neither holds the vehicle on the
    ground nor slides it along: on the ground it stands still in the whole wind."""
    body = Multicopter(np.random.default_rng(0),
                       environment=Environment(wind_enu_m_s=(3.0, 0.0, 0.0)))
    body._gust_m_s = np.array([1.0, 0.5, -0.4])  # a gust as it may be at liftoff
    run(body, 0.2, (0.0, 0.0, 1.5))
    assert not body.landed and body.pos_enu_m[2] > 0.0
    # only the controller lag of the first 0.2 s in the air, not 0.2 s of the gust (0.22 m)
    assert float(np.hypot(*body.pos_enu_m[:2])) < 0.1
