"""`gcs record` machinery on simulated vehicles: CSV per vehicle from arming to landing, tlog."""

import csv
import os

import numpy as np
import pytest

from gcs.core.trajectory import GeodeticOrigin, geodetic_to_enu
from gcs.fly.fleet import Fleet
from gcs.record.live import Recording
from gcs.record.pilot import PilotStyle, fly_route
from gcs.sim.ports import free_udp_base

SPEEDUP = 5.0


def _read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t_s", "lat_deg", "lon_deg", "alt_m"]
    return np.array(rows[1:], dtype=float)


async def test_record_scripted_pilot_flight(tmp_path):
    from gcs.sim import SimFleet

    route = np.array([(0.0, 0.0, 4.0), (12.0, 0.0, 4.0), (12.0, 10.0, 6.0)])
    rec = Recording(tmp_path)
    async with SimFleet(1, base_port=free_udp_base(1), speedup=SPEEDUP, seed=3) as sim:
        async with Fleet(sim.endpoints, names=["alpha"], time_scale=SPEEDUP,
                         raw_sink=rec.raw_sink) as fleet:
            rec.attach(fleet)
            link = fleet.links[0]
            home = (link.state.lat_deg, link.state.lon_deg, link.state.alt_amsl_m)
            await fly_route(link, route, sleep=fleet.sleep, rng=np.random.default_rng(1),
                            style=PilotStyle(speed_m_s=3.0), rate_hz=10.0, timeout_s=60)
            paths = await rec.run(fleet, timeout_s=20)
    assert paths == [tmp_path / "alpha.csv"]
    a = _read_csv(tmp_path / "alpha.csv")
    t = a[:, 0]
    assert t[0] == pytest.approx(0.0, abs=0.5)  # t from arming
    assert np.all(np.diff(t) > 0)
    # telemetry rate (simulator default 10 Hz), in vehicle seconds
    assert 5.0 < len(t) / (t[-1] - t[0]) < 15.0
    enu = geodetic_to_enu(a[:, 1], a[:, 2], a[:, 3], GeodeticOrigin(*home))
    # it flew the route: reached each waypoint's neighbourhood, and climbed to ~6 m
    for wp in route[1:]:
        assert np.min(np.linalg.norm(enu[:, :2] - wp[:2], axis=1)) < 2.5
    assert enu[:, 2].max() > 5.0
    # stopped when landed and disarmed: last rows near the ground
    assert enu[-1, 2] < 1.0
    # tlog: 8-byte big-endian microseconds + MAVLink 2 messages of system 1
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    mlog = mavutil.mavlink_connection(str(tmp_path / "alpha.tlog"))
    types = set()
    stamps = []
    while True:
        m = mlog.recv_match()
        if m is None:
            break
        assert m.get_srcSystem() == 1
        types.add(m.get_type())
        stamps.append(m._timestamp)
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT"} <= types
    assert len(stamps) > 50 and np.all(np.diff(stamps) >= 0)
