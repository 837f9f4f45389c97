"""`gcs pilot --record` and `gcs record` as a user runs them, against `gcs sim` elsewhere."""

import csv
import signal
import subprocess
import sys

from gcs.sim.ports import free_udp_base

SPEEDUP = 12.0


def _gcs(*args):
    return [sys.executable, "-m", "gcs.cli", *map(str, args)]


def test_gcs_pilot_records_a_flight(tmp_path):
    base = free_udp_base(1)
    sim = subprocess.Popen(_gcs("sim", "--count", 1, "--base-port", base, "--speedup", SPEEDUP),
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        r = subprocess.run(_gcs("pilot", "--sitl", 1, "--base-port", base, "--time-scale",
                                SPEEDUP, "--route", "0,0,3 10,0,3 10,8,4", "--record",
                                tmp_path / "rec", "--seed", 2),
                           capture_output=True, text=True, timeout=120)
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(timeout=20)
    assert r.returncode == 0, r.stderr[-2000:]
    with open(tmp_path / "rec" / "v1.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t_s", "lat_deg", "lon_deg", "alt_m"]
    assert len(rows) > 50
    assert (tmp_path / "rec" / "v1.tlog").stat().st_size > 1000


def test_gcs_record_bad_folder_is_one_line_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = subprocess.run(_gcs("record", "--sitl", 1, "--out", blocker / "sub"),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip().startswith("gcs: error:") and "output folder" in r.stderr
