"""The planner: the paper's example, deterministic directions, priorities, limits, fallbacks."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.core.trajectory import common_origin
from gcs.deconflict import detect, plan
from gcs.errors import InputError

from .helpers import random_crossing_tracks, sampled, track

MISSIONS = Path(__file__).resolve().parents[2] / "missions" / "paper-crossing"


def _speeds(tr):
    v = tr.segment_velocity_m_s()
    return np.hypot(v[:, 0], v[:, 1]).max(), np.abs(v[:, 2]).max()


def _assert_within_limits(result, vmax_h, vmax_v):
    for a, b in zip(result.original, result.tracks, strict=True):
        ha, va = _speeds(a)
        hb, vb = _speeds(b)
        assert hb <= max(vmax_h, ha) + 1e-6
        assert vb <= max(vmax_v, va) + 1e-6
        np.testing.assert_allclose(b.enu_m[0], a.enu_m[0])  # ground points never move
        np.testing.assert_allclose(b.enu_m[-1], a.enu_m[-1])


def _sampled_conflict_free(tracks, h=5.0, v=2.0):
    t0 = min(tr.start_s for tr in tracks) - 1
    t1 = max(tr.end_s for tr in tracks) + 1
    ref = sampled(tracks, np.arange(t0, t1, 0.002), h, v)
    return not any(inside.any() for inside, *_ in ref.values())


def test_paper_example_two_collisions_resolved_along_z():
    from gcs.record import read_track
    from gcs.revise import revise

    tracks = common_origin(
        [revise(read_track(MISSIONS / f"{n}.csv")).track for n in ("uav1", "uav2")]
    )
    res = plan(tracks, priority=["uav2", "uav1"], max_speed_h_m_s=12.0)
    assert len(res.before.conflicts) == 1 and len(res.before.conflicts[0].windows) == 2
    detours = [m for m in res.manoeuvres if m.kind == "detour"]
    assert [m.source for m in detours] == ["prediction", "prediction"]
    # the paper predicted its collisions at t = 3.5 s and 6.5 s
    assert [m.t_cpa_s for m in detours] == [pytest.approx(3.5, abs=0.3),
                                            pytest.approx(6.5, abs=0.3)]
    for m in detours:
        assert m.vehicle == 0 and m.against == 1  # uav1 gives way, as the paper's A_1
        assert m.displacement_m[0] == 0 and m.displacement_m[1] == 0  # along Z only
        assert abs(m.displacement_m[2]) > 1.0
    assert res.conflict_free and res.after.conflict_free
    assert _sampled_conflict_free(res.tracks)
    np.testing.assert_array_equal(res.tracks[1].enu_m, tracks[1].enu_m)  # uav2 keeps its path


def test_head_on_climbs_deterministically():
    a = track([(0, 0, 0, 0), (2, 0, 0, 10), (22, 200, 0, 10), (24, 200, 0, 0)], "a")
    b = track([(0, 200, 0, 0), (2, 200, 0, 10), (22, 0, 0, 10), (24, 0, 0, 0)], "b")
    res = plan([a, b])
    (m,) = res.manoeuvres
    assert (m.vehicle, m.kind) == (1, "detour")  # the lower index keeps its path
    assert m.miss_m == pytest.approx(0, abs=1e-9)
    assert m.displacement_m[2] > 0 and m.displacement_m[:2] == (0.0, 0.0)  # climbs
    assert res.conflict_free and _sampled_conflict_free(res.tracks)
    assert plan([a, b]).tracks[1].enu_m.tolist() == res.tracks[1].enu_m.tolist()


@pytest.mark.parametrize("hoverer", [0, 1])
def test_hovering_vehicle_in_the_way(hoverer):
    hover = track([(0, 50, 0, 0), (3, 50, 0, 10), (40, 50, 0.5, 10), (43, 50, 0.5, 0)], "h")
    mover = track([(0, 0, 0, 0), (2, 0, 0, 10), (12, 100, 0, 10), (14, 100, 0, 0)], "m")
    tracks = [hover, mover] if hoverer == 0 else [mover, hover]
    res = plan(tracks)
    assert not res.before.conflict_free
    assert res.conflict_free and _sampled_conflict_free(res.tracks)
    assert {m.vehicle for m in res.manoeuvres} == {1}
    _assert_within_limits(res, 10.0, 3.0)


def test_priority_decides_who_gives_way():
    a = track([(0, -100, 0, 0), (2, -100, 0, 10), (22, 100, 0, 10), (24, 100, 0, 0)], "a")
    b = track([(0, 0, -100, 0), (2, 0, -100, 10), (22, 0, 100, 10), (24, 0, 100, 0)], "b")
    assert {m.vehicle for m in plan([a, b]).manoeuvres} == {1}
    res = plan([a, b], priority=["b"])
    assert {m.vehicle for m in res.manoeuvres} == {0} and res.rank == (1, 0)
    with pytest.raises(InputError, match="'c'"):
        plan([a, b], priority=["c"])


def test_detour_too_fast_falls_back_to_a_delay():
    # Both cruise at the speed limit, vertical moves are nearly impossible (0.05 m/s): no
    # detour fits, so the give-way vehicle waits.
    a = track([(0, -100, 0, 0), (5, -100, 0, 10), (25, 100, 0, 10), (30, 100, 0, 0)], "a")
    b = track([(0, 0, -100, 0), (5, 0, -100, 10), (25, 0, 100, 10), (30, 0, 100, 0)], "b")
    res = plan([a, b], max_speed_h_m_s=10.0, max_speed_v_m_s=0.05)
    kinds = [m.kind for m in res.manoeuvres]
    assert kinds and set(kinds) == {"delay"}
    assert res.conflict_free and _sampled_conflict_free(res.tracks)
    assert res.tracks[1].end_s > b.end_s and res.tracks[0] is a
    _assert_within_limits(res, 10.0, 2.0)  # 2.0: a and b climb at 2 m/s themselves


def test_no_new_conflicts_with_third_vehicles():
    a = track([(0, -100, 0, 0), (2, -100, 0, 10), (22, 100, 0, 10), (24, 100, 0, 0)], "a")
    b = track([(0, 0, -100, 0), (2, 0, -100, 10), (22, 0, 100, 10), (24, 0, 100, 0)], "b")
    # c flies just above the crossing, where b's first choice (climb) would put it
    c = track([(0, -100, 30, 0), (2, -100, 30, 12.6), (22, 100, -30, 12.6),
               (24, 100, -30, 0)], "c")
    assert detect([b, c]).conflict_free and detect([a, c]).conflict_free
    res = plan([a, b, c])
    assert res.conflict_free and _sampled_conflict_free(res.tracks)
    for p in res.after.pairs:
        assert not p.windows


def test_unresolvable_ground_conflict_is_reported():
    # two pads 3 m apart: on the ground before take-off they are inside the cylinder
    a = track([(0, 0, 0, 0), (3, 0, 0, 10), (13, 100, 0, 10), (16, 100, 0, 0)], "a")
    b = track([(0, 3, 0, 0), (3, 3, 50, 10), (13, 3, 150, 10), (16, 3, 150, 0)], "b")
    res = plan([a, b])
    assert not res.conflict_free
    (p,) = res.after.conflicts
    assert (p.i, p.j) == (0, 1) and p.windows[0].start_s == pytest.approx(0)
    assert p.windows[0].min_distance_m == pytest.approx(3)


def test_iteration_cap_stops_and_reports():
    rng = np.random.default_rng(0)
    tracks = random_crossing_tracks(rng, 8, span_m=100)
    capped = plan(tracks, max_sweeps=1)
    assert capped.hit_cap and capped.sweeps == 1 and not capped.conflict_free
    exact = detect(capped.tracks)
    assert [(p.i, p.j) for p in exact.conflicts] == [(p.i, p.j) for p in capped.after.conflicts]
    full = plan(tracks)  # the same scene, given the sweeps it needs
    assert full.conflict_free and not full.hit_cap and full.sweeps > 1


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 8))
def test_plan_is_verified_or_lists_exactly_what_remains(seed, n):
    rng = np.random.default_rng(seed)
    tracks = random_crossing_tracks(rng, n, span_m=float(rng.uniform(40, 160)))
    res = plan(tracks)
    exact = detect(res.tracks)  # an independent exact check of the emitted tracks
    windows = lambda det: [(p.i, p.j, [(w.start_s, w.end_s) for w in p.windows])  # noqa: E731
                           for p in det.conflicts]
    assert windows(res.after) == windows(exact)
    assert res.conflict_free == exact.conflict_free
    # windows are reported within the tracks' span (before and after it nothing moves)
    t = np.arange(min(tr.start_s for tr in res.tracks), max(tr.end_s for tr in res.tracks),
                  0.005)
    ref = sampled(res.tracks, t)
    for (i, j), (inside, *_rest) in ref.items():
        p = res.after.pair(i, j)
        covered = np.zeros_like(inside)
        for w in p.windows:
            covered |= (t >= w.start_s - 1e-6) & (t <= w.end_s + 1e-6)
        assert not (inside & ~covered).any()  # every sampled violation is in a listed window
    _assert_within_limits(res, 10.0, 3.0)
    # no pair that was clear before planning is in conflict after it
    before = {(p.i, p.j) for p in res.before.conflicts}
    assert {(p.i, p.j) for p in res.after.conflicts} <= before


def test_speed_limits_per_vehicle():
    a = track([(0, -100, 0, 0), (5, -100, 0, 10), (25, 100, 0, 10), (30, 100, 0, 0)], "a")
    b = track([(0, 0, -100, 0), (5, 0, -100, 10), (25, 0, 100, 10), (30, 0, 100, 0)], "b")
    # b may not change height at all beyond its own climb: it has to wait instead
    res = plan([a, b], max_speed_v_m_s=[3.0, 0.05])
    assert {m.kind for m in res.manoeuvres} == {"delay"} and res.conflict_free
    assert res.parameters["max_speed_v_m_s"] == [3.0, 0.05]
    assert {m.kind for m in plan([a, b], max_speed_v_m_s=3.0).manoeuvres} == {"detour"}
