"""The plan folder read into typed values: every report.json key ``gcs fly`` needs, and one
line naming the file and the key when it is missing or malformed."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.app.plan import plan_files
from gcs.core.limits import Margins, Separation
from gcs.core.profile import ARDUPILOT
from gcs.errors import InputError
from gcs.export.load import load_plan_dir

PAPER = Path(__file__).resolve().parents[2] / "missions" / "paper-crossing"
OLDER = "missing (written by an older gcs? re-run gcs plan)"


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A plan as ``gcs plan`` writes it, with values that differ from every default."""
    out = tmp_path_factory.mktemp("written") / "plan"
    plan_files([PAPER / "uav1.csv", PAPER / "uav2.csv"], out, separation=Separation(6.0, 2.5),
               margins=Margins(1.5, 0.75), timing_tolerance_s=0.8,
               takeoff_alt_m=6.0, end="rtl", vehicle_profile="ardupilot")
    return out


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "plan"
    plan_files([PAPER / "uav1.csv", PAPER / "uav2.csv"], out, planner="paper")
    return out


def test_a_written_plan_loads_as_the_typed_values_it_was_made_with(written):
    bundle = load_plan_dir(written)
    report = json.loads((written / "report.json").read_text())
    assert bundle.separation == Separation(6.0, 2.5)
    assert bundle.margins == Margins(1.5, 0.75)
    assert bundle.timing_tolerance_s == 0.8
    assert (bundle.takeoff_alt_m, bundle.end) == (6.0, "rtl")
    assert [pv.name for pv in bundle.vehicles] == [v["name"] for v in report["vehicles"]]
    for pv, entry in zip(bundle.vehicles, report["vehicles"], strict=True):
        assert pv.profile == ARDUPILOT
        assert list(pv.waypoint_t_s) == entry["mission"]["waypoint_t_s"]
        assert pv.priority == entry["priority"]
        assert set(pv.missions) == {"px4", "ardupilot"}


def test_a_paper_plan_has_no_profiles_and_the_bound_it_was_written_with(paper):
    bundle = load_plan_dir(paper)
    assert all(pv.profile is None for pv in bundle.vehicles)
    assert bundle.margins == Margins(2.0, 1.0) and bundle.timing_tolerance_s == 1.0
    assert bundle.separation == Separation(5.0, 2.0)


def _edited(src: Path, dst: Path, edit) -> Path:
    shutil.copytree(src, dst)
    rp = dst / "report.json"
    doc = json.loads(rp.read_text())
    edit(doc)
    rp.write_text(json.dumps(doc))
    return dst


def _error(folder: Path) -> str:
    with pytest.raises(InputError) as e:
        load_plan_dir(folder)
    text = str(e.value)
    assert "\n" not in text
    return text


def _drop(path: list):
    def edit(doc):
        *parents, last = path
        for p in parents:
            doc = doc[p]
        del doc[last]
    return edit


def _dotted(path: list) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


MISSING = [
    ["parameters"], ["parameters", "separation_h_m"], ["parameters", "separation_v_m"],
    ["parameters", "margin_h_m"], ["parameters", "margin_v_m"],
    ["parameters", "timing_tolerance_s"], ["parameters", "takeoff_alt_m"], ["parameters", "end"],
    ["parameters", "planner"], ["origin"], ["origin", "lat_deg"], ["origin", "alt_m"],
    ["vehicles"], ["vehicles", 0, "name"], ["vehicles", 1, "priority"],
    ["vehicles", 0, "mission"], ["vehicles", 1, "mission", "waypoint_t_s"],
    ["vehicle_timing"], ["vehicle_timing", "uav2"], ["vehicle_timing", "uav1", "profile"],
    ["vehicle_timing", "uav1", "profile", "jerk_m_s3"],
    ["vehicle_timing", "uav2", "profile", "autopilot"],
]


@pytest.mark.parametrize("path", MISSING, ids=_dotted)
def test_a_missing_key_is_one_line_naming_the_file_and_the_key(written, tmp_path, path):
    folder = _edited(written, tmp_path / "plan", _drop(path))
    assert _error(folder) == f"{folder / 'report.json'}: {_dotted(path)}: {OLDER}"


def _set(path: list, value):
    def edit(doc):
        *parents, last = path
        for p in parents:
            doc = doc[p]
        doc[last] = value(doc[last]) if callable(value) else value
    return edit


MALFORMED = [  # key set, value, key the error names, problem
    (["parameters", "margin_h_m"], "2", None, "must be a number, got '2'"),
    (["parameters", "margin_v_m"], -0.5, None, "must be >= 0, got -0.5"),
    (["parameters", "separation_h_m"], 0, None, "must be > 0, got 0"),
    (["parameters", "timing_tolerance_s"], True, None, "must be a number, got True"),
    (["parameters", "end"], "hover", None, "must be one of land, rtl, got 'hover'"),
    (["parameters", "planner"], None, None, "must be a string, got None"),
    (["parameters"], [], None, "must be a JSON object"),
    (["origin", "lat_deg"], 91.0, "origin", "lat_deg = 91 at point 0 is outside [-90, 90]"),
    (["vehicles"], {}, None, "must be a JSON list"),
    (["vehicles", 0, "name"], "../x", None, "'../x' is not a plain file name"),
    (["vehicles", 0, "priority"], 0.5, None, "must be an integer, got 0.5"),
    (["vehicles", 0, "mission", "waypoint_t_s"], lambda t: t[::-1], None, "times go backwards"),
    (["vehicles", 0, "mission", "waypoint_t_s"], lambda t: t[:-1], None, "times for the"),
    (["vehicles", 1, "mission", "waypoint_t_s"], lambda t: [*t[:-1], "x"],
     "vehicles[1].mission.waypoint_t_s[{last}]", "must be a number, got 'x'"),
    (["vehicle_timing", "uav1", "profile", "headroom"], 2.0, "vehicle_timing.uav1.profile",
     "headroom must be in (0, 1]"),
    (["vehicle_timing", "uav1", "profile", "speed_h_m_s"], "fast", None,
     "must be a number, got 'fast'"),
]


@pytest.mark.parametrize(("path", "value", "where", "problem"), MALFORMED,
                         ids=[_dotted(p) for p, *_ in MALFORMED])
def test_a_malformed_key_is_one_line_naming_the_file_and_the_key(written, tmp_path, path,
                                                                 value, where, problem):
    folder = _edited(written, tmp_path / "plan", _set(path, value))
    text = _error(folder)
    last = len(load_plan_dir(written).vehicles[1].waypoint_t_s) - 1
    where = (where or _dotted(path)).format(last=last)
    assert text.startswith(f"{folder / 'report.json'}: {where}: ")
    assert problem in text


def test_gcs_fly_says_which_key_is_missing_in_one_line(written, tmp_path):
    folder = _edited(written, tmp_path / "plan", _drop(["parameters", "timing_tolerance_s"]))
    r = subprocess.run([sys.executable, "-m", "gcs.cli", "fly", str(folder), "--sitl", "2"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"gcs: error: {folder / 'report.json'}: parameters.timing_tolerance_s: {OLDER}"]
