"""A track whose points are closer in time than the CSV's 0.1 ms still reads back."""

from __future__ import annotations

import numpy as np

from gcs.core.trackcsv import track_csv_text
from gcs.core.trajectory import GeodeticOrigin, Trajectory


def test_points_closer_than_the_written_resolution_are_not_repeated():
    t = np.array([0.0, 1.0, 1.00001, 1.00002, 2.0])
    enu = np.column_stack([t * 3.0, np.zeros(5), np.full(5, 10.0)])
    tr = Trajectory(t, enu, GeodeticOrigin(47.0, 8.0, 400.0), name="a")
    rows = track_csv_text(tr).splitlines()[1:]
    times = [float(r.split(",")[0]) for r in rows]
    assert times == [0.0, 1.0, 2.0]
    assert np.all(np.diff(times) > 0)
