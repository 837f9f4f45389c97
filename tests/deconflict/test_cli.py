"""``gcs plan`` end to end: exit codes, files written, conflicts printed."""

import json
from pathlib import Path

import numpy as np

from gcs.cli import main
from gcs.core.trackcsv import write_track_csv
from tests.tracks import track

MISSIONS = Path(__file__).resolve().parents[2] / "missions" / "paper-crossing"


def test_paper_example_plans_conflict_free(tmp_path, capsys):
    out = tmp_path / "plan"
    rc = main(["plan", str(MISSIONS / "uav1.csv"), str(MISSIONS / "uav2.csv"), "--out",
               str(out), "--priority", "uav2,uav1", "--max-speed-h-m-s", "12",
               "--planner", "paper"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "conflict-free" in text and "uav1 gives way to uav2" in text
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([f"{v}.{ext}" for v in ("uav1", "uav2")
                            for ext in ("trajectory.csv", "plan", "waypoints")]
                           + ["report.json", "report.png"])
    rep = json.loads((out / "report.json").read_text())
    assert [v["name"] for v in rep["vehicles"]] == ["uav1", "uav2"]
    assert [v["priority"] for v in rep["vehicles"]] == [1, 0]
    assert rep["parameters"]["separation_h_m"] == 5.0 and rep["parameters"]["revise"] is True
    assert rep["vehicles"][0]["input"]["points_in"] > rep["vehicles"][0]["input"]["points_revised"]
    assert len(rep["conflicts_before"][0]["conflict_windows"]) == 2
    assert rep["verdict"] == "conflict-free"


def test_remaining_conflicts_exit_1_and_are_printed(tmp_path, capsys):
    # pads 3 m apart: a ground conflict no planning can remove
    a = track([(0, 0, 0, 0), (3, 0, 0, 10), (13, 100, 0, 10), (16, 100, 0, 0)], "pad_a")
    b = track([(0, 3, 0, 0), (3, 3, 50, 10), (13, 3, 150, 10), (16, 3, 150, 0)], "pad_b")
    paths = [write_track_csv(tmp_path / f"{t.name}.csv", t) for t in (a, b)]
    out = tmp_path / "plan"
    rc = main(["plan", *map(str, paths), "--out", str(out), "--no-revise"])
    err = capsys.readouterr().err
    assert rc == 2 and "pad_a and pad_b: pads 3.0 m apart" in err and "\n" not in err.strip()
    # it names the flag that plans the rest, and that flag is the one used below
    assert "(--plan-anyway plans the rest)" in err
    rc = main(["plan", *map(str, paths), "--out", str(out), "--no-revise", "--plan-anyway"])
    text = capsys.readouterr().out
    assert rc == 1
    assert "pad_a / pad_b: t = 0.00" in text and "closest 3.00 m" in text
    rep = json.loads((out / "report.json").read_text())
    assert rep["verdict"] == "conflicts remain" and rep["conflicts_after"]
    assert (out / "pad_a.plan").exists() and (out / "report.png").exists()


def test_bad_input_exits_2(tmp_path, capsys):
    bad = tmp_path / "broken.csv"
    bad.write_text("t_s,lat_deg,lon_deg,alt_m\n0,47.0,8.0,400\n1,not-a-number,8.0,400\n")
    rc = main(["plan", str(bad), "--out", str(tmp_path / "o")])
    assert rc == 2 and "broken.csv" in capsys.readouterr().err
    rc = main(["plan", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "o")])
    assert rc == 2 and "missing.csv" in capsys.readouterr().err
    ok = write_track_csv(tmp_path / "x.csv", track(np.array([(0, 0, 0, 0), (5, 10, 0, 5)]), "x"))
    rc = main(["plan", str(ok), "--out", str(tmp_path / "o"), "--priority", "nobody"])
    assert rc == 2 and "nobody" in capsys.readouterr().err
