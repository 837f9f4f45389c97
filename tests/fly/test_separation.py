"""Separation monitor maths: levels, look-ahead, stale telemetry, agreement with a per-pair loop."""

import numpy as np
import pytest

from gcs.core.limits import Separation
from gcs.fly.separation import Level, Thresholds, assess
from tests.fly.pairloop import assess_loop

TH = Thresholds(separation=Separation(5.0, 2.0))


def _pair(p1, v1, p2, v2, age=(0.0, 0.0), th=TH):
    a = assess([p1, p2], [v1, v2], list(age), th)
    return a, Level(int(a.level[0]))


def test_far_apart_and_parallel_is_none():
    a, lv = _pair((0, 0, 10), (2, 0, 0), (0, 100, 10), (2, 0, 0))
    assert lv == Level.NONE
    assert a.distance_m[0] == pytest.approx(100.0)
    assert a.ttlos_s[0] == np.inf


def test_head_on_ttlos_and_levels_by_time():
    # closing at 10 m/s from 205 m apart on the same line: entry at (gap - 5) / 10 s
    for gap_m, expect in ((305.0, Level.NONE), (195.0, Level.ADVISORY), (105.0, Level.WARNING),
                          (45.0, Level.CRITICAL)):
        a, lv = _pair((0, 0, 10), (5, 0, 0), (gap_m, 0, 10), (-5, 0, 0))
        assert lv == expect, gap_m
        if expect != Level.NONE:
            assert a.ttlos_s[0] == pytest.approx((gap_m - 5.0) / 10.0)
            assert a.t_cpa_s[0] == pytest.approx(min(gap_m / 10.0, TH.advisory_ttlos_s))


def test_vertical_separation_keeps_crossing_safe():
    # crossing paths 3 m apart vertically (> V = 2 m, beyond the warning margin): never critical
    a, lv = _pair((-8, 0, 10), (5, 0, 0), (0, -8, 13), (0, 5, 0))
    assert lv == Level.ADVISORY
    assert a.ttlos_s[0] == np.inf
    assert a.d_cpa_m[0] == pytest.approx(3.0, abs=1e-6)


def test_loss_of_separation_now_is_critical():
    a, lv = _pair((0, 0, 10), (0, 0, 0), (3, 0, 11), (0, 0, 0))
    assert lv == Level.CRITICAL
    assert a.ttlos_s[0] == 0.0


def test_distance_margin_gives_warning_without_motion():
    _, lv = _pair((0, 0, 10), (0, 0, 0), (8, 0, 10), (0, 0, 0))
    assert lv == Level.WARNING
    _, lv = _pair((0, 0, 10), (0, 0, 0), (14, 0, 10), (0, 0, 0))
    assert lv == Level.ADVISORY


def test_stale_telemetry_is_never_safe():
    _, lv = _pair((0, 0, 10), (0, 0, 0), (500, 0, 10), (0, 0, 0))
    assert lv == Level.NONE
    a, lv = _pair((0, 0, 10), (0, 0, 0), (500, 0, 10), (0, 0, 0), age=(0.0, 5.0))
    assert lv == Level.WARNING and a.stale.tolist() == [False, True]
    a, lv = _pair((0, 0, 10), (0, 0, 0), (np.nan,) * 3, (np.nan,) * 3, age=(0.0, np.inf))
    assert lv == Level.WARNING
    # stale and close by last known position: critical, not merely a warning
    _, lv = _pair((0, 0, 10), (0, 0, 0), (2, 0, 10), (0, 0, 0), age=(0.0, 9.0))
    assert lv == Level.CRITICAL


def test_inactive_vehicles_are_ignored():
    a = assess([(0, 0, 0), (1, 0, 0)], [(0, 0, 0)] * 2, [0, 0], TH, active=[True, False])
    assert a.worst == Level.NONE
    assert a.distance_m[0] == np.inf


def test_a_vehicle_standing_on_the_ground_is_traffic_for_one_in_the_air():
    # 0 flies, 1 stands disarmed (present, not active) 3 m away, 2 stands 3 m from 1
    p, v = [(0, 0, 1), (3, 0, 0), (6, 0, 0)], [(0, 0, 0)] * 3
    a = assess(p, v, [0, 0, 0], TH, active=[True, False, False],
               present=[True, True, True])
    assert a.level[0] == Level.CRITICAL  # pair (0, 1): inside the cylinder
    assert a.level[2] == Level.NONE and a.distance_m[2] == np.inf  # (1, 2): both standing
    gone = assess(p, v, [0, 0, 0], TH, active=[True, False, False],
                  present=[True, False, True])
    assert gone.level[0] == Level.NONE  # no fresh position: not judged


def test_alerts_give_way_follows_rank():
    p = [(0, 0, 10), (3, 0, 10), (300, 0, 10)]
    v = [(0, 0, 0)] * 3
    alerts = assess(p, v, [0, 0, 0], TH).alerts()
    assert [(al.i, al.j, al.give_way, al.level) for al in alerts] == [(0, 1, 1, Level.CRITICAL)]
    alerts = assess(p, v, [0, 0, 0], TH, rank=[1, 0, 2]).alerts()
    assert alerts[0].give_way == 0
    d = alerts[0].as_dict(["a", "b", "c"])
    assert d["pair"] == ["a", "b"] and d["level"] == "critical" and d["give_way"] == "a"


def test_nearest_neighbour():
    a = assess([(0, 0, 0), (10, 0, 0), (50, 0, 0)], [(0, 0, 0)] * 3, [0, 0, 0], TH)
    k, d = a.nearest()
    assert k.tolist() == [1, 0, 1]
    assert d.tolist() == pytest.approx([10, 10, 40])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_vectorised_matches_per_pair_loop(seed):
    rng = np.random.default_rng(seed)
    n = 40
    p = rng.uniform(-80, 80, (n, 3))
    p[:, 2] = rng.uniform(5, 20, n)
    v = rng.normal(0, 4, (n, 3))
    age = np.where(rng.random(n) < 0.1, 10.0, 0.1)
    a = assess(p, v, age, TH)
    got = [(int(a.i[k]), int(a.j[k]), int(a.level[k])) for k in np.flatnonzero(a.level)]
    assert got == assess_loop(p.tolist(), v.tolist(), age.tolist(), TH)
    assert len(got) > 0


def test_thresholds_validate():
    with pytest.raises(ValueError):
        Thresholds(critical_ttlos_s=30.0)
    with pytest.raises(ValueError):
        Thresholds(separation=Separation(0.0, 2.0))


def test_truth_counts_a_pair_while_one_of_them_is_in_the_air():
    from gcs.fly.truth import TruthTracker

    pos = [np.array([(0, 0, 0), (4, 0, 0), (20, 0, 0)], float)]
    tt = TruthTracker(["a", "b", "c"], lambda: pos[0], Separation(5.0, 2.0))
    tt.sample(0.0, np.array([False, False, False]))  # all standing: 4 m apart is no flight
    assert all(p["min_normalised_separation"] is None for p in tt.report())
    pos[0] = np.array([(0, 0, 1.0), (4, 0, 0), (20, 0, 0)], float)
    tt.sample(0.1, np.array([True, False, False]))  # a lifts off next to b standing
    got = {tuple(p["pair"]): p["min_normalised_separation"] for p in tt.report()}
    assert got[("a", "b")] == pytest.approx(0.8) and got[("b", "c")] is None
