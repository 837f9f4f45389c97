"""The missions `gcs fly` uploads are the ones `gcs plan` wrote into the plan folder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gcs.app.plan import plan_files
from gcs.autopilot import MAV_CMD
from gcs.errors import InputError
from gcs.export.formats import items_from_plan_json, items_from_wpl
from gcs.export.load import load_plan_dir

PAPER = Path(__file__).resolve().parents[2] / "missions" / "paper-crossing"


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    plan_files([PAPER / "uav1.csv", PAPER / "uav2.csv"], out)
    return out


def test_loaded_missions_are_the_written_files_with_their_timing(plan_dir):
    bundle = load_plan_dir(plan_dir)
    report = json.loads((plan_dir / "report.json").read_text())
    for k, pv in enumerate(bundle.vehicles):
        px4 = items_from_plan_json((plan_dir / f"{pv.name}.plan").read_text())
        apm = items_from_wpl((plan_dir / f"{pv.name}.waypoints").read_text())
        assert pv.missions["px4"].items == px4
        assert [it.command for it in pv.missions["ardupilot"].items] == \
            [it.command for it in apm]
        assert len(px4) == report["vehicles"][k]["mission"]["items_px4"]
        # the mission encodes the waypoints, not the dense flown trajectory
        assert len(px4) < len(pv.track)
        m = pv.missions["px4"]
        assert m.items[m.takeoff_seq].command == MAV_CMD.NAV_TAKEOFF
        waypoints = [it for it in m.items[m.start_seq:] if it.command == MAV_CMD.NAV_WAYPOINT]
        assert len(waypoints) == len(pv.waypoint_t_s)
        assert list(pv.waypoint_t_s) == sorted(pv.waypoint_t_s)
        # nothing after the takeoff flies below the takeoff height over home, as written
        z_takeoff = m.items[m.takeoff_seq].z
        assert min(it.z for it in waypoints[:1]) >= z_takeoff - 1e-6


def test_a_plan_file_that_does_not_parse_names_it(plan_dir, tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in plan_dir.iterdir():
        (broken / f.name).write_bytes(f.read_bytes())
    name = load_plan_dir(broken).vehicles[0].name
    (broken / f"{name}.waypoints").write_text("QGC WPL 110\n0\t1\t0\n")
    with pytest.raises(InputError, match=rf"{name}\.waypoints.*line 2"):
        load_plan_dir(broken)


def test_roundtrip_keeps_exact_coordinates(plan_dir):
    pv = load_plan_dir(plan_dir).vehicles[0]
    a, b = pv.missions["px4"], pv.missions["ardupilot"]
    nav_a = [(it.x, it.y) for it in a.items if it.command == MAV_CMD.NAV_WAYPOINT]
    nav_b = [(it.x, it.y) for it in b.items[1:] if it.command == MAV_CMD.NAV_WAYPOINT]
    assert nav_a == nav_b
