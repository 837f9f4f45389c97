"""Conformance of a live position to the plan, and timing correction."""

import numpy as np
import pytest

from gcs.autopilot import MAV_CMD
from gcs.autopilot.items import MissionItem
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.fly.conformance import conformance
from gcs.fly.missionspeed import MissionLeg, SpeedPolicy, mission_legs, speed_correction

ORIGIN = GeodeticOrigin(47.0, 8.0, 400.0)


def _line():
    # east at 2 m/s for 10 s, hover 5 s, then north at 4 m/s for 5 s
    return Trajectory(
        [0.0, 10.0, 15.0, 20.0],
        [(0, 0, 10), (20, 0, 10), (20, 0, 10), (20, 20, 10)],
        ORIGIN,
        "a",
    )


def test_on_plan_has_no_error():
    c = conformance(_line(), (10.0, 0.0, 10.0), 5.0)
    assert c.timing_error_s == pytest.approx(0.0)
    assert c.cross_track_m == pytest.approx(0.0)
    assert c.leg == 0 and c.planned_speed_m_s == pytest.approx(2.0)


def test_behind_and_ahead_and_cross_track():
    c = conformance(_line(), (6.0, 3.0, 10.0), 5.0)  # plan says x=10 at t=5; we are at x=6
    assert c.timing_error_s == pytest.approx(2.0)
    assert c.along_track_error_m == pytest.approx(4.0)
    assert c.cross_track_m == pytest.approx(3.0)
    c = conformance(_line(), (16.0, 0.0, 10.0), 5.0)
    assert c.timing_error_s == pytest.approx(-3.0)


def test_hover_matches_current_time():
    c = conformance(_line(), (20.0, 0.0, 10.0), 12.0)
    assert c.timing_error_s == pytest.approx(0.0)
    assert c.planned_speed_m_s == pytest.approx(0.0)


def test_window_picks_the_right_pass():
    # out east and back along the same line: at x=10 the plan is there at t=5 and t=15
    tr = Trajectory([0.0, 10.0, 20.0], [(0, 0, 5), (20, 0, 5), (0, 0, 5)], ORIGIN, "b")
    c = conformance(tr, (10.0, 0.0, 5.0), 14.0, window_s=4.0)
    assert c.planned_t_s == pytest.approx(15.0)
    assert c.timing_error_s == pytest.approx(-1.0)


def test_speed_correction_ends_the_leg_on_time():
    pol = SpeedPolicy(threshold_s=1.0, release_s=0.3, horizon_s=3.0, horizon_max_s=12.0,
                      max_factor=2.0)
    leg = MissionLeg(seq=4, speed_m_s=2.0, arrive_s=20.0, hold_s=0.0)
    # 2 s behind with 10 s of the leg left: the rest takes the plan 12 s, so 1.2x its speed
    assert speed_correction(2.0, leg, 10.0, pol) == pytest.approx(2.0 * 12.0 / 10.0)
    # 2 s ahead: 8 / 10 of it
    assert speed_correction(-2.0, leg, 10.0, pol) == pytest.approx(2.0 * 0.8)
    # near (or past) the leg's end the error is spread over horizon_s, within max_factor
    assert speed_correction(2.0, leg, 19.5, pol) == pytest.approx(2.0 * 5.0 / 3.0)
    assert speed_correction(9.0, leg, 25.0, pol) == pytest.approx(2.0 * 2.0)
    assert speed_correction(-9.0, leg, 25.0, pol) == pytest.approx(2.0 * 0.5)
    # on a long leg the error is made up within horizon_max_s, not over all of it
    short = SpeedPolicy(threshold_s=1.0, horizon_s=3.0, horizon_max_s=5.0)
    assert speed_correction(2.0, leg, 5.0, short) == pytest.approx(2.0 * 7.0 / 5.0)
    # hysteresis: 0.6 s is left alone, unless a correction is already running
    assert speed_correction(0.6, leg, 10.0, pol) is None
    assert speed_correction(0.6, leg, 10.0, pol, correcting=True) == pytest.approx(2.12)
    # measured against the leg's speed item, never below a slow leg's own speed
    slow = MissionLeg(seq=4, speed_m_s=0.2, arrive_s=20.0, hold_s=0.0)
    assert speed_correction(-5.0, slow, 10.0, pol) == pytest.approx(0.2)
    # a leg without a speed item (a hold over the pad, a vertical leg) is not corrected
    assert speed_correction(5.0, MissionLeg(2, 0.0, 0.0, 7.0), 3.0, pol) is None


def _item(seq, command, p1=0.0, p2=0.0):
    return MissionItem(seq, 3, int(command), 0, 1, p1, p2, 0.0, 0.0, 1, 1, 5.0)


def test_mission_legs_pair_waypoints_with_their_speed_items_and_times():
    items = [_item(0, MAV_CMD.NAV_TAKEOFF), _item(1, MAV_CMD.NAV_WAYPOINT, 6.0),
             _item(2, MAV_CMD.DO_CHANGE_SPEED, 1.0, 4.5), _item(3, MAV_CMD.NAV_WAYPOINT),
             _item(4, MAV_CMD.NAV_WAYPOINT, 2.0), _item(5, MAV_CMD.NAV_LAND)]
    legs = mission_legs(items, 1, [0.0, 14.0, 20.0])
    assert legs == {1: MissionLeg(1, 0.0, 0.0, 6.0), 3: MissionLeg(3, 4.5, 14.0, 0.0),
                    4: MissionLeg(4, 0.0, 20.0, 2.0)}


def test_single_point_plan():
    tr = Trajectory([0.0], [(0, 0, 0)], ORIGIN, "c")
    c = conformance(tr, (3.0, 4.0, 0.0), 1.0)
    assert c.cross_track_m == pytest.approx(5.0)
    assert np.isfinite(c.timing_error_s)
