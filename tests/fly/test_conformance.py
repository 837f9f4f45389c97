"""Conformance of a live position to the plan, and timing correction."""

import numpy as np
import pytest

from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.fly.conformance import SpeedPolicy, conformance, speed_correction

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
    assert speed_correction(c) is None


def test_window_picks_the_right_pass():
    # out east and back along the same line: at x=10 the plan is there at t=5 and t=15
    tr = Trajectory([0.0, 10.0, 20.0], [(0, 0, 5), (20, 0, 5), (0, 0, 5)], ORIGIN, "b")
    c = conformance(tr, (10.0, 0.0, 5.0), 14.0, window_s=4.0)
    assert c.planned_t_s == pytest.approx(15.0)
    assert c.timing_error_s == pytest.approx(-1.0)


def test_speed_correction_direction_limits_and_hysteresis():
    tr = _line()
    behind = conformance(tr, (4.0, 0.0, 10.0), 5.0)  # 3 s late
    pol = SpeedPolicy(threshold_s=1.5, release_s=0.5, horizon_s=10.0, max_factor=1.6)
    s = speed_correction(behind, pol)
    assert s == pytest.approx(2.0 * 1.3)
    ahead = conformance(tr, (16.0, 0.0, 10.0), 5.0)
    assert speed_correction(ahead, pol) == pytest.approx(2.0 * 0.7)
    very_late = conformance(tr, (0.5, 0.0, 10.0), 9.0)
    assert speed_correction(very_late, pol) == pytest.approx(2.0 * 1.6)
    small = conformance(tr, (8.0, 0.0, 10.0), 5.0)  # 1 s late
    assert speed_correction(small, pol) is None
    assert speed_correction(small, pol, correcting=True) == pytest.approx(2.0 * 1.1)


def test_single_point_plan():
    tr = Trajectory([0.0], [(0, 0, 0)], ORIGIN, "c")
    c = conformance(tr, (3.0, 4.0, 0.0), 1.0)
    assert c.cross_track_m == pytest.approx(5.0)
    assert np.isfinite(c.timing_error_s)
