"""The compose `px4` profile's plumbing, with a stand-in for the PX4 image.

No PX4 SITL image ships with gcs, so the gcs image plays PX4_IMAGE and PX4_CMD prints the
environment each PX4 instance would boot with instead of starting `px4`: each instance must get
its own pad from the plan (PX4_HOME_LAT/LON/ALT of the plan's vehicle in report.json order) and
the SIH model, and share the gcs-px4 container's network namespace (PX4 sends to 127.0.0.1).
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from gcs.sim.cli import homes_from_plan_dir
from tests.docker.compose import ROOT, Compose, poll

pytestmark = [pytest.mark.docker, pytest.mark.slow]


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("px4") / "plan"
    flights = sorted((ROOT / "missions" / "paper-crossing").glob("uav*.csv"))
    r = subprocess.run([sys.executable, "-m", "gcs.cli", "plan", *map(str, flights), "--out",
                        str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return out


def test_each_px4_instance_boots_on_its_pad_from_the_plan(project: Compose, plan_dir):
    project.env.update({
        "PX4_IMAGE": os.environ.get("GCS_IMAGE", "gcs:latest"),
        # `#` ends the command there: the stand-in prints instead of running `px4 -i I -d`.
        "PX4_CMD": "printenv PX4_HOME_LAT PX4_HOME_LON PX4_HOME_ALT PX4_SIM_MODEL #",
        "GCS_PLAN": str(plan_dir),
    })
    project.cmd("up", "-d", "--no-build", "px4-0", "px4-1", profiles=("px4",))
    homes = homes_from_plan_dir(plan_dir)
    assert len(homes) == 2 and homes[0] != homes[1]
    gcs_px4 = project.container("gcs-px4")
    for i, (lat, lon, alt) in enumerate(homes):
        c = project.container(f"px4-{i}")
        poll(lambda c=c: not project.inspect(c)["State"]["Running"], timeout_s=60,
             what=f"px4-{i} stand-in finished")
        info = project.inspect(c)
        assert info["State"]["ExitCode"] == 0, project.logs(f"px4-{i}")
        assert info["HostConfig"]["NetworkMode"] == f"container:{gcs_px4}"
        printed = [line for _, line in project.logs(f"px4-{i}")]
        assert len(printed) == 4, printed
        assert abs(float(printed[0]) - lat) < 1e-7 and abs(float(printed[1]) - lon) < 1e-7
        assert abs(float(printed[2]) - alt) < 1e-3
        assert printed[3] == "sihsim_quadx"
    assert project.inspect(project.container("px4-homes"))["State"]["ExitCode"] == 0
