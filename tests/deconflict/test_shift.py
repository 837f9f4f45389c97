"""Conflicting departure shifts in closed form, the pruning index, and the planner's queries.

Each is checked against something independent: the intervals against the exact check of
shifted copies, the index against all pairs of pieces, the queries against the tolerant check.
"""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.core.profile import PX4
from gcs.deconflict import detect
from gcs.deconflict.index import FixedIndex
from gcs.deconflict.margins import ground_margins
from gcs.deconflict.retime import retime
from gcs.deconflict.shift import first_free, merge, pair_intervals, pieces_of
from gcs.deconflict.tolerance import check_tolerant

from .helpers import shift_search, track


def _random_track(rng, name, side_m=20.0):
    """A few random timed points: climbs, level runs, hovers, vertical legs, standing still."""
    n = int(rng.integers(1, 7))
    t = np.cumsum(rng.uniform(0.3, 6.0, n))
    t -= t[0] - rng.uniform(-5, 5)
    p = rng.uniform(-side_m, side_m, (n, 3))
    p[:, 2] = rng.uniform(0, 8, n)
    kind = rng.integers(0, 4)
    if kind == 1:
        p[1:, 2] = p[0, 2]  # level
    elif kind == 2 and n > 1:
        p[1:, :2] = p[0, :2]  # vertical only
    elif kind == 3 and n > 2:
        p[2] = p[1]  # a hover
    return track(np.column_stack([t, p]), name)


def _union(a, b, h, v):
    qa, qb = pieces_of(a), pieces_of(b)
    ia, ib = np.meshgrid(np.arange(len(qa)), np.arange(len(qb)), indexing="ij")
    lo, hi, hit = pair_intervals(qa, ia.ravel(), qb, ib.ravel(), h, v)
    return merge(lo[hit], hi[hit])


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 100_000))
def test_conflicting_shifts_equal_the_exact_check_of_shifted_copies(seed):
    rng = np.random.default_rng(seed)
    a, b = _random_track(rng, "a"), _random_track(rng, "b")
    h, v = rng.uniform(2, 8), rng.uniform(1, 3)
    lo, hi = _union(a, b, h, v)
    for d in np.linspace(-30, 30, 151):
        exact = not detect([b, a.shifted(d)], separation_h_m=h, separation_v_m=v,
                           near_m=0.0).conflict_free
        inside = bool(((d > lo + 1e-6) & (d < hi - 1e-6)).any())
        outside = not bool(((d >= lo - 1e-6) & (d <= hi + 1e-6)).any())
        assert not (inside and not exact), (d, lo, hi)
        assert not (outside and exact), (d, lo, hi)


def test_crossing_shifts_by_hand():
    """b flies east along y = 0 at 10 m/s, over the origin at t = 10 s. a stands at the
    origin (and before its start) until u = 4 s, then flies north at 10 m/s. Flown d late, a
    leaves at c = 4 + d; the squared distance / 100 is (t - 10)^2 + (t - c)^2 once it left,
    smallest (10 - c)^2 / 2 at t = (10 + c) / 2: a conflict (H = 5 m) iff c > 10 - sqrt(0.5).
    Later departures keep it at the origin while b passes, so every larger d conflicts."""
    a = track([(0, 0, 0, 10), (4, 0, 0, 10), (14, 0, 100, 10)], "a")
    b = track([(0, -100, 0, 10), (20, 100, 0, 10)], "b")
    lo, hi = _union(a, b, 5.0, 2.0)
    assert lo.size == 1
    assert lo[0] == pytest.approx(6 - np.sqrt(0.5), abs=1e-6)
    assert hi[0] > 1000
    assert not detect([b, a.shifted(lo[0] + 1e-3)], near_m=0.0).conflict_free
    assert detect([b, a.shifted(lo[0] - 1e-3)], near_m=0.0).conflict_free


def test_first_free_delay_keeps_the_whole_tolerance_clear():
    lo, hi = np.array([-1.0, 3.2]), np.array([2.0, 5.0])
    assert first_free(lo, hi, 1.0, 0.5, 100.0) == 6.5  # [5.5, 7.5] misses both
    assert first_free(lo, hi, 0.0, 0.5, 100.0) == 2.5
    assert first_free(lo, hi, 1.0, 0.5, 6.0) is None
    assert first_free(np.zeros(0), np.zeros(0), 1.0, 0.5, 3.0, start_s=1.2) == 1.5
    assert first_free(lo, hi, 1.0, 0.5, 100.0, start_s=7.0) == 7.0


def _flight(p, q, rng, name, wait_s=20.0):
    """Waits up to ``wait_s`` on pad ``p``, climbs, flies to ``q`` and lands there (retimed)."""
    alt = rng.uniform(8, 20)
    t0 = rng.uniform(0, wait_s)
    t1 = t0 + alt / 2
    t2 = t1 + float(np.linalg.norm(q - p)) / 8.0 + 1.0
    tr = track([(0, *p, 0), (t0, *p, 0), (t1, *p, alt), (t2, *q, alt), (t2 + alt, *q, 0)], name)
    return retime(tr, PX4).flown


def _flown(n, rng):
    return [_flight(rng.uniform(0, 120, 2), rng.uniform(0, 120, 2), rng, f"s{k}")
            for k in range(n)]


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 100_000), st.integers(3, 14), st.floats(0.0, 60.0))
def test_index_keeps_every_pair_that_conflicts(seed, n, span_s):
    """What the index leaves out cannot conflict: over the shift range asked, the union of
    the kept pairs' intervals equals the union over all pairs of pieces."""
    rng = np.random.default_rng(seed)
    flown = _flown(n, rng)
    index = FixedIndex(7.01)
    for k, tr in enumerate(flown[:-1]):
        index.add(k, pieces_of(tr))
    q = pieces_of(flown[-1])
    d_lo, d_hi = -1.0, -1.0 + span_s
    ia, ib = index.pairs(q, d_lo, d_hi, 7.01, 3.01)
    fp, _ = index.pieces()
    aa, bb = np.meshgrid(np.arange(len(q)), np.arange(len(fp)), indexing="ij")
    lo_all, hi_all, hit_all = pair_intervals(q, aa.ravel(), fp, bb.ravel(), 7.01, 3.01)
    lo, hi, hit = pair_intervals(q, ia, fp, ib, 7.01, 3.01)

    def clipped(lo, hi):
        m = (lo <= d_hi) & (hi >= d_lo)
        return merge(np.maximum(lo[m], d_lo), np.minimum(hi[m], d_hi))

    got, want = clipped(lo[hit], hi[hit]), clipped(lo_all[hit_all], hi_all[hit_all])
    np.testing.assert_allclose(got[0], want[0])
    np.testing.assert_allclose(got[1], want[1])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 100_000), st.integers(2, 10), st.sampled_from([0.0, 0.5, 1.0]))
def test_clear_verdict_agrees_with_the_tolerant_check(seed, n, tol):
    """A query says clear only when the tolerant check (every offset within ±T, exact
    cylinder) agrees, and is never more cautious than the check with 2 cm more."""
    rng = np.random.default_rng(seed)
    flown = _flown(n, rng)
    h, v = 7.0, 3.0
    srch = shift_search(flown[:-1], h, v, tol)
    me = flown[-1]
    for d in (0.0, 3.0, 7.5):
        q = srch.clear(n - 1, me.shifted(d))
        pairs = [(k, n - 1) for k in range(n - 1)]
        tracks = [*flown[:-1], me.shifted(d)]
        exact = check_tolerant(tracks, separation_h_m=h, separation_v_m=v, tolerance_s=tol,
                               pairs=pairs)
        wider = check_tolerant(tracks, separation_h_m=h + 0.02, separation_v_m=v + 0.02,
                               tolerance_s=tol, pairs=pairs)
        if not q.conflict:
            assert exact.conflict_free
        if wider.conflict_free:
            assert not q.conflict
        if q.conflict:
            assert set(q.partners) >= {c.i for c in exact.conflicts}
    # a delay found clears the whole tolerance; one is found when no vehicle stands (before
    # or after its flight) where this one stands
    ends = np.array([[tr.enu_m[0], tr.enu_m[-1]] for tr in flown[:-1]]).reshape(-1, 3)
    mine = me.enu_m[[0, -1]]
    gap = np.hypot(*(ends[:, None, :2] - mine[None, :, :2]).transpose(2, 0, 1))
    if (gap < h + 0.01).any():
        return
    delay = srch.first_delay(n - 1, me, 300.0)
    assert delay is not None
    assert check_tolerant([*flown[:-1], me.shifted(delay)], separation_h_m=h, separation_v_m=v,
                          tolerance_s=tol, pairs=[(k, n - 1) for k in range(n - 1)]
                          ).conflict_free
    if delay >= 0.5:  # and the step below does not
        assert srch.clear(n - 1, me.shifted(delay - 0.5)).conflict or \
            srch.first_delay(n - 1, me, delay - 0.5) is None


def test_per_pair_radii_equal_one_radius_at_a_time():
    rng = np.random.default_rng(3)
    a, b = _random_track(rng, "a"), _random_track(rng, "b")
    qa, qb = pieces_of(a), pieces_of(b)
    ia, ib = (x.ravel() for x in np.meshgrid(np.arange(len(qa)), np.arange(len(qb)),
                                              indexing="ij"))
    h = rng.uniform(2, 8, ia.size)
    lo, hi, hit = pair_intervals(qa, ia, qb, ib, h, 2.0)
    for k in range(ia.size):
        lo1, hi1, hit1 = pair_intervals(qa, ia[k:k + 1], qb, ib[k:k + 1], float(h[k]), 2.0)
        assert hit[k] == hit1[0]
        if hit[k]:
            assert (lo[k], hi[k]) == pytest.approx((lo1[0], hi1[0]))


def _close_pads(n, rng):
    """Like _flown, but the pads on a 6 m line (H + 1 m apart) and the landing spots too."""
    return [_flight(np.array([6.0 * k, 0.0]), np.array([6.0 * (n - 1 - k), 50.0]), rng,
                    f"s{k}", wait_s=6.0) for k in range(n)]


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 100_000), st.integers(2, 6), st.sampled_from([0.0, 1.0]))
def test_clear_verdict_with_ground_margins_agrees_with_the_tolerant_check(seed, n, tol):
    """With per-pair margins (pads H + 1 m apart) the query and the tolerant check apply the
    same rule: clear only when the check agrees, never more cautious than 2 cm more."""
    rng = np.random.default_rng(seed)
    flown = _close_pads(n, rng)
    h, v, mh, mv = 5.0, 2.0, 2.0, 1.0
    gm, _ = ground_margins(flown, h, v, mh, mv)
    assert gm.near(n - 1)
    srch = shift_search(flown[:-1], h + mh, v + mv, tol, ground=gm)
    wide = dataclasses.replace(gm, h_m=h + 0.02)
    me = flown[-1]
    pairs = [(k, n - 1) for k in range(n - 1)]
    for d in (0.0, 1.5, 4.0, 9.0):
        q = srch.clear(n - 1, me.shifted(d))
        tracks = [*flown[:-1], me.shifted(d)]
        exact = check_tolerant(tracks, separation_h_m=h + mh, separation_v_m=v + mv,
                               tolerance_s=tol, pairs=pairs, ground=gm)
        wider = check_tolerant(tracks, separation_h_m=h + mh + 0.02,
                               separation_v_m=v + mv + 0.02, tolerance_s=tol, pairs=pairs,
                               ground=wide)
        if not q.conflict:
            assert exact.conflict_free
        if wider.conflict_free:
            assert not q.conflict
    # a delay exists (the others stand on adjacent pads only with the reduced margin) and
    # clears the tolerance
    delay = srch.first_delay(n - 1, me, 300.0)
    assert delay is not None
    assert check_tolerant([*flown[:-1], me.shifted(delay)], separation_h_m=h + mh,
                          separation_v_m=v + mv, tolerance_s=tol, pairs=pairs,
                          ground=gm).conflict_free
