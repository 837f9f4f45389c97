"""``gcs sim`` as a user runs it: a subprocess, stopped with SIGTERM."""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import sys

import numpy as np
import pytest

from gcs.sim.cli import homes_from_plan_dir, parse_fault

from ..tracks import write_plan_on
from .simtools import RawClient


async def test_cli_runs_vehicles_from_a_plan_dir_with_a_fault_and_stops(tmp_path, base_port_for):
    homes = [(47.1, 8.1, 400.0), (47.2, 8.2, 410.0)]
    write_plan_on(tmp_path, homes)
    port = base_port_for(3)  # two vehicles, and the shared GCS port after them
    clients = [await RawClient.listen(port + i) for i in range(3)]
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs.cli", "sim", "--homes-from", str(tmp_path),
        "--base-port", str(port), "--speedup", "10", "--truth-dir", str(tmp_path / "truth"),
        "--fault", "2:low-battery:2", "--gcs-port", str(port + 2),
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
    )
    try:
        lines = [(await asyncio.wait_for(proc.stdout.readline(), 20)).decode() for _ in range(3)]
        assert lines[0].startswith("vehicle 1:") and f":{port}" in lines[0]
        assert "47.1000000,8.1000000,400.00" in lines[0]
        assert lines[1].startswith("vehicle 2:") and f":{port + 1}" in lines[1]
        # the shared GCS port only when asked, naming the system ids sent there
        assert f"also stream to 127.0.0.1:{port + 2} (system ids 1..2" in lines[2]
        gcs = clients[2]
        await gcs.recv("HEARTBEAT", cond=lambda m: m.get_srcSystem() == 1)
        await gcs.recv("HEARTBEAT", cond=lambda m: m.get_srcSystem() == 2)
        for i, c in enumerate(clients[:2]):
            pos = await c.recv("GLOBAL_POSITION_INT", timeout_s=5)
            assert pos.get_srcSystem() == i + 1
            assert pos.lat / 1e7 == pytest.approx(homes[i][0], abs=1e-4)
            assert pos.alt / 1000 == pytest.approx(homes[i][2], abs=2.0)
        text = await clients[1].recv("STATUSTEXT", cond=lambda m: "battery" in m.text.lower(),
                                     timeout_s=5)
        assert text.severity <= 4
        proc.send_signal(signal.SIGTERM)
        assert await asyncio.wait_for(proc.wait(), 10) == 0
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
        for c in clients:
            c.close()
    truth = (tmp_path / "truth" / "vehicle-1.truth.csv").read_text().splitlines()
    assert truth[0].startswith("t_s,lat_deg,lon_deg,alt_m")
    assert len(truth) > 10
    assert float(truth[-1].split(",")[1]) == pytest.approx(47.1, abs=1e-6)


async def test_sigterm_again_during_the_shutdown_lets_it_finish(tmp_path, base_port_for):
    # a service manager (or an impatient user) signals again while the simulator stops: it
    # finishes stopping, exits 0 and its truth files are whole
    port = base_port_for(2)
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "gcs.cli", "sim", "--count", "2", "--base-port", str(port),
        "--speedup", "10", "--truth-dir", str(tmp_path / "truth"),
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
    )
    try:
        for _ in range(3):
            await asyncio.wait_for(proc.stdout.readline(), 20)
        await asyncio.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        while proc.returncode is None:  # again and again until it has gone
            await asyncio.sleep(0.002)
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)
        err = (await proc.stderr.read()).decode()
        assert await asyncio.wait_for(proc.wait(), 10) == 0, err
        assert "gcs sim: stopped" in err
    finally:
        if proc.returncode is None:
            proc.kill()
            await proc.wait()
    for k in (1, 2):
        lines = (tmp_path / "truth" / f"vehicle-{k}.truth.csv").read_text().splitlines()
        assert lines[0].startswith("t_s,") and len(lines) > 2
        assert len(lines[-1].split(",")) == len(lines[0].split(","))


def test_plan_dir_errors_name_the_file(tmp_path):
    from gcs.errors import InputError

    with pytest.raises(InputError, match=r"report\.json is missing"):
        homes_from_plan_dir(tmp_path)
    (tmp_path / "report.json").write_text(json.dumps({"vehicles": [{"name": "a"}]}))
    with pytest.raises(InputError, match=r"report\.json: parameters: missing"):
        homes_from_plan_dir(tmp_path)


def test_plan_dir_homes_are_where_the_plans_start(tmp_path):
    homes = [(47.1, 8.1, 400.0), (47.1001, 8.1002, 405.0)]
    write_plan_on(tmp_path, homes)
    np.testing.assert_allclose(homes_from_plan_dir(tmp_path), homes, rtol=0, atol=1e-7)


def test_fault_spec_parsing():
    f = parse_fault("3:gps-glitch:12.5:4:30")
    assert (f.system_id, f.kind, f.at_s, f.duration_s, f.offset_m) == (3, "gps-glitch", 12.5, 4, 30)
    import argparse

    with pytest.raises(argparse.ArgumentTypeError):
        parse_fault("1:explode:3")
    with pytest.raises(argparse.ArgumentTypeError):
        parse_fault("nonsense")


def test_shared_gcs_port_is_off_unless_asked():
    # beside a real SITL streaming to 14550, a second stream there shows duplicate system ids
    from gcs.cli import build_parser

    assert build_parser("sim").parse_args(["sim"]).gcs_port == 0
