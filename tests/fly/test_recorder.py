"""`gcs record` machinery on a simulated vehicle: CSV from arming to landing, rows as flown."""

import csv

import numpy as np
import pytest

from gcs.core.trajectory import GeodeticOrigin, geodetic_to_enu
from gcs.fly.pilot import PilotStyle, fly_route
from gcs.fly.recorder import Recording


def _read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t_s", "lat_deg", "lon_deg", "alt_m"]
    return np.array(rows[1:], dtype=float)


def test_record_scripted_pilot_flight(tmp_path):
    # In-process vehicle in virtual time: the CSV side of the recorder. The tlog side needs
    # real MAVLink datagrams: test_pilot_cli.py records one through `gcs pilot --record`.
    from gcs.core.clock import run_virtual
    from gcs.fly.fleet import LinkFleet
    from tests.fly.inprocess import SimLink

    route = np.array([(0.0, 0.0, 4.0), (12.0, 0.0, 4.0), (12.0, 10.0, 6.0)])
    rec = Recording(tmp_path, tlog=False)
    home = (47.3977, 8.5456, 488.0)

    async def main():
        link = SimLink("alpha", "px4", home, seed=3)
        async with LinkFleet([link]) as fleet:
            rec.attach(fleet)
            await fly_route(link, route, sleep=fleet.sleep, rng=np.random.default_rng(1),
                            style=PilotStyle(speed_m_s=3.0), rate_hz=10.0, timeout_s=60)
            return await rec.run(fleet, timeout_s=20)

    paths = run_virtual(main)
    assert paths == [tmp_path / "alpha.csv"]
    a = _read_csv(tmp_path / "alpha.csv")
    t = a[:, 0]
    assert t[0] == pytest.approx(0.0, abs=0.5)  # t from arming
    assert np.all(np.diff(t) > 0)
    # telemetry rate (10 Hz), in vehicle seconds
    assert 5.0 < len(t) / (t[-1] - t[0]) < 15.0
    enu = geodetic_to_enu(a[:, 1], a[:, 2], a[:, 3], GeodeticOrigin(*home))
    # it flew the route: reached each waypoint's neighbourhood, and climbed to ~6 m
    for wp in route[1:]:
        assert np.min(np.linalg.norm(enu[:, :2] - wp[:2], axis=1)) < 2.5
    assert enu[:, 2].max() > 5.0
    # stopped when landed and disarmed: last rows near the ground
    assert enu[-1, 2] < 1.0
