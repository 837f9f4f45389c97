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
