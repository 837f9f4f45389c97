"""The report picture's separation panel: the near-pair search gives the all-pairs figures."""

from __future__ import annotations

import numpy as np

from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.export.report import closest_coaltitude_separation

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


def _fleet(n: int, rng: np.random.Generator) -> list[Trajectory]:
    out = []
    for k in range(n):
        t = np.array([0.0, 5.0, 40.0, 45.0])
        a, b = rng.uniform(0, 150, 2), rng.uniform(0, 150, 2)
        z = rng.uniform(8, 14)
        enu = np.array([(*a, 0), (*a, z), (*b, z), (*b, 0)], float)
        out.append(Trajectory(t, enu, ORIGIN, f"v{k}"))
    return out


def test_only_near_pairs_give_the_all_pairs_minimum_up_to_the_distance():
    tracks = _fleet(12, np.random.default_rng(3))
    ts = np.linspace(0, 45, 900)
    every = closest_coaltitude_separation(tracks, ts, 2.0)
    near = closest_coaltitude_separation(tracks, ts, 2.0, within_m=10.0)
    close = np.nan_to_num(every, nan=np.inf) <= 10.0
    assert close.any() and (~close).any()
    np.testing.assert_array_equal(near[close], every[close])
    assert np.isnan(near[~close]).all()
