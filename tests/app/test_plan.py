"""The planning workflow: what plan_files returns, names, warnings, and `gcs plan` around it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gcs.app.plan import plan_files
from gcs.autopilot import MAV_CMD
from gcs.cli import main
from gcs.core.limits import TAKEOFF_ALT_M
from tests.tracks import cruise, flight, write_csv


def _late_start(tmp_path):
    """A flight switched on in cruise (no takeoff in it) and one from the ground."""
    whole = flight([(0, 40, 20), (80, 40, 20)], "w", rate_hz=5)
    late = whole.replace(t_s=whole.t_s[60:] - whole.t_s[60], enu_m=whole.enu_m[60:])
    return [write_csv(tmp_path / "a", cruise("x", rate_hz=5), "19_32_14"),
            write_csv(tmp_path / "b", late, "19_32_14")]


def test_plan_files_returns_what_it_wrote_without_reading_it_back(tmp_path, monkeypatch):
    paths = _late_start(tmp_path)
    read_back = []
    real = Path.read_text

    def spy(self, *a, **kw):
        if self.name == "report.json":
            read_back.append(self)
        return real(self, *a, **kw)

    monkeypatch.setattr(Path, "read_text", spy)
    out = plan_files(paths, tmp_path / "plan")
    assert read_back == []
    monkeypatch.undo()
    rep = json.loads((tmp_path / "plan" / "report.json").read_text())
    assert out.written.report == tmp_path / "plan" / "report.json" == out.files[-1]
    assert sorted(p.name for p in out.files) == sorted(p.name for p in out.out_dir.iterdir())
    assert list(out.warnings) == rep["warnings"]
    assert out.written.verdict == rep["verdict"]
    assert [v["name"] for v in rep["vehicles"]] == ["a", "b"]  # stems repeat: parent folders
    [air] = [w for w in out.warnings if "in the air" in w]
    assert air.startswith("b: the recording starts in the air")
    assert rep["vehicles"][1]["input"]["airborne_ends"] == ["start"]


def test_a_flight_recorded_in_the_air_takes_off_to_its_first_point(tmp_path):
    # b was switched on in cruise 20 m up: its mission takes off to 20 m over a home on the
    # ground below, and never flies a waypoint at the "0 m" of a home in the air
    out = plan_files(_late_start(tmp_path), tmp_path / "plan")
    late = out.result.tracks[1]
    assert late.enu_m[0, 2] == pytest.approx(late.enu_m[-1, 2], abs=1.0)  # home = landing ground
    mission = json.loads((tmp_path / "plan" / "b.plan").read_text())["mission"]
    items = mission["items"]
    takeoff = next(it for it in items if it["command"] == MAV_CMD.NAV_TAKEOFF)
    assert takeoff["Altitude"] == pytest.approx(20.0, abs=1.0)
    waypoints = [it["Altitude"] for it in items if it["command"] == MAV_CMD.NAV_WAYPOINT]
    assert min(waypoints[:-1]) >= TAKEOFF_ALT_M  # the last: the recorded landing spot
    assert mission["plannedHomePosition"][2] == pytest.approx(488.0, abs=1.0)


def test_gcs_plan_takes_names_and_prints_the_warnings(tmp_path, capsys):
    a, b = _late_start(tmp_path)
    rc = main(["plan", f"east={a}", f"late={b}", "--out", str(tmp_path / "plan")])
    text = capsys.readouterr().out
    assert rc in (0, 1)
    assert "warning: late: the recording starts in the air" in text
    assert (tmp_path / "plan" / "east.plan").exists() and (tmp_path / "plan" / "late.plan").exists()


def test_a_one_sample_recording_exits_2_naming_the_file(tmp_path, capsys):
    one = tmp_path / "one.csv"
    one.write_text("t_s,lat_deg,lon_deg,alt_m\n0,47.0,8.0,488\n")
    ok = write_csv(tmp_path, cruise("ok"))
    assert main(["plan", str(ok), str(one), "--out", str(tmp_path / "plan")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gcs: error: ") and str(one) in err and "one position sample" in err
    assert not (tmp_path / "plan").exists()


def _bad_track(*_a, **_kw):
    """A fault of the kind retiming had: a trajectory gcs builds with time running back."""
    from gcs.core.trajectory import Trajectory
    from tests.tracks import ORIGIN
    return Trajectory([0.0, 1.0, 0.5], [[0, 0, 0], [1, 0, 0], [2, 0, 0]], ORIGIN, "east")


def _zero_division(*_a, **_kw):
    return 1 / 0


@pytest.mark.parametrize("target, fault, line", [
    ("plan_dense", _bad_track, "gcs: internal error in plan (east): time goes backwards at "
                               "point 2 (0.5 s after 1 s) -- please report this"),
    ("revise_track", _zero_division, "gcs: internal error in revise (east): ZeroDivisionError: "
                                     "division by zero -- please report this"),
    ("write_plan_dir", _zero_division, "gcs: internal error in export: ZeroDivisionError: "
                                       "division by zero -- please report this"),
])
def test_a_fault_inside_gcs_exits_3_naming_the_stage_not_2_as_bad_input(
        tmp_path, capsys, monkeypatch, target, fault, line):
    flights = [write_csv(tmp_path, cruise("east")),
               write_csv(tmp_path, cruise("north", heading="north", pad_enu_m=(30, -30, 0)))]
    monkeypatch.setattr(f"gcs.app.plan.{target}", fault)
    assert main(["plan", *map(str, flights), "--out", str(tmp_path / "plan"), "--quiet"]) == 3
    assert capsys.readouterr().err.strip() == line
    # bad input, with the same fault in place, still exits 2 with the file named
    junk = tmp_path / "junk.csv"
    junk.write_text("not a track\n")
    assert main(["plan", str(flights[0]), str(junk), "--out", str(tmp_path / "plan")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gcs: error: ") and str(junk) in err


def test_gcs_plan_timings_name_every_stage_and_quiet_prints_no_progress(tmp_path, capsys,
                                                                        monkeypatch):
    from gcs.app import progress
    monkeypatch.setattr(progress, "PLAIN_EVERY_S", 0.0)  # a line per vehicle when not quiet
    a, b = _late_start(tmp_path)
    assert main(["plan", str(a), str(b), "--out", str(tmp_path / "p1"), "--timings",
                 "--quiet"]) in (0, 1)
    err = capsys.readouterr().err
    stages = [ln.split()[1] for ln in err.splitlines()]
    assert stages == ["read", "revise", "retime", "plan", "verify", "export", "report"]
    assert main(["plan", str(a), str(b), "--out", str(tmp_path / "p2")]) in (0, 1)
    err = capsys.readouterr().err
    assert "revise 1/2 vehicles" in err and "timing:" not in err
