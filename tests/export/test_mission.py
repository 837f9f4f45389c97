"""Mission encoding and the plan folder, checked with MAVSDK's and pymavlink's own loaders."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp

from gcs.autopilot import MAV_CMD
from gcs.core.limits import Margins, Separation
from gcs.deconflict import plan
from gcs.errors import ExportError, InputError
from gcs.export import load_plan_dir, mission_items, write_plan_dir

from ..deconflict.helpers import track

#: The paper planner keeps no margins of its own: the bound `gcs fly` holds its vehicles to.
MARGINS = Margins(2.0, 1.0)
FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3",
          "param4", "x", "y", "z")


def _flight(name="v", dx=0.0):
    # take off, fly, hover 6 s, fly on, land; a wait of 4 s before leaving
    return track([(0, dx, 0, 0), (4, dx, 0, 0.05), (6, dx, 0, 8), (16, dx + 100, 0, 8),
                  (22, dx + 100, 0, 8), (30, dx + 100, 60, 12), (34, dx + 100, 60, 0)], name)


def _same(a, b, *, z_tol=1e-3):
    """Items equal field by field (NaN == NaN; float32 on MAVSDK's side)."""
    for f in FIELDS:
        va, vb = getattr(a, f), getattr(b, f)
        if isinstance(va, float) or isinstance(vb, float):
            if math.isnan(va) or math.isnan(vb):
                assert math.isnan(va) and math.isnan(vb), f
            else:
                assert vb == pytest.approx(va, rel=1e-6, abs=z_tol), f
        else:
            assert va == vb, f


def _check_against_track(mission, tr):
    """Waypoints sit on the track's points; speeds and holds reproduce its timing."""
    lat, lon, alt = tr.geodetic()
    rel = alt - alt[0]
    items = mission.items
    assert items[mission.takeoff_seq].command == MAV_CMD.NAV_TAKEOFF
    assert mission.start_seq == mission.takeoff_seq + 1
    wps = [it for it in items if it.command == MAV_CMD.NAV_WAYPOINT and it.frame == 3]
    assert len(wps) == len(mission.waypoint_points)
    for it, k in zip(wps, mission.waypoint_points, strict=True):
        assert it.x == round(lat[k] * 1e7) and it.y == round(lon[k] * 1e7)
        if k > 0:
            assert it.z == pytest.approx(rel[k], abs=1e-6)
    # fly it: every moving leg from where the vehicle is (first: over point 0 at takeoff
    # altitude) at its DO_CHANGE_SPEED speed, then the hold: on time at every waypoint
    here = tr.enu_m[0] + [0, 0, items[mission.takeoff_seq].z]
    t, speed = tr.start_s, None
    for it in items[mission.start_seq:]:
        if it.command == MAV_CMD.DO_CHANGE_SPEED:
            assert (it.param1, it.param3) == (1.0, -1.0)
            speed = it.param2
        elif it.command == MAV_CMD.NAV_WAYPOINT:
            k = mission.waypoint_points[wps.index(it)]
            if k > 0:
                t += np.linalg.norm(tr.enu_m[k] - here) / speed
                assert t == pytest.approx(tr.t_s[k], abs=1e-6)
                here = tr.enu_m[k]
            t += it.param1
    assert t == pytest.approx(tr.end_s, abs=1e-6)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot", "PX4", "ARDUPILOT"])
def test_mission_layout_and_timing(autopilot):
    tr = _flight()
    m = mission_items(tr, autopilot=autopilot, takeoff_alt_m=5.0)
    ap = autopilot.lower() == "ardupilot"
    assert m.takeoff_seq == (1 if ap else 0)
    if ap:  # home placeholder, AMSL, global frame
        assert (m.items[0].frame, m.items[0].command) == (0, MAV_CMD.NAV_WAYPOINT)
        assert m.items[0].z == pytest.approx(tr.geodetic()[2][0])
    to = m.items[m.takeoff_seq]
    assert to.z == pytest.approx(8.0)  # max(5, first airborne point's altitude)
    assert [it.seq for it in m.items] == list(range(len(m.items)))
    assert [it.current for it in m.items] == [1] + [0] * (len(m.items) - 1)
    assert m.items[-1].command == MAV_CMD.NAV_LAND
    _check_against_track(m, tr)
    # the 4 s on the pad plus the 2 s climb (the takeoff flies it) and the 6 s hover are holds
    holds = [it.param1 for it in m.items if it.command == MAV_CMD.NAV_WAYPOINT and it.param1 > 0]
    assert holds == [pytest.approx(6.0), pytest.approx(6.0)]
    rtl = mission_items(tr, autopilot=autopilot, end="rtl")
    assert rtl.items[-1].command == MAV_CMD.NAV_RETURN_TO_LAUNCH


def test_recorded_climb_to_takeoff_altitude_becomes_a_wait():
    # climbs straight up to 10 m in 4 s, then flies: the takeoff already brings it to 10 m, so
    # the mission waits 4 s over the pad and leaves at t = 4 s as recorded
    tr = track([(0, 0, 0, 0), (4, 0, 0, 10), (14, 80, 0, 10), (18, 80, 0, 0)], "climb")
    m = mission_items(tr, takeoff_alt_m=5.0)
    assert m.items[m.takeoff_seq].z == pytest.approx(10)
    first = m.items[m.start_seq]
    assert (first.command, first.param1) == (MAV_CMD.NAV_WAYPOINT, pytest.approx(4.0))
    assert m.waypoint_points[0] == 0
    _check_against_track(m, tr)
    # a climb recorded in steps: the takeoff (5 m) covers the 3 m point, the mission climbs on
    # to 10 m on time
    tr = track([(0, 0, 0, 0), (2, 0, 0, 3), (4, 0.2, 0, 10), (14, 80, 0, 10), (18, 80, 0, 0)],
               "steps")
    m = mission_items(tr, takeoff_alt_m=5.0)
    assert m.items[m.takeoff_seq].z == pytest.approx(5)
    assert m.waypoint_points[:2] == (0, 2)
    assert m.items[m.start_seq].param1 == pytest.approx(2.0)
    _check_against_track(m, tr)


def test_speed_limits_clamp_and_warn():
    tr = track([(0, 0, 0, 0), (3, 0, 0, 10), (8, 100, 0, 10), (11, 100, 0, 0)], "fast")
    m = mission_items(tr, max_speed_h_m_s=12.0, max_speed_v_m_s=3.0)
    speeds = [it.param2 for it in m.items if it.command == MAV_CMD.DO_CHANGE_SPEED]
    assert speeds[0] == pytest.approx(12.0)  # 20 m/s asked, 12 possible
    assert len(m.warnings) == 2 and "20.0 m/s horizontally" in m.warnings[0]
    assert "3.3 m/s vertically" in m.warnings[1]
    with pytest.raises(ExportError, match="autopilot"):
        mission_items(tr, autopilot="inav")


@pytest.fixture()
def plan_dir(tmp_path):
    a = _flight("alpha")
    b = track([(0, 50, -60, 0), (2, 50, -60, 8), (20, 50, 60, 8), (23, 50, 60, 0)], "bravo")
    res = plan([a, b])
    assert res.manoeuvres  # the plan changed something: inserted points or a delay
    write_plan_dir(tmp_path / "out", res, margins=MARGINS, timing_tolerance_s=1.0,
                   inputs=[{"path": "a.csv"}, {"path": "b.csv"}], parameters={"tolerance_m": 1.0})
    return tmp_path / "out", res


def test_exported_files_load_in_mavsdk_and_pymavlink(plan_dir, mavsdk_importer, monkeypatch):
    # mavwp builds its messages for MAVLink 2 when MAVLINK20 is set *now*, from the dialect
    # mavutil loaded when it was imported: keep the two in step whatever set the variable since.
    from pymavlink import mavutil

    if mavutil.mavlink.WIRE_PROTOCOL_VERSION == "2.0":
        monkeypatch.setenv("MAVLINK20", "1")
    else:
        monkeypatch.delenv("MAVLINK20", raising=False)
    out, res = plan_dir
    for tr in res.tracks:
        px4 = mission_items(tr, autopilot="px4")
        apm = mission_items(tr, autopilot="ardupilot")
        _check_against_track(px4, tr)
        _check_against_track(apm, tr)
        got = mavsdk_importer.qgc((out / f"{tr.name}.plan").read_text())
        assert len(got) == len(px4.items)
        for a, b in zip(px4.items, got, strict=True):
            _same(a, b)
        got = mavsdk_importer.mission_planner((out / f"{tr.name}.waypoints").read_text())
        assert len(got) == len(apm.items)
        for a, b in zip(apm.items, got, strict=True):
            _same(a, b, z_tol=2e-3)
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(out / f"{tr.name}.waypoints")) == len(apm.items)
        for k, a in enumerate(apm.items):
            w = loader.wp(k)
            assert (w.seq, w.frame, w.command, w.current, w.autocontinue) == (
                a.seq, a.frame, a.command, a.current, a.autocontinue)
            assert w.x == pytest.approx(a.x / 1e7, abs=1e-9)
            assert w.y == pytest.approx(a.y / 1e7, abs=1e-9)
            assert w.z == pytest.approx(a.z, abs=1e-3)
            assert w.param1 == pytest.approx(a.param1, rel=1e-7)
            assert w.param2 == pytest.approx(a.param2, rel=1e-7)
        doc = json.loads((out / f"{tr.name}.plan").read_text())
        assert (doc["fileType"], doc["version"], doc["mission"]["version"]) == ("Plan", 1, 2)
        lat, lon, alt = tr.geodetic()
        assert doc["mission"]["plannedHomePosition"] == [
            pytest.approx(lat[0], abs=1e-9), pytest.approx(lon[0], abs=1e-9),
            pytest.approx(alt[0], abs=1e-3)]


def test_plan_folder_round_trip(plan_dir):
    out, res = plan_dir
    bundle = load_plan_dir(out)
    assert [pv.name for pv in bundle.vehicles] == ["alpha", "bravo"]
    assert [pv.priority for pv in bundle.vehicles] == [0, 1]
    assert bundle.separation == Separation(5.0, 2.0)
    assert (bundle.margins, bundle.timing_tolerance_s) == (MARGINS, 1.0)
    assert len({pv.track.origin for pv in bundle.vehicles}) == 1
    for pv, tr in zip(bundle.vehicles, res.tracks, strict=True):
        np.testing.assert_allclose(pv.track.t_s, tr.t_s, atol=1e-4)
        np.testing.assert_allclose(pv.track.enu_m, tr.enu_m, atol=2e-3)
    rep = json.loads((out / "report.json").read_text())
    assert rep["verdict"] == "conflict-free" and rep["conflict_free"] is True
    assert rep["conflicts_before"] and not rep["conflicts_after"]
    assert len(rep["separations_after"]) == 1
    changed = [v for v in rep["vehicles"] if v["changes"]["detours"] or
               v["changes"]["time_shifts"]]
    assert [v["name"] for v in changed] == ["bravo"]
    png = (out / "report.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_plan_folder_errors_name_the_file(plan_dir):
    out, _ = plan_dir
    csv = out / "bravo.trajectory.csv"
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join([*lines[:3], "1.0,abc,8.5,400", *lines[4:]]) + "\n")
    with pytest.raises(InputError, match=r"bravo\.trajectory\.csv: line 4"):
        load_plan_dir(out)
    csv.unlink()
    with pytest.raises(InputError, match=r"bravo\.trajectory\.csv.*missing"):
        load_plan_dir(out)
    (out / "report.json").write_text("{not json")
    with pytest.raises(InputError, match=r"report\.json"):
        load_plan_dir(out)
    (out / "report.json").unlink()
    with pytest.raises(InputError, match=r"report\.json is missing"):
        load_plan_dir(out)
    with pytest.raises(InputError, match="does not exist"):
        load_plan_dir(Path(out) / "nope")


@pytest.mark.parametrize("seed", [3, 215, 240])
def test_emitted_folder_verdict_holds_for_the_files(tmp_path, seed):
    """What report.json says remains is what the written trajectories really have."""
    from gcs.deconflict import detect

    from ..deconflict.helpers import random_crossing_tracks

    rng = np.random.default_rng(seed)
    tracks = random_crossing_tracks(rng, 8, span_m=float(rng.uniform(40, 160)))
    res = plan(tracks)
    write_plan_dir(tmp_path, res, margins=MARGINS, timing_tolerance_s=1.0)
    rep = json.loads((tmp_path / "report.json").read_text())
    bundle = load_plan_dir(tmp_path)
    det = detect([pv.track for pv in bundle.vehicles])
    names = [pv.name for pv in bundle.vehicles]
    got = [([names[p.i], names[p.j]], [(w.start_s, w.end_s) for w in p.windows])
           for p in det.conflicts]
    want = [(c["vehicles"], [(w["start_s"], w["end_s"]) for w in c["conflict_windows"]])
            for c in rep["conflicts_after"]]
    assert [g[0] for g in got] == [w[0] for w in want]
    for (_, gw), (_, ww) in zip(got, want, strict=True):
        assert len(gw) == len(ww)
        for a, b in zip(gw, ww, strict=True):
            assert a == (pytest.approx(b[0], abs=0.01), pytest.approx(b[1], abs=0.01))
    assert rep["conflict_free"] == det.conflict_free == res.conflict_free


def test_ardupilot_holds_are_whole_seconds_and_the_next_leg_keeps_the_clock():
    # hover 2.6 s at the first point, then 40 m in 8 s: ArduPilot keeps whole-second delays
    tr = track([(0, 0, 0, 0), (2, 0, 0, 8), (12, 0, 40, 8), (14.6, 0, 40, 8), (22.6, 40, 40, 8),
                (30, 40, 40, 0)])
    px4 = mission_items(tr, autopilot="px4")
    apm = mission_items(tr, autopilot="ardupilot")
    wp = [it for it in apm.items[1:] if it.command == MAV_CMD.NAV_WAYPOINT]
    assert all(it.param1 == int(it.param1) for it in wp)
    hold_px4 = [it.param1 for it in px4.items if it.command == MAV_CMD.NAV_WAYPOINT]
    hold_apm = [it.param1 for it in wp]
    assert hold_px4[1] == pytest.approx(2.6) and hold_apm[1] == 3.0
    speeds = [it.param2 for it in apm.items if it.command == MAV_CMD.DO_CHANGE_SPEED]
    # the 0.4 s the hold gained comes off the next leg: 40 m in 7.6 s
    assert speeds[1] == pytest.approx(40.0 / 7.6)
