"""Benchmark: dense traffic, prioritised planning vs a delay-only prioritised baseline.

Scenes (PX4 multicopter profile, H = 5 m, V = 2 m, margins 2 m / 1 m, timing tolerance 1 s):

- ``ring N``: N pads on a circle, every vehicle climbs to 10 m and flies through the centre to
  the diametrically opposite point of a circle 12 m wider, all at the same time (N = 8, 16, 32);
- ``fleet N``: N pads drawn from a 12 m grid, each vehicle to a random free spot of the same
  grid at a random height of 10-40 m and 6-10 m/s (N = 100, 300, 1000).

Each scene is retimed once, then planned twice in the same run: ``gcs.deconflict.prioritised``
with every manoeuvre (the planner ``gcs plan`` uses) and with departure delays only (the
baseline). Both are verified with ``check_tolerant`` against H + margin and V + margin at every
relative offset within ±1 s (and against the exact cylinder). Printed per scene and method:
planning time (wall and CPU: the machine may be shared, CPU time is the steadier figure;
the load average is printed), verified or not, total added delay (sum over vehicles of how
much later each lands), path stretch (added distance), manoeuvre counts, and the ratios
new / baseline.

Goals: 100 % verified; ring 16 and fleet 100 in <= 2 s, fleet 1000 in <= 60 s; total added
delay at least 30 % below the baseline's. With headroom for a loaded 2-core machine the aim is
fleet 100 <= 1.2 CPU s and fleet 1000 <= 40 CPU s.

Usage: ``.venv/bin/python benchmarks/bench_plan_dense.py [--scenes ring8 ring16 ...]
[--seed 0]``
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter

import numpy as np

from gcs.core.profile import PX4
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.deconflict.candidates import path_length_m
from gcs.deconflict.dense import MARGIN_H_M, MARGIN_V_M, TIMING_TOLERANCE_S
from gcs.deconflict.prioritised import plan_prioritised
from gcs.deconflict.retime import retime_each
from gcs.deconflict.tolerance import check_tolerant

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
H_M, V_M = 5.0, 2.0
SCENES = ("ring8", "ring16", "ring32", "fleet100", "fleet300", "fleet1000")


def ring(n: int, alt_m: float = 10.0, speed_m_s: float = 10.0) -> list[Trajectory]:
    radius = max(60.0, n * 12.0 / (2 * np.pi))
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n
        p = np.array([np.cos(a), np.sin(a)]) * radius
        q = -p * (radius + 12) / radius
        t_cross = (2 * radius + 12) / speed_m_s
        rows = np.array([(0, *p, 0), (4, *p, alt_m), (4 + t_cross, *q, alt_m),
                         (8 + t_cross, *q, 0)], float)
        out.append(Trajectory(rows[:, 0], rows[:, 1:], ORIGIN, f"r{k:02d}"))
    return out


def pads_and_spots(n: int, rng: np.random.Generator,
                   spacing_m: float = 12.0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` pads and ``n`` landing spots, all different points of a square grid, (n, 2) m."""
    side = int(np.ceil(np.sqrt(2 * n)))
    xy = np.array([(i * spacing_m, j * spacing_m) for i in range(side) for j in range(side)])
    idx = rng.permutation(len(xy))[: 2 * n]
    return xy[idx[:n]], xy[idx[n:]]


def fleet(n: int, rng: np.random.Generator, spacing_m: float = 12.0) -> list[Trajectory]:
    pads, dests = pads_and_spots(n, rng, spacing_m)
    out = []
    for k in range(n):
        alt = rng.uniform(10, 40)
        t1 = alt / 2.0
        t2 = t1 + float(np.linalg.norm(dests[k] - pads[k])) / rng.uniform(6, 10)
        rows = np.array([(0, *pads[k], 0), (t1, *pads[k], alt), (t2, *dests[k], alt),
                         (t2 + alt, *dests[k], 0)], float)
        out.append(Trajectory(rows[:, 0], rows[:, 1:], ORIGIN, f"f{k:04d}"))
    return out


def scene(name: str, rng: np.random.Generator) -> list[Trajectory]:
    kind, n = name.rstrip("0123456789"), int(name.lstrip("ringflet"))
    return ring(n) if kind == "ring" else fleet(n, rng)


def run(tracks: list[Trajectory], method: str, base) -> dict:
    n = len(tracks)
    t0, c0 = time.perf_counter(), time.process_time()
    res = plan_prioritised(tracks, [PX4] * n, separation_h_m=H_M + MARGIN_H_M,
                           separation_v_m=V_M + MARGIN_V_M, tolerance_s=TIMING_TOLERANCE_S,
                           order=list(range(n)), method=method, base=base)
    t_plan, c_plan = time.perf_counter() - t0, time.process_time() - c0
    flown = [r.flown for r in res.retimed]
    margins = check_tolerant(flown, separation_h_m=H_M + MARGIN_H_M,
                             separation_v_m=V_M + MARGIN_V_M, tolerance_s=TIMING_TOLERANCE_S)
    exact = check_tolerant(flown, separation_h_m=H_M, separation_v_m=V_M,
                           tolerance_s=TIMING_TOLERANCE_S)
    t_check = time.perf_counter() - t0 - t_plan
    delay = sum(r.flown.end_s - b.flown.end_s for r, b in zip(res.retimed, base, strict=True))
    stretch = sum(max(path_length_m(r.flown) - path_length_m(b.flown), 0.0)
                  for r, b in zip(res.retimed, base, strict=True))
    kinds = Counter(c.kind for c in res.choices if c.kind != "none")
    return {"plan_s": t_plan, "cpu_s": c_plan, "check_s": t_check,
            "verified": margins.conflict_free, "exact": exact.conflict_free,
            "worst": margins.min_ratio, "delay_s": delay,
            "stretch_m": stretch, "kinds": dict(kinds), "moved": sum(kinds.values())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"H = {H_M} m, V = {V_M} m, margins {MARGIN_H_M} / {MARGIN_V_M} m, "
          f"timing tolerance ±{TIMING_TOLERANCE_S} s, PX4 profile; baseline: delay-only")
    print(f"load (1-min average) at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'scene':<10} {'method':<9} {'plan s':>7} {'cpu s':>7} {'check s':>8} {'verified':>9} "
          f"{'worst':>6} {'delay s':>8} {'stretch m':>10} {'moved':>6}  manoeuvres")
    for name in args.scenes:
        rng = np.random.default_rng(args.seed)
        tracks = scene(name, rng)
        t0 = time.perf_counter()
        base = retime_each(tracks, [PX4] * len(tracks))
        t_retime = time.perf_counter() - t0
        rows = {m: run(tracks, m, base) for m in ("full", "delay")}
        for m, r in rows.items():
            print(f"{name:<10} {m:<9} {r['plan_s']:>7.2f} {r['cpu_s']:>7.2f} {r['check_s']:>8.2f} "
                  f"{'yes' if r['verified'] and r['exact'] else 'NO':>9} {r['worst']:>6.3f} "
                  f"{r['delay_s']:>8.1f} {r['stretch_m']:>10.0f} {r['moved']:>6}  "
                  f"{', '.join(f'{k} {v}' for k, v in sorted(r['kinds'].items()))}")
        f, d = rows["full"], rows["delay"]
        ratio = f["delay_s"] / d["delay_s"] if d["delay_s"] > 0 else float("nan")
        print(f"{name:<10} {'ratio':<9} {f['plan_s'] / max(d['plan_s'], 1e-9):>7.2f} "
              f"{f['cpu_s'] / max(d['cpu_s'], 1e-9):>7.2f} {'':>8} {'':>9} {'':>6} "
              f"{ratio:>8.2f}   (delay {100 * (1 - ratio):.0f} % below "
              f"the baseline; retime {t_retime:.2f} s)")


if __name__ == "__main__":
    main()
