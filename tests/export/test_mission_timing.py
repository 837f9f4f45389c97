"""Missions encode the retimed flight: flown with the profile, every waypoint is reached on time.

Each exported mission is decoded as the autopilot stores it (its ``quantise``: ArduPilot keeps
whole-second holds), flown with the kinematic
model of the vehicle profile from where the fleet starts it (over the pad at takeoff altitude,
t = 0), and each waypoint's modelled arrival is compared with the planned one (within 0.5 s).
"""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.autopilot import MAV_CMD, autopilot_for
from gcs.core.motion import fly
from gcs.core.profile import ARDUPILOT, PX4
from gcs.core.trajectory import GeodeticOrigin, Trajectory, geodetic_to_enu
from gcs.deconflict.dense import plan_dense
from gcs.deconflict.retime import retime
from gcs.export.mission import MIN_SPEED_M_S, mission_items
from tests.tracks import track

MISSIONS = Path(__file__).resolve().parents[2] / "missions" / "paper-crossing"


def _stored(mission, autopilot: str):
    """The mission's items as the autopilot keeps them (ArduPilot: whole-second holds)."""
    ap = autopilot_for(autopilot)
    return [ap.quantise(it) for it in mission.items]


def _fly_mission(mission, track: Trajectory, profile, autopilot: str):
    """Arrival time (s) at every NAV_WAYPOINT and at the landing, flying the stored items."""
    home_alt = float(track.geodetic()[2][0])
    pts, speeds, holds, pending = [], [], [], None
    for it in _stored(mission, autopilot)[mission.start_seq:]:
        if it.command == MAV_CMD.DO_CHANGE_SPEED:
            pending = it.param2
            continue
        if it.command not in (MAV_CMD.NAV_WAYPOINT, MAV_CMD.NAV_LAND):
            continue
        if it.command == MAV_CMD.NAV_LAND:
            p = track.enu_m[-1]
        else:
            p = geodetic_to_enu(it.x / 1e7, it.y / 1e7, home_alt + it.z, track.origin)
        if pts and np.linalg.norm(p - pts[-1]) < 0.1:
            holds[-1] += it.param1
            continue
        if pts:
            d = p - pts[-1]
            uh = np.hypot(d[0], d[1]) / np.linalg.norm(d)
            speeds.append(pending / uh if pending is not None and uh >= 0.2 else 1e9)
        pts.append(np.asarray(p, dtype=float))
        holds.append(it.param1 if it.command == MAV_CMD.NAV_WAYPOINT else 0.0)
        pending = None
    return fly(np.array(pts), speeds, holds, profile, start_s=0.0, takeoff=False)


def _check(timing, autopilot):
    m = mission_items(timing.waypoints, autopilot=autopilot, timing=timing)
    got = _fly_mission(m, timing.waypoints, timing.profile, autopilot)
    wp = timing.waypoints
    planned = [wp.t_s[i] for i in m.waypoint_points[1:]] + [timing.flight.arrive_s[-1]]
    assert got.arrive_s.size == len(planned) + 1
    np.testing.assert_allclose(got.arrive_s[1:], planned, atol=0.5)
    # the wait over the pad ends when the planned flight leaves its climb-out
    assert got.depart_s[0] == pytest.approx(_stored(m, autopilot)[m.start_seq].param1)


@pytest.mark.parametrize("profile", [PX4, ARDUPILOT], ids=["px4", "ardupilot"])
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_paper_flights_arrive_on_time(profile, autopilot):
    from gcs.record import read_track
    from gcs.revise import revise

    for name in ("uav1", "uav2"):
        _check(retime(revise(read_track(MISSIONS / f"{name}.csv")).track, profile), autopilot)


def test_planned_dense_ring_missions_arrive_on_time():
    tracks = []
    for k in range(6):
        a = 2 * np.pi * k / 6
        p, q = np.array([np.cos(a), np.sin(a)]) * 40, -np.array([np.cos(a), np.sin(a)]) * 52
        rows = np.array([(0, *p, 0), (4, *p, 10), (14, *q, 10), (18, *q, 0)], float)
        tracks.append(track(rows, f"r{k}"))
    res = plan_dense(tracks, profiles=ARDUPILOT)
    assert res.conflict_free
    for timing in res.retimed:
        _check(timing, "ardupilot")


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-80, 80), st.floats(-80, 80), st.floats(6, 40),
                          st.floats(1.0, 20), st.floats(0, 6)), min_size=1, max_size=5),
       st.sampled_from([PX4, ARDUPILOT]))
def test_any_retimed_flight_is_reproduced_by_its_mission(pts, prof):
    t, rows = 0.0, [(0.0, 0.0, 0.0, 0.0), (4.0, 0.0, 0.0, 8.0)]
    t = 4.0
    for x, y, z, dt, hover in pts:
        t += dt
        rows.append((t, x, y, z))
        if hover > 0.5:
            t += hover
            rows.append((t, x, y, z))
    rows.append((t + 8, pts[-1][0], pts[-1][1], 0.0))
    a = np.array(rows, float)
    _check(retime(track(a), prof), "px4")


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_leg_slower_than_the_speed_floor_arrives_on_time(autopilot):
    # 1.4 m in 11 s: 0.09 m/s over the ground, below what a speed item can ask for
    rows = np.array([(0, 0, 0, 0), (4, 0, 0, 8), (5, 0, 0, 6), (6, 0, 1, 7), (17, 0, 0, 6),
                     (25, 0, 0, 0)], float)
    timing = retime(track(rows), PX4)
    _check(timing, autopilot)
    m = mission_items(timing.waypoints, autopilot=autopilot, timing=timing)
    speeds = [it.param2 for it in m.items if it.command == MAV_CMD.DO_CHANGE_SPEED]
    # flown at the floor (ArduPilot: a little over it, after its hold is rounded up to 1 s) ...
    assert MIN_SPEED_M_S <= min(speeds) < 1.2 * MIN_SPEED_M_S
    slow_leg = [it for it in m.items if it.command == MAV_CMD.NAV_WAYPOINT][-2]
    assert slow_leg.param1 > 0.5  # ... after waiting out the ~0.7 s it saves at the point before


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_pass_through_radius_gives_the_planned_corner_speed(autopilot):
    # PX4 turns a pass-through waypoint with MPC_XY_TRAJ_P (0.5) of MPC_ACC_HOR: its radius is
    # doubled so that sqrt(0.5 a 2r tan) is the corner speed the retiming assumed, sqrt(a r tan);
    # stops (holds) and the last waypoint keep the profile's radius (it counts them reached there)
    t = np.array([0.0, 3.0, 13.0, 17.0, 22.0, 27.0, 34.0])
    p = [(0, 0, 0), (0, 0, 6), (30, 0, 6), (30, 0, 6), (40, 8, 6), (50, 20, 6), (50, 20, 0)]
    profile = PX4 if autopilot == "px4" else ARDUPILOT
    tr = Trajectory(t, p, GeodeticOrigin(47.3977, 8.5456, 488.0), "c")
    r = retime(tr, profile)
    m = mission_items(r.waypoints, autopilot=autopilot, timing=r)
    wps = [it for it in m.items[m.start_seq:] if it.command == MAV_CMD.NAV_WAYPOINT]
    share = autopilot_for(autopilot).corner_accel_fraction
    assert share == (0.5 if autopilot == "px4" else 1.0)
    radius = profile.acceptance_radius_m
    for k, it in enumerate(wps):
        passes = it.param1 <= 0 and k < len(wps) - 1 and k > 0
        assert it.param2 == pytest.approx(radius / share if passes else radius)
    assert any(it.param1 <= 0 and it.param2 > radius for it in wps) == (autopilot == "px4")


@pytest.mark.parametrize("wait_s", [7.1, 7.3, 7.5, 7.7, 7.9])
def test_whole_second_hold_is_the_nearer_one_when_both_arrive_on_time(wait_s):
    # ArduPilot keeps holds in whole seconds; the next leg's speed item pays the rounding, so
    # both the second below and above arrive on time: the nearer one leaves nearer the plan's
    # departure, and the leg is flown at a speed nearer the plan's (bench_flight's ArduPilot
    # overtake: the wait 14.85 s kept as 14 s left 0.85 s early, 3.8 m ahead along the leg)
    # (the 80 m leg planned 3 s slower than ArduCopter's fastest, 16 s rest to rest, so both
    # roundings can be made good)
    t = np.array([0.0, wait_s, wait_s + 3.0, wait_s + 22.0, wait_s + 25.0])
    p = [(0, 0, 0), (0, 0, 0), (0, 0, 9.5), (80, 0, 9.5), (80, 0, 0)]
    r = retime(Trajectory(t, p, GeodeticOrigin(47.3977, 8.5456, 488.0), "b"), ARDUPILOT)
    exact = mission_items(r.waypoints, autopilot="px4", timing=r)
    kept = mission_items(r.waypoints, autopilot="ardupilot", timing=r)
    (wait_exact, wait_kept) = (m.items[m.start_seq].param1 for m in (exact, kept))
    assert wait_kept == float(round(wait_kept))
    assert abs(wait_kept - wait_exact) <= 0.5 + 1e-9
    _check(r, "ardupilot")
