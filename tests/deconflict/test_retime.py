"""Retiming: feasible tracks keep their timing, infeasible legs stretch, shape and holds stay."""

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gcs.core.profile import ARDUPILOT, PX4
from gcs.deconflict.retime import retime
from tests.tracks import track as _track

MISSIONS = Path(__file__).resolve().parents[2] / "missions" / "paper-crossing"


def _corner_tol(prof):
    """How far the flown path may leave the polyline: ArduCopter cuts a corner it passes
    inside WPNAV_RADIUS (the middle of the corner's overlap); PX4's model stays on it."""
    return prof.acceptance_radius_m if prof.autopilot == "ardupilot" else 1e-6


def _on_polyline(points, nodes, tol=1e-6):
    d = []
    for p in points:
        best = np.inf
        for a, b in itertools.pairwise(nodes):
            ab = b - a
            u = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-12), 0, 1)
            best = min(best, np.linalg.norm(a + u * ab - p))
        d.append(best)
    return max(d) <= tol


def _within_profile(tr, prof):
    v = tr.segment_velocity_m_s()
    return (np.hypot(v[:, 0], v[:, 1]).max() <= prof.speed_h_m_s + 1e-6
            and v[:, 2].max() <= prof.climb_m_s + 1e-6
            and (-v[:, 2]).max() <= prof.descent_m_s + 1e-6)


def test_a_flyable_track_keeps_its_timing():
    tr = _track([(0, 0, 0, 0), (10, 0, 0, 8), (60, 200, 0, 8), (80, 200, 0, 0)])
    r = retime(tr, PX4)
    assert r.stretch_s == pytest.approx(0, abs=0.05) and r.legs_retimed == 0
    f = r.flight  # the vertical legs are flown at the vertical limit, then the vehicle waits
    assert (f.depart_s[1], f.arrive_s[2], f.arrive_s[3]) == (pytest.approx(10, abs=0.05),
                                                             pytest.approx(60, abs=0.05),
                                                             pytest.approx(80, abs=0.05))
    assert f.arrive_s[1] < 10 and f.depart_s[2] > 60
    assert 4.0 < r.speed_m_s[1] < PX4.speed_h_m_s  # a bit above 200/50 m/s: it accelerates


def test_the_paper_plan_is_too_fast_and_stretches():
    from gcs.record import read_track
    from gcs.revise import revise

    tr = revise(read_track(MISSIONS / "uav1.csv")).track
    for prof in (PX4, ARDUPILOT):
        r = retime(tr, prof)
        assert r.stretch_s > 5.0 and r.legs_retimed > 0
        assert _within_profile(r.flown, prof)
        assert _on_polyline(r.flown.enu_m, r.nodes_enu_m, tol=_corner_tol(prof))
        np.testing.assert_allclose(r.flown.enu_m[[0, -1]], tr.enu_m[[0, -1]])


def test_holds_and_pad_waits_stay():
    tr = _track([(0, 0, 0, 0), (5, 0, 0, 0), (12, 0, 0, 10), (20, 40, 0, 10), (30, 40, 0, 10),
                 (40, 80, 0, 10), (50, 80, 0, 0)])
    r = retime(tr, PX4)
    assert r.hold_s[0] == pytest.approx(5.0)  # waits on the pad until t = 5 s
    assert r.hold_s[2] >= 10.0 - 1e-9  # the 10 s hover at (40, 0, 10)
    assert r.flown.start_s == 0.0 and r.flown.position_at(4.9)[2] == 0.0


@settings(max_examples=40, deadline=None)
# what hypothesis found: a 0.6 m hop between a climb and a descent, too short to slow down
# (PX4: its samples ran back in time); a reversal at the top of two vertical legs, whose
# rounding left a 4e-16 s "hold" on the second retime that made the vehicle stop there
# (ArduPilot: 1.3 s later); a vertical leg into a slow slanted one, whose hold came and went
# with the stop it made (ArduPilot: the fit did not settle, 0.13 s off on the second retime)
@example([(0.0, 0.0, 2.0, 1.0), (0.0, 0.625, 2.0, 1.0)], PX4)
@example([(0.0, 0.0, 2.0, 1.0), (0.0, 0.0, 4.0, 1.0), (0.0, 0.0, 2.0, 1.0)], ARDUPILOT)
@example([(0.0, 0.0, 2.0, 1.0), (0.0, 0.0, 23.0, 1.0), (0.0, 1.0, 20.0, 6.0)], ARDUPILOT)
@given(st.lists(st.tuples(st.floats(-80, 80), st.floats(-80, 80), st.floats(2, 40),
                          st.floats(0.3, 20)), min_size=1, max_size=6),
       st.sampled_from([PX4, ARDUPILOT]))
def test_any_track_retimes_within_the_profile_and_again_to_the_same(pts, prof):
    t, rows = 0.0, [(0.0, 0.0, 0.0, 0.0)]
    for x, y, z, dt in pts:
        t += dt
        rows.append((t, x, y, z))
    rows.append((t + 5, pts[-1][0], pts[-1][1], 0.0))
    tr = _track(rows)
    r = retime(tr, prof)
    assert _within_profile(r.flown, prof)
    assert r.stretch_s >= -0.05
    assert _on_polyline(r.flown.enu_m, r.nodes_enu_m, tol=_corner_tol(prof))
    again = retime(r.waypoints, prof)
    np.testing.assert_allclose(again.flight.arrive_s, r.flight.arrive_s, atol=0.1)


@pytest.mark.parametrize("prof", [PX4, ARDUPILOT, PX4.replace(headroom=0.5),
                                  ARDUPILOT.replace(headroom=0.7, headroom_accel=0.6)])
def test_planned_legs_stay_within_the_headroom_of_every_limit(prof):
    from gcs.record import read_track
    from gcs.revise import revise

    plan = prof.planning()
    tracks = [revise(read_track(MISSIONS / f"{n}.csv")).track for n in ("uav1", "uav2")]
    tracks.append(_track([(0, 0, 0, 0), (4, 0, 0, 30), (8, 300, 0, 30), (30, 300, 200, 5),
                          (31, 300, 200, 0)]))  # asks for far more than any limit
    seen_level = 0
    for tr in tracks:
        r = retime(tr, prof)
        assert r.limits == prof and r.profile == plan
        f = r.flown
        v = f.segment_velocity_m_s()
        vh, vz = np.hypot(v[:, 0], v[:, 1]), v[:, 2]
        assert vh.max() <= prof.headroom * prof.speed_h_m_s + 1e-6
        assert vz.max() <= prof.headroom * prof.climb_m_s + 1e-6
        assert (-vz).max() <= prof.headroom * prof.descent_m_s + 1e-6
        # the speed along the path changes no faster than the headroom of the acceleration
        # limit (horizontal legs; chords sample the jerk-limited motion, hence the slack)
        dt = np.diff(f.t_s)
        moving = dt > 1e-6
        speed, mid_t = np.linalg.norm(v, axis=1)[moving], (f.t_s[:-1] + dt / 2)[moving]
        level = (np.abs(vz) <= 0.02 * vh)[moving]
        both = level[:-1] & level[1:]
        accel = np.abs(np.diff(speed)) / np.diff(mid_t)
        limit = prof.headroom_accel * prof.accel_h_m_s2
        assert accel[both].max(initial=0.0) <= limit * 1.05 + 0.05
        seen_level += int(both.sum())
        # and the limits are really used: the far track is flown at the planned top speed
        assert r.flight.peak_m_s.max() >= 0.99 * min(plan.speed_h_m_s, plan.climb_m_s)
    assert seen_level > 20
