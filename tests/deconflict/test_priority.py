"""Prioritised planning for dense traffic: refusals, verified plans, profiles, margins, baseline."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.core.profile import ARDUPILOT, PX4
from gcs.deconflict import detect
from gcs.deconflict.priority import plan_dense, unresolvable
from gcs.deconflict.tolerance import check_tolerant
from gcs.errors import InputError

from .helpers import track


def _within_profile(tr, prof):
    v = tr.segment_velocity_m_s()
    return (np.hypot(v[:, 0], v[:, 1]).max() <= prof.speed_h_m_s + 1e-6
            and v[:, 2].max() <= prof.climb_m_s + 1e-6
            and (-v[:, 2]).max() <= prof.descent_m_s + 1e-6)


def _ring(n, radius=40.0, jitter=None, rng=None):
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n
        u = np.array([np.cos(a), np.sin(a)])
        p, q = u * radius, -u * (radius + 12)
        alt, t0 = 10.0, 0.0
        if jitter is not None:
            alt = 10 + rng.uniform(-jitter, jitter)
            t0 = rng.uniform(0, jitter)
        rows = [(t0, *p, 0), (t0 + 4, *p, alt), (t0 + 14, *q, alt), (t0 + 18, *q, 0)]
        if t0 > 0:
            rows.insert(0, (0.0, *p, 0))
        out.append(track(rows, f"v{k}"))
    return out


def _verify(res, h=5.0, v=2.0, mh=2.0, mv=1.0, tol=1.0, profiles=None):
    tracks = list(res.tracks)
    exact = check_tolerant(tracks, separation_h_m=h, separation_v_m=v, tolerance_s=tol)
    assert res.conflict_free == (detect(tracks, near_m=0.0).conflict_free
                                 and exact.conflict_free)
    if res.conflict_free:  # the margins held too, at every offset
        assert check_tolerant(tracks, separation_h_m=h + mh, separation_v_m=v + mv,
                              tolerance_s=tol).conflict_free
    for n, tr in enumerate(tracks):
        prof = profiles[n] if profiles else PX4
        assert _within_profile(tr, prof), tr.name
        np.testing.assert_allclose(tr.enu_m[[0, -1]], res.original[n].enu_m[[0, -1]])


def test_pads_closer_than_h_are_refused_naming_both():
    a = track([(0, 0, 0, 0), (3, 0, 0, 10), (13, 100, 0, 10), (16, 100, 0, 0)], "pad_a")
    b = track([(0, 3, 0, 0), (3, 3, 50, 10), (13, 3, 150, 10), (16, 3, 150, 0)], "pad_b")
    with pytest.raises(InputError, match=r"vehicles pad_a and pad_b: pads 3\.0 m apart"):
        plan_dense([a, b])
    res = plan_dense([a, b], plan_anyway=True)
    assert not res.conflict_free and any("planned anyway" in w for w in res.warnings)
    c = track([(0, 0, 60, 0), (3, 0, 60, 10), (13, 100, 3, 10), (16, 100, 3, 0)], "c")
    assert [(i, j) for i, j, _ in unresolvable([a, c], 5.0, 2.0)] == [(0, 1)]  # landing spots


def test_ring_through_one_point_is_verified_with_margins_and_tolerance():
    tracks = _ring(8)
    assert not detect(tracks, near_m=0.0).conflict_free
    res = plan_dense(tracks)
    assert res.conflict_free and res.tolerant.conflict_free and res.margin_check.conflict_free
    _verify(res)
    kinds = {c.kind for c in res.choices}
    assert "none" in kinds and kinds - {"none"}  # the first keeps its flight, others give way
    assert res.choices[0].kind == "none"
    rep = res.details()
    assert rep["timing_tolerance"]["conflict_free"] and rep["with_margins"]["worst_ratio"] >= 1


def test_every_manoeuvre_beats_delays_only():
    tracks = _ring(10)
    full = plan_dense(tracks)
    delay = plan_dense(tracks, method="delay")
    assert full.conflict_free and delay.conflict_free
    assert {c.kind for c in delay.choices} <= {"none", "delay"}

    def added(res):
        return sum(b.end_s - a.end_s for a, b in zip(res.original, res.tracks, strict=True))

    assert added(full) <= 0.7 * added(delay)


def test_priority_and_per_vehicle_profiles():
    tracks = _ring(4)
    profs = [PX4, ARDUPILOT, PX4, ARDUPILOT]
    res = plan_dense(tracks, profiles=profs, priority=["v3"])
    assert res.choices[3].kind == "none" and res.rank[3] == 0
    _verify(res, profiles=profs)
    assert [r.profile.autopilot for r in res.retimed] == ["px4", "ardupilot", "px4", "ardupilot"]


def test_pads_inside_the_margin_shrink_it_with_a_warning():
    a = track([(0, 0, 0, 0), (3, 0, 0, 10), (13, 100, 0, 10), (16, 100, 0, 0)], "a")
    b = track([(0, 6, 0, 0), (3, 6, 50, 10), (13, 6, 150, 10), (16, 6, 150, 0)], "b")
    res = plan_dense([a, b])
    assert res.parameters["margin_h_m"] == pytest.approx(0.99)
    assert any("margin reduced to 0.99 m" in w for w in res.warnings)
    assert res.conflict_free


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(3, 7), st.sampled_from([0.5, 1.0]))
def test_random_dense_scenes_end_verified(seed, n, tol):
    rng = np.random.default_rng(seed)
    tracks = _ring(n, radius=30.0, jitter=3.0, rng=rng)
    res = plan_dense(tracks, timing_tolerance_s=tol)
    assert res.conflict_free  # pads and landing spots apart: a verified plan always exists
    _verify(res, tol=tol)
