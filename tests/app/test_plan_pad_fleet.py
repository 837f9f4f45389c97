"""`gcs plan` end to end on a dense, noisy pad fleet: the recordings that crashed retiming."""

from __future__ import annotations

import numpy as np

from gcs.app.plan import plan_files
from gcs.deconflict.retime import retime
from tests.tracks import pad_fleet, write_csv


def test_a_noisy_25_vehicle_pad_fleet_plans_and_retimes_again_to_the_same(tmp_path):
    # seed 0 ended in "d12: time goes backwards at point 44 (27.3858 s after 27.7267 s)":
    # a short hop near a pad, timed without a slow-down and sampled with one
    tracks = pad_fleet(25, np.random.default_rng(0))
    paths = [write_csv(tmp_path / "in", tr) for tr in tracks]
    out = plan_files(paths, tmp_path / "plan")
    assert out.conflict_free
    assert {p.name for p in out.files} >= {f"{tr.name}.plan" for tr in tracks}
    for r in out.result.retimed:
        assert np.all(np.diff(r.flown.t_s) > 0) and np.all(np.diff(r.waypoints.t_s) > 0)
        again = retime(r.waypoints, r.limits)
        np.testing.assert_allclose(again.flight.arrive_s, r.flight.arrive_s, atol=0.1)
