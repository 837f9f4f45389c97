"""Exact conflict detection against hand-computed cases and dense sampling."""

import numpy as np
import pytest

from gcs.deconflict import detect
from gcs.errors import PlanError

from .helpers import ORIGIN, random_crossing_tracks, sampled, track


def test_right_angle_crossing_window_and_minima():
    a = track([(0, -100, 0, 10), (20, 100, 0, 10)], "a")
    b = track([(0, 0, -100, 11), (20, 0, 100, 11)], "b")
    det = detect([a, b])
    (p,) = det.pairs
    half = 5 / (10 * np.sqrt(2))
    (w,) = p.windows
    assert (w.start_s, w.end_s) == (pytest.approx(10 - half), pytest.approx(10 + half))
    assert p.min_horizontal_m == pytest.approx(0, abs=1e-9)
    assert p.t_min_horizontal_s == pytest.approx(10)
    assert p.min_vertical_m == pytest.approx(1)
    assert p.min_distance_m == pytest.approx(1) and w.min_distance_m == pytest.approx(1)
    assert not det.conflict_free and det.conflicts == (p,)


def test_vehicle_holds_its_first_point_before_it_starts():
    # b starts at t = 30 s; before that it sits at (50, 0, 10), right on a's path at t = 5 s.
    a = track([(0, 0, 0, 10), (10, 100, 0, 10)], "a")
    b = track([(30, 50, 0, 10), (40, 50, 100, 10)], "b")
    (p,) = detect([a, b]).pairs
    (w,) = p.windows
    assert (w.start_s, w.end_s) == (pytest.approx(4.5), pytest.approx(5.5))


def test_vehicle_holds_its_last_point_after_it_ends():
    a = track([(0, 0, 0, 0), (5, 20, 0, 0)], "a")  # parked at (20, 0, 0) from t = 5 s
    b = track([(0, 60, 3, 0), (20, 20, 3, 0), (30, 20, 40, 0)], "b")
    (p,) = detect([a, b]).pairs
    (w,) = p.windows
    # b reaches 4 m east of a (horizontal distance 5) at t = 18 s, then leaves north:
    # distance sqrt(0 + (3 + 3.7(t-20))^2) < 5 until t = 20 + 2/3.7
    assert w.start_s == pytest.approx(18.0)  # 4 m east of a at 2 m/s: 2 s before t = 20 s
    assert w.end_s == pytest.approx(20 + 2 / 3.7)


def test_windows_match_dense_sampling():
    rng = np.random.default_rng(7)
    tracks = random_crossing_tracks(rng, 8)
    det = detect(tracks)
    t = np.arange(-1.0, 50.0, 0.001)
    ref = sampled(tracks, t)
    found_any = False
    for (i, j), (inside, dh, dz, d3) in ref.items():
        p = det.pair(i, j)
        assert p is not None
        in_windows = np.zeros_like(inside)
        for w in p.windows:
            in_windows |= (t > w.start_s) & (t < w.end_s)
        # every sample agrees except within one sample of a window edge
        edge = np.zeros_like(inside)
        for w in p.windows:
            edge |= (np.abs(t - w.start_s) < 0.0015) | (np.abs(t - w.end_s) < 0.0015)
        assert np.array_equal(inside[~edge], in_windows[~edge]), (i, j)
        found_any |= inside.any()
        # exact minima are below the sampled ones, by no more than a sample's travel
        assert p.min_horizontal_m <= dh.min() + 1e-9
        assert p.min_horizontal_m >= dh.min() - 0.05
        assert p.min_vertical_m <= dz.min() + 1e-9 and p.min_vertical_m >= dz.min() - 0.05
        assert p.min_distance_m <= d3.min() + 1e-9 and p.min_distance_m >= d3.min() - 0.05
    assert found_any  # the random scene does contain conflicts


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_broad_phase_finds_every_conflict_all_pairs_finds(seed):
    rng = np.random.default_rng(seed)
    tracks = random_crossing_tracks(rng, 40, span_m=300)
    full = detect(tracks)  # every pair through the narrow phase
    fast = detect(tracks, near_m=0.0)
    assert fast.candidate_pairs < full.candidate_pairs
    key = lambda det: [(p.i, p.j, [(w.start_s, w.end_s) for w in p.windows])  # noqa: E731
                       for p in det.conflicts]
    assert key(fast) == key(full)
    assert len(full.conflicts) > 0


def test_pairs_left_out_stay_farther_than_near():
    rng = np.random.default_rng(11)
    tracks = random_crossing_tracks(rng, 30, span_m=400)
    det = detect(tracks, near_m=20.0)
    listed = {(p.i, p.j) for p in det.pairs}
    assert 0 < len(listed) < 30 * 29 // 2  # some pairs are near, most are not
    ref = sampled(tracks, np.arange(0, 50, 0.004))
    for (i, j), (_, _, _, d3) in ref.items():
        if (i, j) not in listed:
            assert d3.min() >= 20.0
        else:
            p = det.pair(i, j)
            assert p.min_distance_m < 20.0 or p.in_conflict
            assert d3.min() - 0.1 <= p.min_distance_m <= d3.min() + 1e-9  # 4 ms samples


def test_single_point_tracks_and_errors():
    a = track([(0, 0, 0, 0)], "a")
    b = track([(0, 3, 0, 0)], "b")
    (p,) = detect([a, b]).pairs
    assert p.in_conflict and p.min_distance_m == pytest.approx(3)
    assert detect([a]).pairs == ()
    with pytest.raises(PlanError, match="different ENU frames"):
        other = type(ORIGIN)(ORIGIN.lat_deg + 0.01, ORIGIN.lon_deg, ORIGIN.alt_m)
        detect([a, a.replace(origin=other)])
    with pytest.raises(PlanError, match="positive"):
        detect([a, b], separation_h_m=0)
