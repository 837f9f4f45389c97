"""Synthetic truth tracks and noisy recordings: rates, shapes and the noise they promise."""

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


@pytest.mark.parametrize("rate_hz", [1.0, 5.0, 10.0, 50.0])
def test_truth_tracks_are_sampled_at_the_rate_and_fly_at_the_speed(rate_hz):
    for track in (straight_track(rate_hz=rate_hz, duration_s=30, speed_m_s=4.0),
                  turning_track(rate_hz=rate_hz, duration_s=30, speed_m_s=4.0, climb_m_s=0.0)):
        np.testing.assert_allclose(np.diff(track.t_s), 1 / rate_hz)
        assert track.duration_s == pytest.approx(30.0)
        v = track.segment_velocity_m_s()
        np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), 4.0, rtol=0.02)


def test_turning_track_turns_at_its_rate():
    track = turning_track(duration_s=60, turn_rate_deg_s=6.0)  # 360 degrees in 60 s
    v = track.segment_velocity_m_s()
    heading = np.unwrap(np.arctan2(v[:, 0], v[:, 1]))
    assert np.degrees(heading[-1] - heading[0]) == pytest.approx(360.0, abs=1.0)


def test_hover_track_holds_still_between_its_legs():
    track = hover_track(hover_s=20.0, leg_m=100.0, speed_m_s=5.0)
    hold = (track.t_s > 20.0) & (track.t_s < 40.0)
    np.testing.assert_allclose(track.enu_m[hold], [[100.0, 0.0, 20.0]] * hold.sum())
    assert track.position_at(60.0) == pytest.approx([100.0, 100.0, 20.0])


def test_waypoint_track_checks_its_input():
    with pytest.raises(ValueError, match="shape"):
        waypoint_track([[0, 0, 0]])


def test_noisy_recording_noise_drift_and_spikes():
    truth = straight_track(duration_s=2000.0)  # 20,001 samples
    rec = noisy_recording(truth, gps_noise_m=0.6, spike_fraction=0.01, rng=7)
    err = rec.enu_m - truth.enu_m
    size = np.linalg.norm(err, axis=1)
    spikes = size > 9.0
    assert spikes.sum() == pytest.approx(200, abs=3)
    assert size[spikes].min() > 8.0 and size[spikes].max() < 32.0
    # white noise 0.6 m per axis plus a slow 0.3 m drift
    per_axis = err[~spikes].std(axis=0)
    np.testing.assert_allclose(per_axis, np.hypot(0.6, 0.3), rtol=0.15)
    quick = np.diff(err[~spikes], axis=0).std(axis=0) / np.sqrt(2)  # drift cancels sample to sample
    np.testing.assert_allclose(quick, 0.6, rtol=0.05)
    assert rec.name == truth.name and rec.origin == truth.origin
    np.testing.assert_array_equal(rec.t_s, truth.t_s)


def test_noisy_recording_is_reproducible_from_its_seed():
    truth = turning_track(duration_s=20.0)
    a = noisy_recording(truth, rng=3)
    b = noisy_recording(truth, rng=np.random.default_rng(3))
    c = noisy_recording(truth, rng=4)
    np.testing.assert_array_equal(a.enu_m, b.enu_m)
    assert not np.array_equal(a.enu_m, c.enu_m)
