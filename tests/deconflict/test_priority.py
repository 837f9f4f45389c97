"""Prioritised planning for dense traffic: refusals, verified plans, profiles, margins, baseline."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.core.profile import ARDUPILOT, PX4
from gcs.deconflict import detect
from gcs.deconflict.dense import plan_dense, unresolvable
from gcs.deconflict.margins import standing_s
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


def _worst_ratio(a, b, h, v, *, tol=1.0, when=None):
    """Sampled reference: min over offsets within ±tol and times of max(dh / h, dz / v) of
    ``a`` against ``b`` flown late by the offset, where ``when(t, offset)`` (default always)."""
    t = np.arange(min(a.start_s, b.start_s) - 3, max(a.end_s, b.end_s) + 3 + tol, 0.02)
    worst = np.inf
    for d in np.linspace(-tol, tol, 21):
        pa, pb = a.position_at(t), b.shifted(d).position_at(t)
        ok = np.ones(t.size, bool) if when is None else when(t, d)
        r = np.maximum(np.hypot(*(pa - pb)[:, :2].T) / h, np.abs(pa - pb)[:, 2] / v)
        if ok.any():
            worst = min(worst, float(r[ok].min()))
    return worst


def _airborne(tr):
    """(t, offset) -> the track flown late by offset has left its pad and not yet landed."""
    t_dep, t_arr = standing_s(tr.t_s, tr.enu_m)
    return lambda t, d: (t > t_dep + d) & (t < t_arr + d)


def test_pads_h_plus_1_m_apart_keep_the_full_margin_once_both_are_airborne():
    # a and b stand 6 m apart (H + 1 m), climb side by side and cross mid-air (x ~ 12 m,
    # t ~ 7 s); c, from far away, crosses a's path
    a = track([(0, 0, 0, 0), (5, 0, 0, 10), (15, 60, 0, 10), (20, 60, 0, 0)], "a")
    b = track([(0, 0, 6, 0), (5, 0, 6, 10), (20, 60, -40, 10), (25, 60, -40, 0)], "b")
    c = track([(0, 30, -40, 0), (5, 30, -40, 10), (20, 30, 40, 10), (25, 30, 40, 0)], "c")
    res = plan_dense([a, b, c])
    assert res.conflict_free and res.margin_check.conflict_free
    assert not any(ch.margin_dropped for ch in res.choices)
    warn = [w for w in res.warnings if "margin" in w]
    assert warn == ["a and b: pads 6.00 m apart leave less than the horizontal margin: 0.98 m "
                    "while either stands there, 2.00 m in the air"]
    assert {(g["standing"], g["against"]) for g in res.parameters["ground_margins"]} == {
        ("a", "b"), ("b", "a")}
    fa, fb, fc = res.tracks
    both_up = lambda t, d: _airborne(fa)(t, 0.0) & _airborne(fb)(t, d)  # noqa: E731
    # in the air the pair keeps H + 2 m / V + 1 m at every offset within the tolerance ...
    assert _worst_ratio(fa, fb, 7.0, 3.0, when=both_up) >= 1.0 - 1e-3
    # (as recorded they meet in the crossing)
    assert _worst_ratio(a, b, 5.0, 2.0, tol=0.0) < 0.7
    # on the ground they keep what the pads leave, and never the cylinder itself
    assert _worst_ratio(fa, fb, 5.98, 3.0) >= 1.0 - 1e-3
    # the pairs with c keep the full margins all the time, standing or flying
    assert _worst_ratio(fa, fc, 7.0, 3.0) >= 1.0 - 1e-3
    assert _worst_ratio(fb, fc, 7.0, 3.0) >= 1.0 - 1e-3


def test_adjacent_pads_do_not_climb_out_side_by_side():
    # both take off at once 6 m apart and fly apart: only the climbs are side by side
    a = track([(0, 0, 0, 0), (5, 0, 0, 10), (15, -60, 0, 10), (20, -60, 0, 0)], "a")
    b = track([(0, 6, 0, 0), (5, 6, 0, 10), (15, 66, 0, 10), (20, 66, 0, 0)], "b")
    assert check_tolerant([a, b], separation_h_m=5.98, separation_v_m=3.0,
                          tolerance_s=1.0).conflict_free  # what the fleet-wide scalar allowed
    res = plan_dense([a, b])
    assert res.conflict_free and res.margin_check.conflict_free
    assert res.choices[1].kind != "none" and not res.choices[1].margin_dropped
    fa, fb = res.tracks
    both_up = lambda t, d: _airborne(fa)(t, 0.0) & _airborne(fb)(t, d)  # noqa: E731
    assert _worst_ratio(fa, fb, 7.0, 3.0, when=both_up) >= 1.0 - 1e-3
    # the planner's own verdict on the margins is the same rule
    assert res.margin_check.min_ratio >= 1.0
    _verify(res, mh=0.98)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(3, 7), st.sampled_from([0.5, 1.0]))
def test_random_dense_scenes_end_verified(seed, n, tol):
    rng = np.random.default_rng(seed)
    tracks = _ring(n, radius=30.0, jitter=3.0, rng=rng)
    res = plan_dense(tracks, timing_tolerance_s=tol)
    assert res.conflict_free  # pads and landing spots apart: a verified plan always exists
    _verify(res, tol=tol)
