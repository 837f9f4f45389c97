"""Timing tolerance: separation at every relative offset within ±T, against a fine offset sweep."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.deconflict import detect
from gcs.deconflict.geometry import cylinder_ratio
from gcs.deconflict.tolerance import check_tolerant

from .helpers import random_crossing_tracks, track


def _reference(tracks, tol, h=5.0, v=2.0, step=0.01):
    """Exact check per offset on a fine grid: the set of pairs in conflict at some offset."""
    n = len(tracks)
    i, j = np.triu_indices(n, 1)
    pairs = np.stack([i, j + n], axis=1)
    out = set()
    for d in np.arange(-tol, tol + 1e-9, step) if tol > 0 else [0.0]:
        aug = [*tracks, *(tr.shifted(float(d)) for tr in tracks)]
        det = detect(aug, separation_h_m=h, separation_v_m=v, near_m=0.0, pairs=pairs)
        out |= {(p.i, p.j - n) for p in det.conflicts}
    return out


def test_ratio_is_the_smallest_violated_cylinder_scale():
    r, t = cylinder_ratio([[-50.0, 3.0, 1.0]], [[10.0, 0, 0]], 5.0, 2.0, 0.0, 10.0)
    assert r[0] == pytest.approx(0.6) and t[0] == pytest.approx(5.0)


def test_crossing_one_and_a_half_seconds_apart():
    # b crosses a's path 1.5 s after a at 10 m/s: 15 m apart at the crossing
    a = track([(0, -100, 0, 10), (20, 100, 0, 10)], "a")
    b = track([(1.5, 0, -100, 10), (21.5, 0, 100, 10)], "b")
    assert detect([a, b]).conflict_free
    assert check_tolerant([a, b], tolerance_s=0.5).conflict_free
    res = check_tolerant([a, b], tolerance_s=1.0)
    (c,) = res.conflicts
    # worst at b 1 s early: 0.5 s behind a, both 10 m/s at right angles: 5 sqrt(2)/2 apart
    assert c.offset_s == pytest.approx(-1.0)
    assert c.ratio == pytest.approx(5 * np.sqrt(2) / 2 / 5)
    assert c.windows and res.min_ratio == pytest.approx(c.ratio)
    assert (c.i, c.j) == (0, 1)
    assert res.to_dict()["conflicts"][0]["vehicles"] == ["a", "b"]


def test_zero_tolerance_is_the_exact_check():
    rng = np.random.default_rng(3)
    tracks = random_crossing_tracks(rng, 12)
    det = detect(tracks, near_m=0.0)
    res = check_tolerant(tracks, tolerance_s=0.0)
    assert {(c.i, c.j) for c in res.conflicts} == {(p.i, p.j) for p in det.conflicts}


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(2, 6), st.sampled_from([0.3, 1.0, 2.0]))
def test_verdict_equals_a_fine_offset_sweep(seed, n, tol):
    rng = np.random.default_rng(seed)
    tracks = random_crossing_tracks(rng, n, span_m=80.0)
    # spread departures so that many pairs are near misses in time
    tracks = [tr.shifted(float(rng.uniform(0, 4))) for tr in tracks]
    res = check_tolerant(tracks, tolerance_s=tol)
    ref = _reference(tracks, tol)
    got = {(c.i, c.j) for c in res.conflicts}
    assert ref <= got  # never optimistic
    for c in res.conflicts:  # every conflict it reports is a real one (or within millimetres)
        assert (c.i, c.j) in ref or c.ratio > 0.99


def test_no_conflict_is_reported_beyond_the_tolerance():
    # seen by the property test above: a pair whose only conflict lies 2.03 s apart was
    # reported for ±2 s because refinement looked past the grid's end
    rng = np.random.default_rng(943)
    tracks = random_crossing_tracks(rng, 6, span_m=80.0)
    tracks = [tr.shifted(float(rng.uniform(0, 4))) for tr in tracks]
    res = check_tolerant(tracks, tolerance_s=2.0)
    assert all(abs(c.offset_s) <= 2.0 + 1e-9 for c in res.conflicts)
    assert {(c.i, c.j) for c in res.conflicts} == _reference(tracks, 2.0)


def _sampled_ground_ratio(tracks, gm, tol, v_m, dt=0.01):
    """Sampled reference of the per-pair rule: over offsets d within ±tol (j flown d late) and
    times, min of max(dh / radius, dz / v) with radius H + the margin of the standing one."""
    from gcs.deconflict.margins import standing_s

    a, b = tracks
    sa, sb = standing_s(a.t_s, a.enu_m), standing_s(b.t_s, b.enu_m)
    t = np.arange(min(a.start_s, b.start_s) - 2, max(a.end_s, b.end_s) + 2 + tol, dt)
    worst = np.inf
    for d in np.linspace(-tol, tol, 41):
        pa, pb = a.position_at(t), b.shifted(d).position_at(t)
        ea = np.where(t <= sa[0], 0, np.where(t >= sa[1], 1, -1))
        eb = np.where(t <= sb[0] + d, 0, np.where(t >= sb[1] + d, 1, -1))
        rad = gm.radius_m(0, ea, 1, eb)
        dp = pb - pa
        worst = min(worst, float(np.maximum(np.hypot(dp[:, 0], dp[:, 1]) / rad,
                                            np.abs(dp[:, 2]) / v_m).min()))
    return worst


@pytest.mark.parametrize("b_departs_s", [0.0, 1.0, 2.5, 4.0, 8.0])
def test_ground_margins_match_a_sampled_reference(b_departs_s):
    """Pads 6 m apart: the pair keeps 5.98 m while one stands on its pad, H + 2 m once both
    are up. Climbing side by side conflicts; a late enough climb does not."""
    from gcs.deconflict.margins import ground_margins

    a = track([(0, 0, 0, 0), (4, 0, 0, 8), (14, -80, 0, 8), (18, -80, 0, 0)], "a")
    t0 = b_departs_s
    b = track([(0, 0, 6, 0), (t0 + 1e-3, 0, 6, 0), (t0 + 4, 0, 6, 8), (t0 + 14, 80, 6, 8),
               (t0 + 18, 80, 6, 0)], "b")
    gm, _ = ground_margins([a, b], 5.0, 2.0, 2.0, 1.0)
    res = check_tolerant([a, b], separation_h_m=7.0, separation_v_m=3.0, tolerance_s=1.0,
                         ground=gm)
    ref = _sampled_ground_ratio([a, b], gm, 1.0, 3.0)
    assert res.min_ratio == pytest.approx(ref, abs=2e-3)
    assert res.conflict_free == (ref >= 1.0)
    # the fleet-wide view: every pair at full margins conflicts standing 6 m apart
    assert not check_tolerant([a, b], separation_h_m=7.0, separation_v_m=3.0,
                              tolerance_s=1.0).conflict_free
