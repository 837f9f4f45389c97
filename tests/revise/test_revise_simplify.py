"""Douglas-Peucker: same result as the textbook recursion, and the SED guarantee as a property."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.core.trajectory import Trajectory
from gcs.errors import InputError
from gcs.record.synthetic import DEFAULT_ORIGIN, noisy_recording, turning_track
from gcs.revise import deviations_m, douglas_peucker, revise, simplify


def _reference(t, p, tol, tol_v, mode):
    """Textbook recursive Douglas-Peucker, one chord at a time, in plain Python."""
    scale = np.array([1.0, 1.0, 1.0 if tol_v is None else tol / tol_v])

    def dist(i, a, b):
        if mode == "sed":
            q = p[a] + (p[b] - p[a]) * (t[i] - t[a]) / (t[b] - t[a])
            d = p[i] - q
            if tol_v is None:
                return float(d @ d) / tol**2
            return max((d[0] ** 2 + d[1] ** 2) / tol**2, d[2] ** 2 / tol_v**2)
        pa, pb, pi = p[a] * scale, p[b] * scale, p[i] * scale
        u = pb - pa
        f = 0.0 if u @ u == 0 else min(1.0, max(0.0, float((pi - pa) @ u) / float(u @ u)))
        d = pi - (pa + u * f)
        return float(d @ d) / tol**2

    keep = {0, len(t) - 1}

    def rec(a, b):
        if b - a < 2:
            return
        scores = [dist(i, a, b) for i in range(a + 1, b)]
        k = int(np.argmax(scores))
        if scores[k] > 1.0:
            m = a + 1 + k
            keep.add(m)
            rec(a, m)
            rec(m, b)

    rec(0, len(t) - 1)
    return np.array(sorted(keep))


@pytest.mark.parametrize("mode", ["sed", "spatial"])
@pytest.mark.parametrize("tol_v", [None, 0.3])
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("big_chord", [10**9, 40])
def test_same_points_as_the_recursive_textbook_version(mode, tol_v, seed, big_chord, monkeypatch):
    # big_chord 40: long chords take the one-at-a-time path, short ones the batched path
    monkeypatch.setattr(simplify, "BIG_CHORD", big_chord)
    rng = np.random.default_rng(seed)
    n = 300
    t = np.cumsum(rng.uniform(0.05, 0.3, n))
    p = np.cumsum(rng.normal(0, 0.7, (n, 3)), axis=0)
    got = douglas_peucker(t, p, tolerance_m=1.0, tolerance_v_m=tol_v, mode=mode)
    np.testing.assert_array_equal(got, _reference(t, p, 1.0, tol_v, mode))
    assert 2 < len(got) < n


@pytest.mark.parametrize("mode", ["sed", "spatial"])
def test_both_chord_paths_and_blocking_agree_on_a_long_track(mode, monkeypatch):
    track = noisy_recording(turning_track(duration_s=1000.0), rng=0)
    t, p = track.t_s, track.enu_m
    results = []
    # (BIG_CHORD, BLOCK): all batched in one block; one chord at a time in blocks of 7 points;
    # a mix, batches split every 64 points
    for big, block in ((10**9, 10**9), (2, 7), (50, 64)):
        monkeypatch.setattr(simplify, "BIG_CHORD", big)
        monkeypatch.setattr(simplify, "BLOCK", block)
        results.append(douglas_peucker(t, p, mode=mode))
    for other in results[1:]:
        np.testing.assert_array_equal(results[0], other)
    assert 100 < len(results[0]) < 0.9 * len(t)


def test_tiny_tracks_and_bad_parameters():
    np.testing.assert_array_equal(douglas_peucker([0.0], [[0, 0, 0]]), [0])
    np.testing.assert_array_equal(douglas_peucker([0.0, 1.0], [[0, 0, 0], [1, 1, 1]]), [0, 1])
    with pytest.raises(ValueError, match="tolerance_m"):
        douglas_peucker([0, 1, 2], np.zeros((3, 3)), tolerance_m=0.0)
    with pytest.raises(ValueError, match="mode"):
        douglas_peucker([0, 1, 2], np.zeros((3, 3)), mode="2d")
    track = Trajectory([0, 1, 2], np.zeros((3, 3)), DEFAULT_ORIGIN)
    with pytest.raises(InputError, match="tolerance_v_m"):
        revise(track, tolerance_v_m=-1.0)


def test_sed_keeps_timing_where_spatial_does_not():
    # constant position but a stop: spatially a straight line, in time two different speeds
    t = np.arange(0.0, 30.0, 0.1)
    x = np.where(t < 10, t * 5.0, 50.0 + (t - 10) * 0.5)
    p = np.column_stack([x, np.zeros_like(t), np.zeros_like(t)])
    spatial = douglas_peucker(t, p, mode="spatial")
    sed = douglas_peucker(t, p, mode="sed")
    assert len(spatial) == 2
    assert 100 in sed  # the change of speed at t = 10 s
    assert deviations_m(t, p, sed).max() <= 1.0
    assert deviations_m(t, p, spatial, mode="sed").max() > 10.0
    assert deviations_m(t, p, spatial, mode="spatial").max() < 1e-9


@st.composite
def tracks(draw):
    n = draw(st.integers(3, 120))
    dt = draw(st.lists(st.floats(0.01, 3.0), min_size=n - 1, max_size=n - 1))
    steps = draw(
        st.lists(
            st.tuples(*[st.floats(-20, 20, allow_nan=False)] * 3), min_size=n - 1, max_size=n - 1
        )
    )
    t = np.concatenate([[0.0], np.cumsum(dt)])
    p = np.vstack([[0.0, 0.0, 0.0], np.cumsum(np.array(steps), axis=0)])
    return Trajectory(t, p, DEFAULT_ORIGIN, "random")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(track=tracks(), tol=st.floats(0.05, 10.0))
def test_revised_stays_within_tolerance_of_smoothed_at_every_recorded_time(track, tol):
    r = revise(track, tolerance_m=tol)
    s = r.smoothed
    gap = np.linalg.norm(r.track.position_at(s.t_s) - s.enu_m, axis=1)
    assert gap.max() <= tol * (1 + 1e-9) + 1e-9
    assert r.max_deviation_m == pytest.approx(gap.max(), abs=1e-9)
    assert r.track.t_s[0] == s.t_s[0] and r.track.t_s[-1] == s.t_s[-1]
    assert np.isin(r.track.t_s, s.t_s).all()
    assert r.points_in == len(track) and r.points_out == len(r.track)
    assert r.points_in == len(s) + r.outliers_removed


@settings(max_examples=40, deadline=None)
@given(track=tracks(), tol=st.floats(0.05, 5.0), tol_v=st.floats(0.05, 5.0))
def test_separate_vertical_tolerance_holds_on_each_axis(track, tol, tol_v):
    r = revise(track, tolerance_m=tol, tolerance_v_m=tol_v)
    d = r.track.position_at(r.smoothed.t_s) - r.smoothed.enu_m
    assert np.hypot(d[:, 0], d[:, 1]).max() <= tol * (1 + 1e-9) + 1e-9
    assert np.abs(d[:, 2]).max() <= tol_v * (1 + 1e-9) + 1e-9


@settings(max_examples=40, deadline=None)
@given(track=tracks(), tol=st.floats(0.05, 5.0))
def test_spatial_mode_stays_within_tolerance_of_the_path(track, tol):
    r = revise(track, tolerance_m=tol, mode="spatial")
    assert r.max_deviation_m <= tol * (1 + 1e-9) + 1e-9
    kept = np.flatnonzero(np.isin(r.smoothed.t_s, r.track.t_s))
    dev = deviations_m(r.smoothed.t_s, r.smoothed.enu_m, kept, mode="spatial")
    assert dev.max() <= tol * (1 + 1e-9) + 1e-9
