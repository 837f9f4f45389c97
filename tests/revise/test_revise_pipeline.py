"""Revision on synthetic flights with a known truth: spikes, hovers, corners and the goals."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.record.synthetic import (
    hover_track,
    noisy_recording,
    straight_track,
    turning_track,
    waypoint_track,
)
from gcs.revise import douglas_peucker, find_outliers, outliers, revise, smooth


def _rms_m(revised, truth) -> float:
    err = revised.position_at(truth.t_s) - truth.enu_m
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


def test_straight_noisy_line_collapses_to_a_few_points():
    truth = straight_track(duration_s=60.0)
    r = revise(noisy_recording(truth, rng=11))
    assert r.points_in == 601
    assert r.points_out <= 6
    assert _rms_m(r.track, truth) < 1.0


def test_hover_keeps_its_start_and_end_times():
    truth = hover_track(hover_s=20.0, leg_m=100.0, speed_m_s=5.0)  # hover from 20 s to 40 s
    rec = noisy_recording(truth, rng=5)
    r = revise(rec)
    t = r.track.t_s
    assert np.abs(t - 20.0).min() <= 0.5
    assert np.abs(t - 40.0).min() <= 0.5
    during = np.arange(20.5, 39.5, 0.1)
    held = np.linalg.norm(r.track.position_at(during) - truth.position_at(during), axis=1)
    assert held.max() < 1.5
    # the spatial distance alone loses the hover's timing: the track creeps through it
    spatial = revise(rec, mode="spatial")
    crept = np.linalg.norm(spatial.track.position_at(during) - truth.position_at(during), axis=1)
    assert crept.max() > 5.0


def test_a_spike_is_dropped():
    truth = straight_track(duration_s=40.0)
    enu = truth.enu_m.copy()
    enu[200] += [12.0, -9.0, 4.0]
    rec = truth.replace(enu_m=enu)
    assert 200 in douglas_peucker(rec.t_s, rec.enu_m)  # Douglas-Peucker alone keeps it
    r = revise(rec)
    assert r.outliers_removed == 1
    assert truth.t_s[200] not in r.smoothed.t_s
    assert np.abs(r.track.position_at(truth.t_s) - truth.enu_m).max() < 0.05
    assert r.points_out == 2


def test_spikes_at_the_ends_are_dropped_too():
    truth = straight_track(duration_s=10.0)
    enu = truth.enu_m.copy()
    enu[0] += [0.0, 15.0, 0.0]
    enu[-1] += [-14.0, 0.0, 3.0]
    out = find_outliers(truth.t_s, enu)
    assert np.flatnonzero(out).tolist() == [0, len(enu) - 1]


def test_a_sharp_corner_is_kept():
    corner = np.array([60.0, 0.0, 20.0])
    truth = waypoint_track([[0, 0, 20], corner, [60, 60, 20]], speed_m_s=5.0)  # corner at 12 s
    for seed in range(4):
        r = revise(noisy_recording(truth, drift_m=0.0, rng=seed))
        k = np.linalg.norm(r.track.enu_m - corner, axis=1).argmin()
        assert 0 < k < len(r.track) - 1
        # smoothing rounds a 90-degree corner flown at 5 m/s by about a metre, no more
        assert np.linalg.norm(r.track.enu_m[k] - corner) < 1.5
        assert abs(r.track.t_s[k] - 12.0) < 0.5
        before, at, after = r.track.position_at([7.0, r.track.t_s[k], 17.0])
        v_in, v_out = at - before, after - at
        cos = v_in @ v_out / np.linalg.norm(v_in) / np.linalg.norm(v_out)
        assert np.degrees(np.arccos(cos)) > 80.0


def _outliers_full_rounds(t, p, min_spike_m=5.0, max_accel_m_s2=20.0):
    """The gate as documented, every round over every remaining sample."""
    out = np.zeros(len(t), dtype=bool)
    while True:
        idx = np.flatnonzero(~out)
        q, r = t[idx], p[idx]
        gap = np.zeros(len(idx))
        h = np.zeros(len(idx))
        for i in range(len(idx)):
            j, k = (1, 2) if i == 0 else (len(idx) - 2, len(idx) - 3) if i == len(idx) - 1 \
                else (i - 1, i + 1)
            line = r[j] + (r[k] - r[j]) * (q[i] - q[j]) / (q[k] - q[j])
            gap[i] = np.linalg.norm(r[i] - line)
            h[i] = abs(q[i] - q[j]) * abs(q[k] - q[i])
        scale = np.ones(len(idx))
        scale[[0, -1]] = 1.6
        bad = (gap > min_spike_m * scale) & (2 * gap / h > max_accel_m_s2)
        padded = np.r_[-np.inf, gap, -np.inf]
        worst = bad & (gap >= padded[:-2]) & (gap > padded[2:])
        if not worst.any():
            return out
        out[idx[worst]] = True


@pytest.mark.parametrize("seed", range(6))
def test_outlier_rounds_match_the_plain_definition(seed, monkeypatch):
    monkeypatch.setattr(outliers, "BLOCK", 16 + seed)  # blocks of arithmetic must not matter
    # 10 % spikes: plenty of neighbouring spikes, which need several rounds
    rec = noisy_recording(turning_track(duration_s=20.0), spike_fraction=0.1, rng=seed)
    got = find_outliers(rec.t_s, rec.enu_m)
    np.testing.assert_array_equal(got, _outliers_full_rounds(rec.t_s, rec.enu_m))
    assert got.sum() >= 15


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_tiny_and_wild_tracks_keep_at_least_three_samples(n):
    t = np.arange(n, dtype=float)
    p = np.random.default_rng(n).normal(0, 50, (n, 3))  # every sample looks like a spike
    out = find_outliers(t, p)
    assert (~out).sum() >= min(n, 3)
    r = revise(straight_track().replace(t_s=t, enu_m=p))
    assert r.points_out == len(r.track) >= min(n, 2)
    assert r.track.t_s[0] == r.smoothed.t_s[0] and r.track.t_s[-1] == r.smoothed.t_s[-1]


def test_real_manoeuvres_at_low_rate_are_not_outliers():
    # 1 Hz log of a 90-degree turn at 10 m/s: the corner sample is 7 m off its neighbours' line
    truth = waypoint_track([[0, 0, 20], [100, 0, 20], [100, 100, 20]], speed_m_s=10.0, rate_hz=1)
    assert not find_outliers(truth.t_s, truth.enu_m).any()


def test_smoothing_does_not_shift_time_and_removes_noise():
    t = np.arange(0.0, 120.0, 0.1)
    clean = np.column_stack([30 * np.sin(t / 8), 20 * np.cos(t / 11), 10 + 0.1 * t])
    noisy = clean + np.random.default_rng(0).normal(0, 0.6, clean.shape)
    sm = smooth(t, noisy)
    assert np.std(sm - clean) < 0.5 * np.std(noisy - clean)
    # no lag: the error is not correlated with the velocity (a delayed track's would be)
    vel = np.gradient(clean, t, axis=0)

    def lag_s(smoothed, truth, v):
        return -np.sum((smoothed - truth) * v) / np.sum(v * v)

    assert abs(lag_s(smooth(t, clean), clean, vel)) < 1e-4
    assert abs(lag_s(sm, clean, vel)) < 0.03  # a tenth of the 0.1 s sample step, noise only
    assert lag_s(np.roll(clean, 1, axis=0)[1:], clean[1:], vel[1:]) == pytest.approx(0.1, 0.05)
    # unevenly sampled (dropped samples): still close, still no lag
    keep = np.sort(np.random.default_rng(1).choice(len(t), len(t) * 2 // 3, replace=False))
    assert abs(lag_s(smooth(t[keep], clean[keep]), clean[keep], vel[keep])) < 1e-3
    sm2 = smooth(t[keep], noisy[keep])
    assert np.std(sm2 - clean[keep]) < 0.5 * np.std(noisy - clean)
    assert abs(lag_s(sm2, clean[keep], vel[keep])) < 0.03


def test_dropped_samples_do_not_reach_the_smoothed_track():
    rec = noisy_recording(turning_track(duration_s=60.0), spike_fraction=0.0, rng=8)
    drop = np.zeros(len(rec), dtype=bool)
    drop[[0, 17, 18, 300, len(rec) - 1]] = True
    a = smooth(rec.t_s, rec.enu_m, drop=drop)
    garbage = rec.enu_m.copy()
    garbage[drop] = 1e4
    np.testing.assert_array_equal(smooth(rec.t_s, garbage, drop=drop), a)
    # the same as smoothing only the kept samples (which are uneven: on an even grid)
    b = smooth(rec.t_s[~drop], rec.enu_m[~drop])
    assert a.shape == b.shape == (len(rec) - 5, 3)
    np.testing.assert_allclose(a, b, atol=1e-9)


@pytest.mark.parametrize("make", [straight_track, turning_track, hover_track])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_goal_ten_times_fewer_points_and_rms_under_a_metre(make, seed):
    truth = make(rate_hz=10.0) if make is hover_track else make(duration_s=120.0, rate_hz=10.0)
    rec = noisy_recording(truth, gps_noise_m=0.6, spike_fraction=0.01, rng=seed)
    r = revise(rec, tolerance_m=1.0)
    assert r.points_in / r.points_out >= 10
    assert _rms_m(r.track, truth) < 1.0
    assert r.outliers_removed >= round(0.01 * len(truth)) - 1
    assert r.max_deviation_m <= 1.0


def test_douglas_peucker_alone_follows_the_noise():
    truth = turning_track(duration_s=120.0)
    rec = noisy_recording(truth, rng=4)
    kept = douglas_peucker(rec.t_s, rec.enu_m, tolerance_m=1.0)
    assert len(kept) > len(rec) / 5  # why outlier removal and smoothing come first
