"""Which ends of a recording are in the air."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.core.airborne import airborne_ends, with_ground_ends
from gcs.core.limits import TAKEOFF_ALT_M
from gcs.record.synthetic import noisy_recording
from tests.tracks import flight


def _cut(tr, first, last=None):
    sl = slice(first, last)
    return tr.replace(t_s=tr.t_s[sl], enu_m=tr.enu_m[sl])


WHOLE = flight([(0, 0, 15), (60, 0, 15), (60, 40, 15)], "w", rate_hz=10)


def test_ground_to_ground_has_no_airborne_end_despite_gps_noise_and_spikes():
    assert airborne_ends(WHOLE) == ()
    for seed in range(40):
        assert airborne_ends(noisy_recording(WHOLE, rng=np.random.default_rng(seed))) == ()


@pytest.mark.parametrize(("first", "last", "ends"), [
    (100, None, ("start",)),       # switched on in cruise
    (0, -100, ("end",)),           # cut before landing
    (100, -100, ("start", "end")),  # a middle piece: never touches the ground
])
def test_ends_in_the_air_are_found(first, last, ends):
    found = airborne_ends(_cut(WHOLE, first, last))
    assert tuple(e.end for e in found) == ends
    assert all(e.speed_m_s == pytest.approx(5.0, abs=0.2) for e in found)
    for seed in range(10):
        noisy = noisy_recording(_cut(WHOLE, first, last), rng=np.random.default_rng(seed))
        assert tuple(e.end for e in airborne_ends(noisy)) == ends


def test_a_hover_high_above_the_lowest_point_is_in_the_air_though_still():
    # climbs, then the log ends while hovering 15 m up
    climb = flight([(0, 0, 15)], "h", rate_hz=10)
    k = int(np.argmax(climb.enu_m[:, 2]))
    hover_t = climb.t_s[k] + np.arange(1, 40) * 0.1
    tr = climb.replace(t_s=np.concatenate([climb.t_s[:k + 1], hover_t]),
                       enu_m=np.vstack([climb.enu_m[:k + 1],
                                        np.repeat(climb.enu_m[k:k + 1], len(hover_t), 0)]))
    [end] = airborne_ends(tr)
    assert end.end == "end" and end.speed_m_s < 0.1
    assert end.height_m == pytest.approx(15.0, abs=0.5) and end.height_m >= 0.9 * TAKEOFF_ALT_M
    assert "h: the recording ends in the air" in end.describe("h")


def test_a_revised_track_with_few_points_is_judged_the_same():
    from gcs.revise import revise

    cut = _cut(WHOLE, 100, -100)  # never touches the ground
    sparse = revise(cut).track
    assert len(sparse) < 10
    assert tuple(e.end for e in airborne_ends(sparse)) == ("start", "end")
    assert airborne_ends(revise(WHOLE).track) == ()


def test_with_ground_ends_adds_a_vertical_takeoff_and_landing():
    piece = _cut(WHOLE, 100, -100)
    ends = airborne_ends(piece)
    full = with_ground_ends(piece, ends, climb_m_s=3.0, descent_m_s=1.5)
    assert len(full) == len(piece) + 2
    # never near the ground: the ground is taken the takeoff height below each end
    ground = piece.enu_m[[0, -1], 2] - TAKEOFF_ALT_M
    assert np.allclose(full.enu_m[0], [*piece.enu_m[0, :2], ground[0]])
    assert np.allclose(full.enu_m[-1], [*piece.enu_m[-1, :2], ground[1]])
    assert piece.start_s - full.start_s == pytest.approx(TAKEOFF_ALT_M / 3.0)
    assert full.end_s - piece.end_s == pytest.approx(TAKEOFF_ALT_M / 1.5)
    assert [e.end for e in airborne_ends(full)] == []
    landed = with_ground_ends(_cut(WHOLE, 100), airborne_ends(_cut(WHOLE, 100)))
    assert landed.enu_m[0, 2] == pytest.approx(0.0, abs=0.5)  # the landing shows the ground
    assert with_ground_ends(WHOLE, ()) is WHOLE


def test_the_ground_is_at_least_the_takeoff_height_below_an_airborne_end():
    level = flight([(0, 0, 30), (90, 0, 30)], "l", rate_hz=10)
    cruise_only = _cut(level, 150, -150)  # level flight, never near the ground
    [start, end] = airborne_ends(cruise_only)
    assert end.end == "end" and end.above_ground_m == pytest.approx(TAKEOFF_ALT_M)
    assert start.above_ground_m == pytest.approx(TAKEOFF_ALT_M)
    assert start.ground_up_m == pytest.approx(cruise_only.enu_m[0, 2] - TAKEOFF_ALT_M)
    assert "takeoff from the ground taken 5.0 m below" in start.describe("l")


def test_a_fast_diagonal_takeoff_and_landing_are_on_the_ground():
    from tests.tracks import track

    diagonal = track([(0, 0, 0, 0), (3, 50, 0, 10), (13, 150, 0, 10), (16, 150, 0, 0)])
    assert airborne_ends(diagonal) == ()
