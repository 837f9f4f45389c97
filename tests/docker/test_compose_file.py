"""docker-compose.yml and the pieces it relies on, checked without running containers.

The compose client (v2 or v1.29) validates the file where one is installed; the rest needs none:
what the services run, the simulator's one-vehicle-per-container flags and the PX4 homes helper.
"""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys

import pytest

from gcs.sim import SimFleet
from tests.docker.compose import COMPOSE_FILE, ROOT, compose_command
from tests.tracks import write_plan_on

TEXT = COMPOSE_FILE.read_text()


@pytest.mark.docker
def test_compose_file_validates_for_both_profiles():
    cmd = compose_command()
    if cmd is None:
        pytest.skip("neither `docker compose` (v2) nor `docker-compose` (v1.29) is installed")
    env = {**os.environ, "GCS_SPEEDUP": "7", "GCS_PLAN": str(ROOT / "missions")}
    for profile in ("sim", "px4"):
        r = subprocess.run([*cmd, "-f", str(COMPOSE_FILE), "--profile", profile, "config"],
                           capture_output=True, text=True, timeout=60, cwd=ROOT, env=env)
        assert r.returncode == 0, r.stderr
        assert "image: gcs:latest" in r.stdout
    r = subprocess.run([*cmd, "-f", str(COMPOSE_FILE), "--profile", "sim", "config"],
                       capture_output=True, text=True, timeout=60, cwd=ROOT, env=env)
    resolved = r.stdout
    for k in (1, 2):
        assert f"vehicle-{k}:" in resolved
    assert "GCS_SPEEDUP: '7'" in resolved or 'GCS_SPEEDUP: "7"' in resolved


def test_sim_services_are_one_vehicle_per_container_sending_to_the_gcs_service():
    for k in (1, 2):
        block = TEXT.split(f"  vehicle-{k}:", 1)[1].split("\n\n", 1)[0]
        for piece in ('"--count", "1"', f'"--sysid", "{k}"', '"--target-host", "gcs"',
                      f'"--base-port", "{14540 + k - 1}"', '"--truth-dir", "/data/truth"'):
            assert piece in block, (k, piece)
    assert "network_mode: host" not in TEXT and 'network_mode: "host"' not in TEXT
    assert 'entrypoint: ["gcs-sim-flow"]' in TEXT


def test_px4_services_take_their_home_from_the_plan_and_share_the_gcs_namespace():
    assert TEXT.count('network_mode: "service:gcs-px4"') == 1  # in the x-px4 anchor
    for i in (0, 1):
        assert f". /homes/px4-{i}.env && exec ${{PX4_CMD:-px4}} -i {i} -d" in TEXT
    assert "condition: service_completed_successfully" in TEXT
    assert "${PX4_IMAGE" in TEXT


async def test_sim_vehicle_takes_the_system_id_it_is_given(tmp_path):
    async with SimFleet(1, first_system_id=2, base_port=15940, truth_dir=tmp_path,
                        speedup=10) as fleet:
        (v,) = fleet.vehicles
        assert v.system_id == 2 and v.autopilot.vehicle.params["MAV_SYS_ID"][0] == 2
        await asyncio.sleep(0.05)
    assert (tmp_path / "vehicle-2.truth.csv").is_file()
    assert not (tmp_path / "vehicle-1.truth.csv").exists()


def test_px4_homes_writes_one_home_per_instance_in_plan_order(tmp_path):
    plan = write_plan_on(tmp_path / "plan", [[47.1, 8.2, 488.5], [47.2, 8.3, 490.0]])
    out = tmp_path / "homes"
    r = subprocess.run([sys.executable, str(ROOT / "docker" / "px4-homes"), str(plan), str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert (out / "px4-0.env").read_text().splitlines() == [
        "export PX4_HOME_LAT=47.10000000", "export PX4_HOME_LON=8.20000000",
        "export PX4_HOME_ALT=488.500"]
    assert "PX4_HOME_LON=8.30000000" in (out / "px4-1.env").read_text()
    assert sorted(p.name for p in out.iterdir()) == ["px4-0.env", "px4-1.env"]


def test_px4_homes_refuses_a_folder_that_is_no_plan(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "docker" / "px4-homes"), str(tmp_path),
                        str(tmp_path / "homes")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.startswith("gcs-px4-homes: error:") and "report.json" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
