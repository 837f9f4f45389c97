"""Hand-computed CPA and cylinder cases."""

import numpy as np
import pytest

from gcs.deconflict.geometry import closest_approach, cpa, cylinder_window, in_conflict


def test_head_on_cpa_at_meeting_time():
    # 100 m apart on x, closing at 10 m/s: meet at t = 10 s with zero miss distance.
    t, miss = cpa([100.0, 0, 0], [-10.0, 0, 0])
    assert t == pytest.approx(10.0)
    np.testing.assert_allclose(miss, 0, atol=1e-12)


def test_crossing_miss_vector_is_perpendicular():
    t, miss = cpa([-50.0, 3.0, 0], [10.0, 0, 0])
    assert t == pytest.approx(5.0)
    np.testing.assert_allclose(miss, [0, 3, 0], atol=1e-12)


def test_zero_relative_velocity_is_constant_distance():
    t, miss = cpa([3.0, 4.0, 0], [0.0, 0, 0])
    assert t == 0 and np.linalg.norm(miss) == pytest.approx(5)
    d, _ = closest_approach([3.0, 4.0, 0], [0, 0, 0], 0, 100)
    assert d == pytest.approx(5)


def test_closest_approach_clips_to_interval():
    d, t = closest_approach([100.0, 0, 0], [-10.0, 0, 0], 0, 4)
    assert t == pytest.approx(4) and d == pytest.approx(60)
    d, t = closest_approach([100.0, 0, 0], [-10.0, 0, 0], 12, 20)
    assert t == pytest.approx(12) and d == pytest.approx(20)


def test_cylinder_head_on_window():
    # closing at 10 m/s from 100 m, H = 5: inside from t = 9.5 to 10.5
    t_in, t_out = cylinder_window([100.0, 0, 0], [-10.0, 0, 0], 5.0, 2.0)
    assert (t_in, t_out) == (pytest.approx(9.5), pytest.approx(10.5))


def test_cylinder_vertical_separation_clears_it():
    t_in, t_out = cylinder_window([100.0, 0, 2.5], [-10.0, 0, 0], 5.0, 2.0)
    assert not in_conflict(t_in, t_out)


def test_cylinder_overtaking_with_climb_intersects_both_slabs():
    # horizontal: inside for t in (9.5, 10.5); vertical dz = -4 + 1*t inside |dz|<2 for t in (2, 6)
    t_in, t_out = cylinder_window([100.0, 0, -4.0], [-10.0, 0, 1.0], 5.0, 2.0)
    assert not in_conflict(t_in, t_out)
    t_in, t_out = cylinder_window([100.0, 0, -10.0], [-10.0, 0, 1.0], 5.0, 2.0)
    assert (t_in, t_out) == (pytest.approx(9.5), pytest.approx(10.5))


def test_cylinder_both_hovering_inside_and_outside():
    t_in, t_out = cylinder_window([[1.0, 1, 0], [10.0, 0, 0]], [[0.0, 0, 0], [0.0, 0, 0]],
                                  5.0, 2.0, 0.0, 30.0)
    np.testing.assert_array_equal(in_conflict(t_in, t_out), [True, False])
    assert (t_in[0], t_out[0]) == (0.0, 30.0)


def test_broadcast_over_pairs_matches_scalar_calls():
    rng = np.random.default_rng(3)
    dp = rng.uniform(-50, 50, (6, 6, 3))
    dv = rng.uniform(-5, 5, (6, 6, 3))
    t_in, t_out = cylinder_window(dp, dv, 5.0, 2.0, 0.0, 20.0)
    for i in range(6):
        for j in range(6):
            a, b = cylinder_window(dp[i, j], dv[i, j], 5.0, 2.0, 0.0, 20.0)
            assert (a == t_in[i, j]) and (b == t_out[i, j])
    # sampled check: inside iff sampled separation inside
    ts = np.linspace(0, 20, 4001)
    rel = dp[..., None, :] + dv[..., None, :] * ts[:, None]
    inside = (np.linalg.norm(rel[..., :2], axis=-1) < 5) & (np.abs(rel[..., 2]) < 2)
    sampled_any = inside.any(axis=-1)
    exact = in_conflict(t_in, t_out)
    assert (sampled_any <= exact).all()  # sampling never finds a conflict the exact test misses


# ---- hand-computed encounter cases: relative motion from the two vehicles' own motion --------


def _rel(p1, v1, p2, v2):
    """Relative position/velocity of vehicle 2 seen from vehicle 1."""
    return np.subtract(p2, p1), np.subtract(v2, v1)


def test_crossing_at_right_angles():
    # 1 flies east from (-100, 0) at 10 m/s, 2 flies north from (0, -100) at 10 m/s: they meet
    # at the origin at t = 10 s; relative speed 10*sqrt(2), so H = 5 is violated for
    # 5 / (10 sqrt 2) = 0.3536 s either side.
    dp, dv = _rel([-100, 0, 10], [10, 0, 0], [0, -100, 10], [0, 10, 0])
    t, miss = cpa(dp, dv)
    assert t == pytest.approx(10.0)
    np.testing.assert_allclose(miss, 0, atol=1e-12)
    t_in, t_out = cylinder_window(dp, dv, 5.0, 2.0)
    half = 5.0 / (10 * np.sqrt(2))
    assert (t_in, t_out) == (pytest.approx(10 - half), pytest.approx(10 + half))


def test_crossing_with_offset_misses_by_the_offset():
    # 2 passes 3 m behind 1's path point: 2 goes north along x = -3 while 1 goes east along
    # y = 0. CPA: relative position (-3 - 10t + 100, 10t - 100); minimised at t = 9.85 s,
    # distance 3/sqrt(2) = 2.121 m.
    dp, dv = _rel([-100, 0, 0], [10, 0, 0], [-3, -100, 0], [0, 10, 0])
    t, miss = cpa(dp, dv)
    assert t == pytest.approx(9.85)
    assert np.linalg.norm(miss) == pytest.approx(3 / np.sqrt(2))


def test_head_on_at_different_heights_is_clear_by_v():
    dp, dv = _rel([0, 0, 10], [5, 0, 0], [100, 0, 12.5], [-5, 0, 0])
    t, miss = cpa(dp, dv)
    assert t == pytest.approx(10.0)
    np.testing.assert_allclose(miss, [0, 0, 2.5], atol=1e-12)
    assert not in_conflict(*cylinder_window(dp, dv, 5.0, 2.0))


def test_overtaking_from_behind():
    # 2 is 40 m behind 1 on the same line, 4 m/s faster: it closes in at t = 10 s, inside the
    # horizontal radius from 8.75 s to 11.25 s.
    dp, dv = _rel([40, 0, 5], [6, 0, 0], [0, 0, 5], [10, 0, 0])
    t, miss = cpa(dp, dv)
    np.testing.assert_allclose(miss, 0, atol=1e-12)
    assert t == pytest.approx(10.0)
    t_in, t_out = cylinder_window(dp, dv, 5.0, 2.0)
    assert (t_in, t_out) == (pytest.approx(8.75), pytest.approx(11.25))


def test_parallel_same_speed_keeps_its_distance():
    dp, dv = _rel([0, 0, 5], [7, 1, 0], [0, 4, 5], [7, 1, 0])
    t, miss = cpa(dp, dv)
    assert t == 0 and np.linalg.norm(miss) == pytest.approx(4)
    t_in, t_out = cylinder_window(dp, dv, 5.0, 2.0, 0.0, 60.0)
    assert (t_in, t_out) == (0.0, 60.0)  # 4 m < H all along: one window over the interval
    t_in, t_out = cylinder_window(dp, dv, 3.0, 2.0, 0.0, 60.0)
    assert not in_conflict(t_in, t_out)


def test_one_hovering_in_the_way():
    # 1 hovers at (50, 1, 20); 2 flies east along y = 0 at 10 m/s from x = 0 (z = 21).
    dp, dv = _rel([50, 1, 20], [0, 0, 0], [0, 0, 21], [10, 0, 0])
    t, miss = cpa(dp, dv)
    assert t == pytest.approx(5.0)
    np.testing.assert_allclose(miss, [0, -1, 1], atol=1e-12)
    d, tm = closest_approach(dp, dv, 0.0, 3.0)  # CPA beyond the interval: its end
    assert tm == pytest.approx(3.0) and d == pytest.approx(np.sqrt(20**2 + 1 + 1))
    t_in, t_out = cylinder_window(dp, dv, 5.0, 2.0)
    half = np.sqrt(25 - 1) / 10
    assert (t_in, t_out) == (pytest.approx(5 - half), pytest.approx(5 + half))


def test_both_hovering_apart_vertically_only():
    dp, dv = _rel([0, 0, 10], [0, 0, 0], [1, 1, 13], [0, 0, 0])
    d, _ = closest_approach(dp, dv, 0.0, 100.0)
    assert d == pytest.approx(np.sqrt(11))
    assert not in_conflict(*cylinder_window(dp, dv, 5.0, 2.0, 0.0, 100.0))
    t_in, t_out = cylinder_window(dp, dv, 5.0, 4.0, 0.0, 100.0)
    assert (t_in, t_out) == (0.0, 100.0)
