"""Batches give what one-by-one gives: retiming, flying, conflict checks and delay searches.

The planner retimes all of a vehicle's candidate manoeuvres at once (``retime_many`` over
``fly_many``), checks them with one query (``ShiftSearch.conflicts``) and runs the delay
sweeps of several starts in step (``ShiftSearch.first_delays``). Each must give, per item,
exactly what the single call gives.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.core.motion import fly, fly_many
from gcs.core.profile import ARDUPILOT, PX4
from gcs.deconflict.candidates import shift_airborne, slower
from gcs.deconflict.retime import retime, retime_each, retime_many

from .helpers import random_crossing_tracks, shift_search, track

_FLIGHT = ("arrive_s", "depart_s", "node_speed_m_s", "peak_m_s", "cruise_m_s", "leg_s", "t_s",
           "enu_m")


def _random_path(rng, m):
    p = np.cumsum(rng.normal(0, 15, (m, 3)), axis=0)
    p[0, 2] = 0.0
    if m > 2:
        p[1, :2] = p[0, :2]  # a takeoff climb
    hold = np.where(rng.random(m) < 0.3, rng.uniform(0, 4, m), 0.0)
    return p, rng.uniform(0.1, 14, m - 1), hold, float(rng.uniform(0, 50))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([PX4, ARDUPILOT]))
def test_fly_many_gives_each_path_what_fly_gives_it(seed, prof):
    rng = np.random.default_rng(seed)
    paths = [_random_path(rng, int(rng.integers(1, 9))) for _ in range(int(rng.integers(1, 7)))]
    for path, got in zip(paths, fly_many(paths, prof), strict=True):
        alone = fly(*path[:3], prof, start_s=path[3])
        for name in _FLIGHT:
            np.testing.assert_array_equal(getattr(got, name), getattr(alone, name), err_msg=name)
        assert got.t_s[0] == path[3] and np.all(np.diff(got.t_s) > 0)


def _tracks(rng):
    out = []
    for tr in random_crossing_tracks(rng, 4):
        wp = retime(tr, PX4).waypoints
        out += [tr, wp, slower(wp, 1.6)]
        up = shift_airborne(wp, 3.5, 2.5)
        if up is not None:
            out.append(up)
    # one that only stands on its pad, and one that lingers where it ends
    out.append(track([(0, 5, 5, 0), (10, 5.01, 5, 0)], "stand"))
    out.append(track([(0, 0, 0, 0), (4, 0, 0, 8), (14, 40, 0, 8), (30, 40, 0.02, 8)], "linger"))
    return out


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_retime_many_gives_each_track_what_retime_gives_it(seed):
    trs = _tracks(np.random.default_rng(seed))
    for prof in (PX4, ARDUPILOT):
        for tr, got in zip(trs, retime_many(trs, prof), strict=True):
            alone = retime(tr, prof)
            for a, b in ((got.flown, alone.flown), (got.waypoints, alone.waypoints)):
                np.testing.assert_array_equal(a.t_s, b.t_s)
                np.testing.assert_array_equal(a.enu_m, b.enu_m)
            np.testing.assert_array_equal(got.speed_m_s, alone.speed_m_s)
            np.testing.assert_array_equal(got.hold_s, alone.hold_s)
            assert (got.stretch_s, got.legs_retimed) == (alone.stretch_s, alone.legs_retimed)


@pytest.mark.parametrize("seed", range(6))
def test_batched_queries_answer_as_single_ones(seed):
    rng = np.random.default_rng(seed)
    fixed = [retime(tr, PX4).flown for tr in random_crossing_tracks(rng, 6)]
    srch = shift_search(fixed)
    cands = [r.flown for r in retime_many(_tracks(rng), PX4)]
    verdict = srch.conflicts(99, cands)
    single = [srch.clear(99, c).conflict for c in cands]
    assert verdict.tolist() == single and any(single)  # the scene really has conflicts
    limits = [float(x) for x in rng.choice([0.5, 3.0, 12.0, 40.0, 200.0], len(cands))]
    assert srch.first_delays(99, cands, limits) == [
        srch.first_delay(99, c, lim) for c, lim in zip(cands, limits, strict=True)]


def test_retime_each_takes_each_tracks_own_profile():
    trs = _tracks(np.random.default_rng(7))
    profs = [(PX4, ARDUPILOT)[k % 2] for k in range(len(trs))]
    for tr, prof, got in zip(trs, profs, retime_each(trs, profs), strict=True):
        alone = retime(tr, prof)
        assert got.limits is prof
        np.testing.assert_array_equal(got.flown.t_s, alone.flown.t_s)
        np.testing.assert_array_equal(got.flown.enu_m, alone.flown.enu_m)
