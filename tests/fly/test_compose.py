"""docker-compose.yml validates with `docker compose config` where the client can run it."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.docker
def test_compose_file_validates():
    docker = shutil.which("docker")
    probe = subprocess.run([docker, "compose", "version"], capture_output=True, text=True,
                           timeout=30)
    if probe.returncode != 0:
        pytest.skip("docker client has no compose plugin here: "
                    + (probe.stderr or probe.stdout).strip().splitlines()[0])
    r = subprocess.run([docker, "compose", "-f", str(ROOT / "docker-compose.yml"), "config",
                        "--quiet"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    services = subprocess.run([docker, "compose", "-f", str(ROOT / "docker-compose.yml"),
                               "config", "--services"], capture_output=True, text=True,
                              timeout=60, cwd=ROOT).stdout.split()
    assert "gcs" in services and sum(s.startswith("px4-") for s in services) >= 2


def test_compose_file_names_the_pieces_gcs_relies_on():
    text = (ROOT / "docker-compose.yml").read_text()
    # The gcs service flies with --sitl N over the PX4 instance ports 14540 + i, which PX4 sends
    # to on 127.0.0.1: the PX4 services must share the gcs service's network namespace.
    assert '"fly"' in text and '"--sitl"' in text
    assert 'network_mode: "service:gcs"' in text
    for i in range(2):
        assert f"px4 -i {i}" in text
    assert (ROOT / "docker" / "Dockerfile").is_file()
