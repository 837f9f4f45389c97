"""The kinematic model: closed forms, jerk-limited speed changes, corners, limits of the samples."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.core.leglimits import PX4_SPEEDUP_SHARE, leg_limits, px4_brake_reach_m_s
from gcs.core.motion import fly, fly_laid, fly_many, fly_times
from gcs.core.profile import ARDUPILOT, PX4
from gcs.core.speedchange import change_distance_at_m, change_distance_m, change_time_s, reach_m_s


def _scurve(points, speed, hold, *, start_s=0.0, takeoff=True):
    """The symmetric S-curves alone with PX4's numbers: PX4's mission model (the tests at the
    end) without its own braking, look-ahead and speed-up."""
    pts = np.asarray(points, dtype=float)
    lim = dataclasses.replace(leg_limits(pts, PX4, takeoff=takeoff), px4=None)
    lim = dataclasses.replace(lim, corner_m_s=leg_limits(pts, PX4.replace(
        autopilot="ardupilot"), takeoff=takeoff).corner_m_s)
    return fly_laid(lim, pts, np.asarray(speed, dtype=float), np.asarray(hold, dtype=float),
                    np.array([0]), [start_s])[0]


def test_straight_leg_from_stop_to_stop_in_closed_form():
    f = _scurve([[0, 0, 10], [100, 0, 10]], [10.0], [0, 0])
    # 0 -> 10 m/s at 3 m/s² with jerk 4 m/s³: 10/3 + 3/4 s, covering 5 m/s times that
    t_change = 10 / 3 + 3 / 4
    cruise = (100 - 2 * 5 * t_change) / 10
    assert f.leg_s[0] == pytest.approx(2 * t_change + cruise)
    assert f.arrive_s[-1] == pytest.approx(2 * t_change + cruise)
    assert f.peak_m_s[0] == pytest.approx(10)


def test_short_change_never_reaches_full_acceleration():
    # dv = 1 m/s < a²/j = 2.25 m/s: 2 sqrt(dv / j)
    assert change_time_s(1.0, 3.0, 4.0) == pytest.approx(2 * math.sqrt(1 / 4))
    assert change_distance_m(2.0, 3.0, 3.0, 4.0) == pytest.approx(2.5 * 1.0)


@settings(max_examples=200, deadline=None)
@given(st.floats(0, 15), st.floats(0.01, 300), st.sampled_from([(3, 4), (2.5, 1), (1, 1)]))
def test_reach_is_the_inverse_of_the_change_distance(v, length, aj):
    a, j = aj
    r = reach_m_s(v, length, a, j)
    assert r >= v
    assert float(change_distance_m(v, r, a, j)) == pytest.approx(length, rel=1e-7, abs=1e-9)


@pytest.mark.parametrize(("v1", "dv"), [(0.0, 10.0), (10.0, -10.0), (2.0, 1.0), (5.0, -0.5)])
def test_change_respects_acceleration_and_jerk(v1, dv):
    a, j = PX4.accel_h_m_s2, PX4.jerk_m_s3
    tau = float(change_time_s(dv, a, j))
    u = np.linspace(0, tau, 20001)
    s = change_distance_at_m(u, v1, dv, a, j)
    du = u[1] - u[0]
    vel = np.gradient(s, du)
    acc = np.gradient(vel, du)
    jerk = np.gradient(acc, du)
    assert vel[0] == pytest.approx(v1, abs=1e-3) and vel[-1] == pytest.approx(v1 + dv, abs=1e-3)
    assert np.abs(acc).max() <= a * 1.001
    assert np.abs(jerk[5:-5]).max() <= j * 1.05  # finite differences blur the phase switches
    assert s[-1] == pytest.approx(float(change_distance_m(v1, v1 + dv, a, j)))


def test_corner_speed_from_turn_angle_and_acceptance_radius():
    pts = [[0, 0, 10], [50, 0, 10], [50, 50, 10], [0, 50.0, 10]]
    lim = leg_limits(pts, PX4)
    expect = math.sqrt(PX4.accel_h_m_s2 * PX4.acceptance_radius_m / math.tan(math.pi / 4))
    np.testing.assert_allclose(lim.corner_m_s, [0, expect, expect, 0])
    # on a straight line only PX4's look-ahead (a stop at the waypoint after) limits it
    straight = leg_limits([[0, 0, 10], [50, 0, 10], [100, 0, 10]], PX4)
    a = PX4.accel_h_m_s2
    assert straight.corner_m_s[1] == pytest.approx(
        float(px4_brake_reach_m_s(0.0, 50.0, a, 2 * a / PX4.jerk_m_s3)))
    f = fly(pts, [10, 10, 10], [0, 0, 0, 0], PX4)
    np.testing.assert_allclose(f.node_speed_m_s, [0, expect, expect, 0])


def test_slopes_use_the_vertical_limits_takeoff_and_landing():
    pts = [[0, 0, 0], [0, 0, 10], [40, 0, 20], [40, 0, 0]]
    lim = leg_limits(pts, ARDUPILOT)
    assert lim.vmax_m_s[0] == pytest.approx(ARDUPILOT.takeoff_speed_m_s)
    assert lim.vmax_m_s[-1] == pytest.approx(ARDUPILOT.landing_speed_m_s)
    slope = np.array([40.0, 0, 10]) / math.hypot(40, 10)
    assert lim.vmax_m_s[1] == pytest.approx(min(10 / slope[0], 2.5 / slope[2]))
    assert lim.vertical.tolist() == [True, False, True]


def test_ardupilot_corners_onto_and_off_vertical_legs_and_stops_where_its_mission_does():
    # takeoff, east, a climb in place, east, land: ArduCopter's corner check overlaps the legs
    # around the mid-mission climb (PX4 stops there); it stops at the top of the takeoff
    # (NAV_TAKEOFF ends at rest) and before the final descent (NAV_LAND)
    pts = np.array([[0, 0, 0], [0, 0, 10], [30, 0, 10], [30, 0, 20], [60, 0, 20], [60, 0, 0]])
    holds = np.zeros(len(pts))
    ap = fly(pts, [10.0] * 5, holds, ARDUPILOT)
    assert ap.node_speed_m_s[[0, 1, 4, 5]].tolist() == [0, 0, 0, 0]
    assert ap.node_speed_m_s[2] > 0.5 and ap.node_speed_m_s[3] > 0.5
    stopped = fly(pts, [10.0] * 5, np.where(np.arange(len(pts)) == 2, 1e-9, 0.0), ARDUPILOT)
    assert ap.arrive_s[3] < stopped.arrive_s[3] - 1.0
    px4 = fly(pts, [10.0] * 5, holds, PX4)
    assert px4.node_speed_m_s.tolist() == [0.0] * len(pts)
    # laid end to end, each path stops at its own ends (as alone)
    one, two = fly_many([(pts, [10.0] * 5, holds, 0.0), (pts[1:5], [10.0] * 3, holds[:4], 50.0)],
                        ARDUPILOT, takeoff=False)
    alone = fly(pts[1:5], [10.0] * 3, holds[:4], ARDUPILOT, start_s=50.0, takeoff=False)
    assert two.node_speed_m_s[[0, -1]].tolist() == [0, 0]
    np.testing.assert_array_equal(two.arrive_s, alone.arrive_s)
    np.testing.assert_array_equal(
        one.arrive_s, fly(pts, [10.0] * 5, holds, ARDUPILOT, takeoff=False).arrive_s)


@pytest.mark.parametrize("speeds", [[0.0, 0.0], [5.0, -1.0], [5.0, math.nan]])
@pytest.mark.parametrize("prof", [PX4, ARDUPILOT], ids=["px4", "ardupilot"])
def test_a_leg_with_no_positive_speed_is_refused_by_name(speeds, prof):
    pts = [[0, 0, 10], [20, 0, 10], [40, 0, 10]]
    leg = 0 if speeds[0] <= 0 else 1
    with pytest.raises(ValueError, match=rf"^leg {leg} \(waypoint {leg} -> {leg + 1}\): "
                                          r"commanded speed .* must be > 0"):
        fly(pts, speeds, [0, 0, 0], prof, takeoff=False)
    with pytest.raises(ValueError, match=rf"^path 1 leg {leg} "):
        fly_many([(pts, [5.0, 5.0], [0, 0, 0], 0.0), (pts, speeds, [0, 0, 0], 0.0)], prof)


def test_dense_samples_stay_within_the_profile():
    pts = np.array([[0, 0, 0], [0, 0, 8], [60, 10, 12], [80, 60, 12], [80, 60, 0]])
    for prof in (PX4, ARDUPILOT):
        f = fly(pts, [12, 12, 12, 12], [0, 2.0, 0, 0, 0], prof)
        v = np.diff(f.enu_m, axis=0) / np.diff(f.t_s)[:, None]
        assert np.hypot(v[:, 0], v[:, 1]).max() <= prof.speed_h_m_s + 1e-6
        assert v[:, 2].max() <= prof.climb_m_s + 1e-6
        assert -v[:, 2].max() <= prof.descent_m_s + 1e-6
        np.testing.assert_allclose(f.enu_m[-1], pts[-1])
        # every sample lies on the path (the shape is kept)
        assert f.depart_s[1] - f.arrive_s[1] == pytest.approx(2.0)
        assert (np.diff(f.t_s) > 0).all()


# --- PX4 missions -----------------------------------------------------------------------------

def _speeds(f):
    """Speed (m/s) and distance left to the end (m) at the middle of each dense chord."""
    d = np.linalg.norm(np.diff(f.enu_m, axis=0), axis=1)
    v = d / np.diff(f.t_s)
    left = d[::-1].cumsum()[::-1] - 0.5 * d
    return v, left


def test_px4_slows_down_on_its_own_envelope_not_at_the_last_moment():
    # PX4's computeMaxSpeedFromDistance (TrajMath.hpp) allows v with
    # v^2 + (4 a^2 / j) v = 2 a d at distance d before a stop: it starts slowing much earlier
    # than an S-curve would (from 10 m/s: 20 m before the waypoint instead of 20.8 - 12.5)
    a, j = PX4.accel_h_m_s2, PX4.jerk_m_s3
    pts = [[0, 0, 10], [120, 0, 10]]
    px4 = fly(pts, [10.0], [0, 0], PX4)
    # (the stop counts as reached at the acceptance radius: the model is there at the waypoint)
    r = PX4.acceptance_radius_m
    v, left = _speeds(px4)
    allowed = px4_brake_reach_m_s(0.0, left + r, a, 2 * a / j)
    assert np.all(v <= allowed * 1.02 + 0.05)
    scurve = _scurve(pts, [10.0], [0, 0])
    v2, left2 = _speeds(scurve)
    assert np.any(v2 > px4_brake_reach_m_s(0.0, left2 + r, a, 2 * a / j) * 1.2)
    # the slow-down from 10 m/s takes 1.5 s longer, speeding up PX4_SPEEDUP_SHARE of it longer
    assert px4.leg_s[0] - scurve.leg_s[0] > 2.0
    up_s = 10 / (PX4_SPEEDUP_SHARE * a) + PX4_SPEEDUP_SHARE * a / j
    first = np.flatnonzero(v >= 9.99)[0]
    assert px4.t_s[first] == pytest.approx(up_s, abs=0.3)


def test_px4_passes_a_waypoint_no_faster_than_it_could_stop_on_the_next_leg():
    # PX4 plans to stop at the waypoint after the next one: on a straight line with an 8 m leg
    # next, it passes at the speed it could stop within 8 m from
    a, j = PX4.accel_h_m_s2, PX4.jerk_m_s3
    pts = [[0, 0, 10], [60, 0, 10], [68, 0, 10], [130, 0, 10]]
    f = fly(pts, [10.0, 10.0, 10.0], [0, 0, 0, 0], PX4)
    cap = float(px4_brake_reach_m_s(0.0, 8.0, a, 2 * a / j))
    assert f.node_speed_m_s[1] == pytest.approx(cap)
    assert _scurve(pts, [10.0, 10.0, 10.0], [0, 0, 0, 0]).node_speed_m_s[1] > cap + 4


def test_px4_samples_a_leg_too_short_to_slow_down_as_the_solver_times_it():
    # a 0.6 m hop between a climb and a descent (as on a pad fleet): too short to exceed the
    # envelope's speed at the stop's acceptance radius, so it has no slow-down; its samples
    # once had an S-curve one that the leg's time had no room for, and ran back in time
    prof = PX4.planning()
    pts = [[0, 0, 0], [0, 0, 2], [0, 0.625, 2], [0, 0.625, 0]]
    f = fly(pts, [1.5, 9.6, 0.1], [0, 0, 1.3, 0], prof)
    assert np.all(np.diff(f.t_s) > 0)
    for k in range(1, 4):  # each waypoint sampled when the solver has it arrive there
        at = np.flatnonzero(np.abs(f.t_s - f.arrive_s[k]) < 1e-9)
        assert at.size == 1 and np.allclose(f.enu_m[at[0]], pts[k])
    hop = (f.t_s > f.depart_s[1]) & (f.t_s <= f.arrive_s[2])
    assert np.all(np.diff(f.enu_m[hop, 1]) > 0)  # forward along the hop, never back


def test_px4_mission_as_real_px4_sih_flew_it():
    # The paper crossing's uav2 mission (nodes ENU m, DO_CHANGE_SPEED per leg; pass-through
    # radius doubled as exported) flown by real PX4 SIH (v1.15, 1x, no speed correction):
    # seconds after its mission start at which it came within the acceptance radius of each
    # waypoint (truth log). The S-curve model had it there 1.1-4.8 s early.
    nodes = [[0.0, 0.0, 5.96], [-20.65, 8.06, 5.96], [-42.72, 18.47, 7.19],
             [-50.77, 20.11, 7.23], [-91.09, 3.22, 6.79], [-97.07, 0.88, 6.19],
             [-99.87, -0.22, 4.71]]
    speed = [8.937, 9.6, 9.6, 9.6, 9.6, 2.429]
    flown = np.array([5.42, 9.62, 11.42, 19.38, 21.13, 23.02])
    start_s = 0.5  # PX4 left its pad hold about half a second after the start
    f = fly(nodes, speed, np.zeros(7), PX4, start_s=start_s, takeoff=False)
    assert np.abs(f.arrive_s[1:] - flown).max() < 0.5
    old = _scurve(nodes, speed, np.zeros(7), start_s=start_s, takeoff=False)
    assert np.abs(old.arrive_s[1:] - flown).max() > 4.0


def test_px4_keeps_its_corner_speed_while_it_turns_onto_the_next_leg(monkeypatch):
    # PositionSmoothing::_isTurning: more than ~11° off the direction to the waypoint, PX4
    # keeps its speed; the turn (at MPC_XY_TRAJ_P of MPC_ACC_HOR sideways) comes before the
    # speed-up: after a 40° turn the next leg starts lock_s later at the corner speed
    import gcs.core.leglimits as leglimits

    t = math.radians(40)
    pts = [[0, 0, 10], [60, 0, 10], [60 + 60 * math.cos(t), 60 * math.sin(t), 10]]
    f = fly(pts, [8.0, 8.0], [0, 0, 0], PX4)
    w = f.node_speed_m_s[1]
    lock_s = (t - math.acos(0.98)) / (0.5 * PX4.accel_h_m_s2) * w
    assert lock_s > 0.5
    v, _ = _speeds(f)
    mid = 0.5 * (f.t_s[1:] + f.t_s[:-1])
    during = (mid > f.arrive_s[1]) & (mid < f.arrive_s[1] + lock_s - 0.05)
    assert during.any() and np.allclose(v[during], w, rtol=0.02)
    monkeypatch.setattr(leglimits, "PX4_ALIGNED_RAD", math.pi)  # no turn counts: no lock
    free = fly(pts, [8.0, 8.0], [0, 0, 0], PX4)
    assert f.leg_s[1] - free.leg_s[1] > 0.3 * lock_s
    # a 5° turn is inside the 11°: no lock
    t = math.radians(5)
    pts5 = [[0, 0, 10], [60, 0, 10], [60 + 60 * math.cos(t), 60 * math.sin(t), 10]]
    monkeypatch.undo()
    assert leg_limits(pts5, PX4).px4.lock_s_per_m_s.tolist() == [0.0, 0.0]
    assert leg_limits(pts, PX4).px4.lock_s_per_m_s[1] > 0


@pytest.mark.parametrize("profile", [PX4, ARDUPILOT], ids=["px4", "ardupilot"])
def test_fly_times_are_the_times_fly_gives(profile):
    rng = np.random.default_rng(7)
    for _ in range(40):
        n = int(rng.integers(2, 12))
        pts = np.cumsum(rng.normal(0.0, 15.0, (n, 3)), axis=0) + np.array([0.0, 0.0, 30.0])
        pts[0, 2] = 0.0
        speed = rng.uniform(0.5, 12.0, n - 1)
        hold = np.where(rng.random(n) < 0.3, rng.uniform(0.0, 5.0, n), 0.0)
        takeoff = bool(rng.random() < 0.5)
        f = fly(pts, speed, hold, profile, start_s=3.0, takeoff=takeoff)
        t = fly_times(pts, speed, hold, profile, start_s=3.0, takeoff=takeoff)
        assert np.array_equal(t.arrive_s, f.arrive_s)
        assert np.array_equal(t.depart_s, f.depart_s)
        assert np.array_equal(t.leg_s, f.leg_s)
