"""`gcs fly` as a user runs it: a plan folder, `gcs sim` vehicles in another process."""

import json
import os
import select
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.sim.ports import free_udp_base

SPEEDUP = 12.0


def _plan(tmp_path):
    from gcs.core.limits import Margins
    from gcs.deconflict import plan
    from gcs.export import write_plan_dir

    o = GeodeticOrigin(47.3977, 8.5456, 488.0)
    t = np.array([0.0, 2.0, 10.0])
    a = Trajectory(t, [(0, 0, 0), (0, 0, 5), (20, 0, 5)], o, "east")
    b = Trajectory(t, [(0, 30, 0), (0, 30, 5), (20, 30, 5)], o, "north")
    write_plan_dir(tmp_path / "plan", plan([a, b]), margins=Margins(2.0, 1.0),
                   timing_tolerance_s=1.0)
    return tmp_path / "plan"


def _gcs(*args):
    return [sys.executable, "-m", "gcs.cli", *map(str, args)]


@pytest.mark.parametrize(("autopilot", "follow"), [("px4", "trajectory"),
                                                 ("ardupilot", "mission")])
def test_gcs_fly_against_gcs_sim(tmp_path, autopilot, follow):
    # End to end through MAVSDK over UDP, one flavour each; no --time-scale: the plan clock
    # follows the simulator's own clock at its speedup.
    plan_dir = _plan(tmp_path)
    base = free_udp_base(2)
    wall0 = time.time()
    sim = subprocess.Popen(_gcs("sim", "--homes-from", plan_dir, "--base-port", base,
                                "--autopilot", autopilot, "--speedup", SPEEDUP),
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        r = subprocess.run(_gcs("fly", plan_dir, "--sitl", 2, "--base-port", base,
                                "--follow", follow, "--quiet",
                                "--report-dir", tmp_path / "out"),
                           capture_output=True, text=True, timeout=120)
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=20)
    assert r.returncode == 0, r.stderr[-2000:]
    rep = json.loads((tmp_path / "out" / "flight.json").read_text())
    assert rep["completed"] and rep["separation_kept"]
    assert [v["name"] for v in rep["vehicles"]] == ["east", "north"]
    assert (tmp_path / "out" / "flight.png").stat().st_size > 10_000
    assert "uploading: east verified" in r.stderr
    assert {v["follow"] for v in rep["vehicles"]} == {follow}
    # --pace auto is the default; flight.json says how much it slowed the plan clock
    assert rep["pace"]["mode"] == "auto" and rep["pace"]["slow_down_s"] >= 0.0
    # plan time 0 in wall-clock time, so an outside position log can be lined up with it
    assert wall0 < rep["start_unix_s"] < time.time() - rep["duration_s"] / SPEEDUP + 1.0


def test_gcs_fly_bad_endpoint_is_one_line_error(tmp_path):
    plan_dir = _plan(tmp_path)
    for connect, needle in ((["bogus://x", "udpin://0.0.0.0:1"], "bogus://x"),
                            (["udpin://0.0.0.0:1"], "the plan has 2 vehicles but 1 endpoint")):
        r = subprocess.run(_gcs("fly", plan_dir, "--connect", *connect), capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 2
        lines = [ln for ln in r.stderr.splitlines() if ln.startswith("gcs: error:")]
        assert len(lines) == 1 and needle in lines[0], r.stderr


def test_gcs_fly_ctrl_c_exits_130(tmp_path):
    plan_dir = _plan(tmp_path)
    base = free_udp_base(1)
    # nobody answers: the fly command waits for vehicles; Ctrl-C ends it cleanly
    # As from a terminal: SIGINT not ignored in the child (a pytest worker may ignore it, and an
    # ignored SIGINT is inherited across exec, so Python would never raise KeyboardInterrupt).
    p = subprocess.Popen(_gcs("fly", plan_dir, "--sitl", 2, "--base-port", base),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONUNBUFFERED": "1"},
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # Ctrl-C once it says it is waiting (not after a fixed sleep): the interrupt lands in the wait
    ready, _, _ = select.select([p.stderr], [], [], 30.0)
    first = p.stderr.readline() if ready else ""
    if "waiting for 2 vehicle" not in first:
        p.kill()
        pytest.fail(f"gcs fly did not start waiting for vehicles: {first!r}")
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("gcs fly did not stop on Ctrl-C: " + p.communicate()[1][-2000:])
    assert p.returncode == 130, err[-2000:]
    assert "Traceback" not in err
