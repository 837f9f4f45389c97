"""Benchmark: the whole ``gcs plan`` command on noisy recordings, stage by stage.

Scenes (generated with a seed, written as track CSVs as a logger would give them):

- ``ring16``: 16 pads on a circle; each vehicle stands 2-4 s, climbs to 10 m, flies through
  the centre to the far side of a circle 12 m wider at 8 m/s, descends and stands again;
- ``fleetN`` (N = 50, 100, 1000): N pads drawn from a 12 m grid, each vehicle to a random free
  spot of the same grid at 10-40 m and 6-10 m/s, standing 2-4 s before and after.

The level part is flown as by hand: it wanders up to a few metres sideways and 0.5 m in height
and its speed varies by 15 %, so the revised tracks keep tens of waypoints, as recorded ones do.

Every recording is sampled at 5-10 Hz (per vehicle) with 5 ms of timestamp jitter and has
what a GPS log has (:func:`gcs.record.synthetic.noisy_recording`): 0.3 m white noise, a
wandering 0.2 m offset, spikes on 0.5 % of the samples.

Each scene is planned by the installed ``.venv/bin/gcs plan ... --timings --quiet`` in a child
process, twice: the default planner (``--planner priority``) and, as the baseline in the same
run, the delay-only planner (``--planner delay``). Printed per run: exit code, the child's
wall and CPU time (user + system of the reaped child, ``os.times``), and the wall time of each
stage as ``gcs plan`` reports it (read, revise, retime, plan, verify, export, report; their CPU
time with ``--cpu``; ``start`` is the rest: interpreter start, imports, argument parsing). The
load average is printed before and after.

Goals (2-core machine, whole command): ring16 <= 2 s, fleet50 <= 4 s, fleet100 <= 8 s,
fleet1000 <= 60 s; the planner alone (stage ``plan``): fleet100 <= 1 s, fleet1000 <= 30 s.

Usage: ``.venv/bin/python benchmarks/bench_plan_cli.py [--scenes ring16 fleet50 ...]
[--seed 0] [--keep DIR]``
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_plan_dense import pads_and_spots  # the same fleet layout (the script's folder)

from gcs.core.trackcsv import write_track_csv
from gcs.core.trajectory import Trajectory
from gcs.record.synthetic import DEFAULT_ORIGIN, noisy_recording

SCENES = ("ring16", "fleet50", "fleet100", "fleet1000")
STAGES = ("read", "revise", "retime", "plan", "verify", "export", "report")
GOALS_S = {"ring16": 2.0, "fleet50": 4.0, "fleet100": 8.0, "fleet1000": 60.0}
PLAN_GOALS_S = {"fleet100": 1.0, "fleet1000": 30.0}
GCS = Path(__file__).resolve().parent.parent / ".venv" / "bin" / "gcs"


def _recorded(knots_t_s: np.ndarray, knots_enu_m: np.ndarray, name: str,
              rng: np.random.Generator) -> Trajectory:
    """The knots flown piecewise-linearly, logged at 5-10 Hz with jitter and GPS errors."""
    rate_hz = rng.uniform(5.0, 10.0)
    t = np.arange(0.0, knots_t_s[-1], 1.0 / rate_hz)
    t = t + rng.uniform(-0.005, 0.005, t.size)
    t[0] = 0.0
    t = np.sort(t[(t >= 0) & (t <= knots_t_s[-1])])
    enu = np.column_stack([np.interp(t, knots_t_s, knots_enu_m[:, i]) for i in range(3)])
    truth = Trajectory(t, enu, DEFAULT_ORIGIN, name)
    rec = noisy_recording(truth, gps_noise_m=0.3, spike_fraction=0.005, drift_m=0.2, rng=rng)
    # a GPS log does not read below the ground it stands on by much
    return rec.replace(enu_m=np.column_stack([rec.enu_m[:, :2],
                                              np.maximum(rec.enu_m[:, 2], -0.3)]))


def _flight(pad: np.ndarray, dest: np.ndarray, alt_m: float, speed_m_s: float, name: str,
            rng: np.random.Generator) -> Trajectory:
    """Stand, climb at 2 m/s, fly to above ``dest`` as a pilot would (the path wanders a few
    metres sideways and 0.5 m in height, the speed by 15 %), descend at 1.5 m/s, stand."""
    wait0, wait1 = rng.uniform(2.0, 4.0, 2)
    t1 = wait0 + alt_m / 2.0
    t2 = t1 + float(np.linalg.norm(dest - pad)) / speed_m_s
    t3 = t2 + alt_m / 1.5
    # the level part, at 20 Hz: a smooth sideways wander and a time warp, both 0 at the ends
    tl = np.linspace(t1, t2, max(int((t2 - t1) * 20), 2))
    u = (tl - t1) / (t2 - t1)
    u = u + 0.15 / (2 * np.pi) * np.sin(2 * np.pi * u) * rng.uniform(-1, 1)
    d = dest - pad
    side = np.array([-d[1], d[0]]) / max(float(np.linalg.norm(d)), 1e-9)
    k = np.arange(1, 4)
    amp, phase = rng.uniform(1.0, 4.0, 3) / k, rng.uniform(0, 2 * np.pi, 3)
    wander = np.sin(np.pi * u) * (amp * np.sin(np.pi * np.outer(u, k) + phase)).sum(axis=1)
    bob = 0.5 * np.sin(np.pi * u) * np.sin(2 * np.pi * u * rng.uniform(1, 3))
    level = np.column_stack([pad + np.outer(u, d) + np.outer(wander, side), alt_m + bob])
    knots_t = np.concatenate([[0.0, wait0], tl, [t3, t3 + wait1]])
    knots = np.vstack([(*pad, 0.0), (*pad, 0.0), level, (*dest, 0.0), (*dest, 0.0)])
    return _recorded(knots_t, knots, name, rng)


def ring(n: int, rng: np.random.Generator) -> list[Trajectory]:
    radius = max(60.0, n * 12.0 / (2 * np.pi))
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n
        p = np.array([np.cos(a), np.sin(a)]) * radius
        out.append(_flight(p, -p * (radius + 12) / radius, 10.0, 8.0, f"r{k:02d}", rng))
    return out


def fleet(n: int, rng: np.random.Generator, spacing_m: float = 12.0) -> list[Trajectory]:
    pads, dests = pads_and_spots(n, rng, spacing_m)
    return [_flight(pads[k], dests[k], rng.uniform(10, 40), rng.uniform(6, 10), f"f{k:04d}",
                    rng) for k in range(n)]


def scene(name: str, rng: np.random.Generator) -> list[Trajectory]:
    n = int(name.lstrip("ringflet"))
    return ring(n, rng) if name.startswith("ring") else fleet(n, rng)


def run_plan(files: list[Path], out: Path, planner: str) -> dict:
    """``gcs plan`` in a child: exit code, wall and CPU seconds, the stage times it printed."""
    cmd = [str(GCS), "plan", *map(str, files), "--out", str(out), "--planner", planner,
           "--timings", "--quiet"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stdout, stderr = proc.communicate()
    wall = time.perf_counter() - t0
    found = re.findall(r"^timing: (\w+)\s+([\d.]+) s wall\s+([\d.]+) s cpu", stderr, re.M)
    return {"rc": proc.returncode, "wall_s": wall, "stderr": stderr, "stdout": stdout,
            "stages": {name: float(w) for name, w, _ in found},
            "stages_cpu": {name: float(c) for name, _, c in found}}


def _cpu_children_s() -> float:
    ru = os.times()
    return ru.children_user + ru.children_system


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", metavar="DIR", help="write the recordings and plans here")
    ap.add_argument("--cpu", action="store_true",
                    help="show each stage's CPU time instead of its wall time (steadier on a "
                    "shared machine; the goals are still judged on wall time)")
    args = ap.parse_args()
    if not GCS.exists():
        sys.exit(f"{GCS} is missing: install the worktree first (./scripts/test sets it up)")
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"on {os.cpu_count()} cores")
    head = " ".join(f"{s:>7}" for s in ("start", *STAGES))
    print(f"{'scene':<10} {'planner':<9} {'rc':>3} {'wall s':>7} {'cpu s':>7} {head}  goal")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep or tmp)
        for name in args.scenes:
            rng = np.random.default_rng(args.seed)
            folder = root / name
            folder.mkdir(parents=True, exist_ok=True)
            files = [write_track_csv(folder / f"{tr.name}.csv", tr) for tr in scene(name, rng)]
            for planner in ("priority", "delay"):
                c0 = _cpu_children_s()
                r = run_plan(files, root / f"{name}-{planner}", planner)
                cpu = _cpu_children_s() - c0
                st = r["stages"]
                start = r["wall_s"] - sum(st.values())
                if args.cpu:
                    st, start = r["stages_cpu"], cpu - sum(r["stages_cpu"].values())
                cells = " ".join(f"{v:>7.2f}" if v is not None else f"{'-':>7}"
                                 for v in (start, *(st.get(s) for s in STAGES)))
                goal = ""
                if planner == "priority" and r["rc"] not in (0, 1):
                    goal = "failed: no goal met"
                elif planner == "priority":
                    ok = r["wall_s"] <= GOALS_S[name]
                    goal = f"<= {GOALS_S[name]:g} s {'ok' if ok else 'MISSED'}"
                    if name in PLAN_GOALS_S:
                        ok = r["stages"].get("plan", np.inf) <= PLAN_GOALS_S[name]
                        goal += f"; plan <= {PLAN_GOALS_S[name]:g} s {'ok' if ok else 'MISSED'}"
                print(f"{name:<10} {planner:<9} {r['rc']:>3} {r['wall_s']:>7.2f} {cpu:>7.2f} "
                      f"{cells}  {goal}", flush=True)
                if r["rc"] not in (0, 1):
                    last = (r["stderr"].strip().splitlines() or ["?"])[-1]
                    print(f"{'':<10} {planner:<9} failed: {last}")
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
