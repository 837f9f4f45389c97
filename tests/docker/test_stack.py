"""The compose `sim` profile for real: vehicle containers and a gcs container over UDP.

One project per module: first the whole flow (the gcs container records the scripted pilot's
flights, plans them and flies the plan against two `gcs sim --count 1` containers), then the plan
flown again while one vehicle container is killed mid-flight, then `down`. The simulator's truth
(`/data/truth` in the volume) is put on the wall clock with the moment each vehicle container
printed that its simulation started (docker's log time stamps), so the two vehicles' true
positions can be compared though they come from different containers.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from gcs.core.limits import DEFAULT_SEPARATION
from gcs.core.trajectory import GeodeticOrigin, geodetic_to_enu
from tests.docker.compose import Compose, _run, parse_docker_time, poll

pytestmark = [pytest.mark.docker, pytest.mark.slow]

SPEEDUP = 2.0
VEHICLES = ("vehicle-1", "vehicle-2")
FLOW_TIMEOUT_S = 420.0
#: The plan's protected cylinder is 1 m wider and 0.5 m taller than the separation the truth
#: must keep (the shared default): sped-up vehicles under MAVSDK control hold their plans only
#: to about a metre, and the planner resolves conflicts with the smallest detour that clears its
#: own cylinder (without a margin the truth came within 4.1 m horizontally, under 2 m
#: vertically, in one of three runs).
PLAN_MARGIN_ARGS = (f"--separation-h-m {DEFAULT_SEPARATION.h_m + 1.0:g} "
                    f"--separation-v-m {DEFAULT_SEPARATION.v_m + 0.5:g}")
#: More `gcs fly` options: none, the default way of following the plan is tested. (Its first
#: version through MAVSDK sent geodetic numbers as NED metres: the vehicles went down onto
#: their pads at the common start while gcs reported the plan flown; the truth test saw it.)
FLY_ARGS = ""


@dataclass
class Run:
    """What one `up` of the sim profile left behind."""

    exit_code: int
    logs: dict  # service -> [(unix_s, line)]
    data: Path  # copy of the /data volume
    started: dict  # service -> container state right after `up`
    networks: dict  # service -> {network name: IP}
    finished_at_s: float


def _up(project: Compose, **env: str) -> None:
    project.env.update({"GCS_SPEEDUP": f"{SPEEDUP:g}", "GCS_PLAN_ARGS": PLAN_MARGIN_ARGS,
                        "GCS_FLY_ARGS": FLY_ARGS, **env})
    project.cmd("up", "-d", "--no-build", "--force-recreate")


def _collect(project: Compose, tmp: Path, exit_code: int, started: dict, networks: dict) -> Run:
    logs = {s: project.logs(s) for s in ("gcs", *VEHICLES)}
    data = project.copy_out("gcs", "/data", tmp)
    fin = parse_docker_time(project.inspect(project.container("gcs"))["State"]["FinishedAt"])
    # Kept beside the data for a look after a failure: the containers are gone by then.
    (tmp / "logs.json").write_text(json.dumps({"logs": logs, "gcs_finished_at_s": fin}))
    return Run(exit_code, logs, data, started, networks, fin)


def _states(project: Compose) -> tuple[dict, dict]:
    started, networks = {}, {}
    for s in ("gcs", *VEHICLES):
        info = project.inspect(project.container(s))
        started[s] = info["State"]
        networks[s] = {name: n["IPAddress"]
                       for name, n in info["NetworkSettings"]["Networks"].items()}
        networks[s]["mode"] = info["HostConfig"]["NetworkMode"]
    return started, networks


@pytest.fixture(scope="module")
def flown(project: Compose, tmp_path_factory) -> Run:
    """The whole flow: record -> plan -> fly, to the end."""
    _up(project, GCS_FLOW="all")
    started, networks = _states(project)
    code = project.wait_exit("gcs", FLOW_TIMEOUT_S)
    return _collect(project, tmp_path_factory.mktemp("flown"), code, started, networks)


@pytest.fixture(scope="module")
def killed(project: Compose, flown: Run, tmp_path_factory):
    """The plan flown again; vehicle-2's container is killed once it flies its plan."""
    _up(project, GCS_FLOW="fly")

    def in_mission():
        last = project.exec_text("gcs", "tail", "-n", "1", "/data/truth/vehicle-2.truth.csv")
        f = last.strip().split(",")
        # Following setpoints or flying the mission (mode column), in the air (so not the
        # last line of the previous run).
        return len(f) == 13 and f[10] in ("OFFBOARD", "AUTO.MISSION") and f[12] == "1"

    poll(in_mission, timeout_s=120, what="vehicle 2 flying its plan")
    time.sleep(2.0)  # mid-flight, not at the first waypoint
    t_kill = time.time()  # before the kill: the measured delay is an upper bound
    _run(["docker", "kill", project.container("vehicle-2")])
    t0 = time.monotonic()
    code = project.wait_exit("gcs", FLOW_TIMEOUT_S)
    gcs_wall_s = time.monotonic() - t0

    def landed():
        rows = project.exec_text("vehicle-1", "tail", "-n", "1",
                                 "/data/truth/vehicle-1.truth.csv").strip().split(",")
        return len(rows) == 13 and rows[11] == "0" and rows[12] == "0"

    poll(landed, timeout_s=60, what="vehicle 1 landed and disarmed after the loss of vehicle 2")
    run = _collect(project, tmp_path_factory.mktemp("killed"), code, {}, {})
    return run, t_kill, gcs_wall_s


# ---- truth on one clock ---------------------------------------------------------------------

def _sim_started_at(logs) -> float:
    """When the vehicle container's simulation clock started (UNIX s)."""
    starts = [t for t, line in logs if line.startswith("simulating at")]
    assert starts, "the vehicle never printed that it started simulating"
    return starts[-1]


def _truth(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows, f"{path} is empty"
    cols = {k: np.array([float(r[k]) for r in rows])
            for k in ("t_s", "lat_deg", "lon_deg", "alt_m", "in_air")}
    return cols


def _truth_on_wall_clock(run: Run, t_from: float, t_to: float, step_s: float = 0.02):
    """Wall times and each vehicle's true ENU position there (one frame), where both have truth."""
    origin = None
    wall = np.arange(t_from, t_to, step_s)
    pos, air = [], []
    for k, s in enumerate(VEHICLES, start=1):
        tr = _truth(run.data / "truth" / f"vehicle-{k}.truth.csv")
        if origin is None:
            origin = GeodeticOrigin(tr["lat_deg"][0], tr["lon_deg"][0], tr["alt_m"][0])
        enu = geodetic_to_enu(tr["lat_deg"], tr["lon_deg"], tr["alt_m"], origin)
        sim_t = (wall - _sim_started_at(run.logs[s])) * SPEEDUP
        inside = (sim_t >= tr["t_s"][0]) & (sim_t <= tr["t_s"][-1])
        wall, sim_t = wall[inside], sim_t[inside]
        pos = [p[inside] for p in pos]
        air = [a[inside] for a in air]
        pos.append(np.stack([np.interp(sim_t, tr["t_s"], enu[:, i]) for i in range(3)], axis=1))
        air.append(np.interp(sim_t, tr["t_s"], tr["in_air"]) > 0.5)
    return wall, pos, air


def _line_time(logs, text: str) -> float:
    hits = [t for t, line in logs if text in line]
    assert hits, f"no log line with {text!r}"
    return hits[-1]


# ---- the tests ------------------------------------------------------------------------------

def test_stack_comes_up_as_separate_containers_on_the_compose_network(flown: Run):
    assert set(flown.started) == {"gcs", *VEHICLES}
    for s, st in flown.started.items():
        assert st["Running"] or st["ExitCode"] == 0, f"{s}: {st}"
    ips = []
    for s, nets in flown.networks.items():
        assert nets["mode"] != "host", f"{s} runs on the host network"
        (ip,) = [v for k, v in nets.items() if k != "mode"]
        ips.append(ip)
    assert len(set(ips)) == 3, f"the containers do not have an address each: {flown.networks}"


def test_gcs_discovers_every_vehicle_across_containers(flown: Run):
    text = "\n".join(line for _, line in flown.logs["gcs"])
    for k in (1, 2):
        assert f"udpin://0.0.0.0:{14540 + k - 1}: system id {k} (px4)" in text, text[-3000:]
        vlog = "\n".join(line for _, line in flown.logs[f"vehicle-{k}"])
        assert f"vehicle {k}: px4 streaming to gcs:{14540 + k - 1}" in vlog, vlog


def test_plan_is_recorded_planned_flown_and_reported(flown: Run):
    assert flown.exit_code == 0, "\n".join(line for _, line in flown.logs["gcs"][-40:])
    for k in (1, 2):
        assert (flown.data / "rec" / f"v{k}.csv").stat().st_size > 1000
    plan = json.loads((flown.data / "plan" / "report.json").read_text())
    assert plan["conflict_free"] is True
    report = json.loads((flown.data / "flight" / "flight.json").read_text())
    assert report["completed"] is True
    assert [v["name"] for v in report["vehicles"]] == ["v1", "v2"]


def test_separation_is_kept_in_the_simulators_truth(flown: Run):
    plan = json.loads((flown.data / "plan" / "report.json").read_text())
    assert plan["parameters"]["separation_h_m"] == DEFAULT_SEPARATION.h_m + 1.0
    h_m, v_m = DEFAULT_SEPARATION.h_m, DEFAULT_SEPARATION.v_m
    t_fly = _line_time(flown.logs["gcs"], "gcs-sim-flow: fly")
    wall, (p1, p2), (a1, a2) = _truth_on_wall_clock(flown, t_fly, flown.finished_at_s)
    assert wall.size > 0.8 * (flown.finished_at_s - t_fly) / 0.02, "truth does not cover the flight"
    both = a1 & a2
    assert both.sum() * 0.02 * SPEEDUP > 20.0, "the vehicles hardly flew together"
    d = p2 - p1
    dh, dz = np.hypot(d[:, 0], d[:, 1]), np.abs(d[:, 2])
    lost = (dh < h_m) & (dz < v_m)
    assert not lost.any(), (
        f"truth: loss of separation at {np.flatnonzero(lost).size} samples, "
        f"closest {dh[lost].min():.2f} m horizontally")
    # The clock alignment is right: truth and the flight report's telemetry agree on how close
    # the vehicles came (GPS noise and telemetry age make up the difference).
    report = json.loads((flown.data / "flight" / "flight.json").read_text())
    (pair,) = report["pairs_telemetry"]
    d3 = np.linalg.norm(d, axis=1)[both]
    assert abs(d3.min() - pair["min_distance_m"]) < 3.0, (d3.min(), pair)
    k = np.argmin(np.maximum(dh / h_m, dz / v_m))
    print(f"truth: closest approach {d3.min():.2f} m (telemetry {pair['min_distance_m']} m); "
          f"least separation {dh[k]:.2f} m horizontally, {dz[k]:.2f} m vertically")


def test_killed_vehicle_container_is_link_loss_within_3_s_and_handled(killed):
    run, t_kill, gcs_wall_s = killed
    lost = [t for t, line in run.logs["gcs"] if "v2" in line and "link lost" in line]
    assert lost, "gcs never reported the link to v2 lost"
    delay_s = lost[0] - t_kill
    assert 0.0 <= delay_s <= 3.0, f"link loss seen {delay_s:.2f} s after the kill"
    print(f"link loss seen {delay_s:.2f} s after the kill; gcs ended {gcs_wall_s:.1f} s after it")
    text = "\n".join(line for _, line in run.logs["gcs"])
    assert "Traceback" not in text, text[-3000:]
    # Handled: gcs finished by itself, saying the flight is not complete, wrote its report,
    # and the surviving vehicle landed (the fixture waited for its truth to say so).
    assert run.exit_code != 0
    assert gcs_wall_s < FLOW_TIMEOUT_S
    report = json.loads((run.data / "flight" / "flight.json").read_text())
    assert report["completed"] is False
    events = [(e["vehicle"], e["event"]) for e in report["link_events"]]
    assert any(v == "v2" and "link lost" in e for v, e in events), events
    assert not any(v == "v1" and "link lost" in e for v, e in events), events


def test_down_leaves_nothing(project: Compose, flown: Run, killed):
    assert project.volumes(), "nothing to take down"
    project.cmd("down", "-v", "--remove-orphans", "-t", "5", profiles=("sim", "px4"))
    assert project.containers() == []
    assert project.networks() == []
    assert project.volumes() == []
