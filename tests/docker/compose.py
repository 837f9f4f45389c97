"""Drive docker-compose.yml from tests: which compose client, an engine probe, one project.

Works with Compose v2 (``docker compose``) and v1.29 (``docker-compose``): containers, networks
and volumes are found by the ``com.docker.compose.project`` label both put on them, not by
names (v1 joins with ``_``, v2 with ``-``).
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
import tarfile
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
COMPOSE_FILE = ROOT / "docker-compose.yml"
PROFILES = ("sim", "px4")


def _run(cmd: list[str], *, timeout_s: float = 120.0, env: dict | None = None,
         check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, cwd=ROOT,
                       env=None if env is None else {**os.environ, **env})
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} exited {r.returncode}: {r.stderr.strip()[-2000:]}")
    return r


def _first_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[0].strip() if lines else "(no message)"


@functools.cache
def compose_command() -> tuple[str, ...] | None:
    """``("docker", "compose")`` (v2), else ``("docker-compose",)`` (v1), else None."""
    docker = shutil.which("docker")
    if docker:
        r = subprocess.run([docker, "compose", "version"], capture_output=True, text=True,
                           timeout=30)
        if r.returncode == 0:
            return (docker, "compose")
    v1 = shutil.which("docker-compose")
    return (v1,) if v1 else None


@functools.cache
def engine_problem() -> str | None:
    """Why no stack can run here (one line), or None when the engine answers."""
    docker = shutil.which("docker")
    if docker is None:
        return "docker client not installed on this machine"
    try:
        r = subprocess.run([docker, "version", "--format", "{{.Server.Version}}"],
                           capture_output=True, text=True, timeout=30)
    except subprocess.TimeoutExpired:
        return "the docker daemon does not answer within 30 s"
    if r.returncode != 0 or not r.stdout.strip():
        return "the docker daemon does not answer: " + _first_line(r.stderr or r.stdout)
    if compose_command() is None:
        return "neither `docker compose` (v2) nor `docker-compose` (v1.29) is installed"
    return None


def parse_docker_time(text: str) -> float:
    """Docker's RFC 3339 time with nanoseconds (``2026-01-02T03:04:05.123456789Z``) -> UNIX s."""
    text = text.strip().rstrip("Z")
    whole, _, frac = text.partition(".")
    t = datetime.strptime(whole, "%Y-%m-%dT%H:%M:%S").replace(tzinfo=UTC)
    return t.timestamp() + (float("0." + frac) if frac else 0.0)


@dataclass
class Compose:
    """One compose project of docker-compose.yml, with the environment it runs under."""

    project: str
    env: dict

    def cmd(self, *args: str, timeout_s: float = 300.0, check: bool = True,
            profiles: tuple[str, ...] = ("sim",)) -> subprocess.CompletedProcess:
        base = list(compose_command() or ())
        prof = [a for p in profiles for a in ("--profile", p)]
        return _run([*base, "-f", str(COMPOSE_FILE), "-p", self.project, *prof, *args],
                    timeout_s=timeout_s, env=self.env, check=check)

    # ---- what exists, by label --------------------------------------------------------------
    def _label(self) -> str:
        return f"label=com.docker.compose.project={self.project}"

    def containers(self, service: str | None = None, *, running_only: bool = False) -> list[str]:
        filters = ["--filter", self._label()]
        if service:
            filters += ["--filter", f"label=com.docker.compose.service={service}"]
        out = _run(["docker", "ps", "-q", "--no-trunc", *([] if running_only else ["-a"]),
                    *filters]).stdout
        return out.split()

    def container(self, service: str) -> str:
        ids = self.containers(service)
        assert len(ids) == 1, f"expected one {service} container, found {len(ids)}"
        return ids[0]

    def networks(self) -> list[str]:
        return _run(["docker", "network", "ls", "-q", "--filter", self._label()]).stdout.split()

    def volumes(self) -> list[str]:
        return _run(["docker", "volume", "ls", "-q", "--filter", self._label()]).stdout.split()

    def inspect(self, container: str) -> dict:
        return json.loads(_run(["docker", "inspect", container]).stdout)[0]

    def logs(self, service: str) -> list[tuple[float, str]]:
        """(UNIX time, text) of every line the service's container printed, stdout and stderr."""
        r = _run(["docker", "logs", "-t", self.container(service)])
        lines = []
        for raw in (r.stdout + r.stderr).splitlines():
            stamp, _, text = raw.partition(" ")
            try:
                lines.append((parse_docker_time(stamp), text))
            except ValueError:
                continue
        return sorted(lines, key=lambda x: x[0])

    def exec_text(self, service: str, *argv: str) -> str:
        return _run(["docker", "exec", self.container(service), *argv], check=False).stdout

    def wait_exit(self, service: str, timeout_s: float) -> int:
        """Wait until the service's container has stopped; its exit code."""
        r = _run(["docker", "wait", self.container(service)], timeout_s=timeout_s)
        return int(r.stdout.strip())

    def copy_out(self, service: str, path: str, dest: Path) -> Path:
        """Copy ``path`` out of the service's container (running or stopped) into ``dest``."""
        dest.mkdir(parents=True, exist_ok=True)
        tar = dest / "copy.tar"
        with open(tar, "wb") as f:
            subprocess.run(["docker", "cp", f"{self.container(service)}:{path}", "-"], stdout=f,
                           check=True, timeout=120)
        with tarfile.open(tar) as t:
            # The "data" filter (no links out, no devices) where this Python has it.
            safe = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}
            t.extractall(dest, **safe)
        tar.unlink()
        return dest / Path(path).name

    def down(self) -> None:
        """Remove the project's containers, networks and volumes (compose, then by label)."""
        self.cmd("down", "-v", "--remove-orphans", "-t", "5", profiles=PROFILES, check=False,
                 timeout_s=180)
        ids = self.containers()
        if ids:
            _run(["docker", "rm", "-f", "-v", *ids], check=False)
        for net in self.networks():
            _run(["docker", "network", "rm", net], check=False)
        for vol in self.volumes():
            _run(["docker", "volume", "rm", "-f", vol], check=False)


def poll(predicate, *, timeout_s: float, what: str, every_s: float = 0.2):
    """Call ``predicate()`` until it returns something truthy; that value, or AssertionError."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout_s:g} s")
        time.sleep(every_s)
