"""Benchmark: exact conflict detection and planning vs a plain numpy all-pairs sampled check.

Scenes: N trajectories of 10 minutes (a waypoint every 8-20 s, 4-10 m/s, 10-60 m up) over an
area that grows with N so the traffic density stays the same. For each N the run measures

- the baseline: positions sampled every 1 s, all N x N pairs tested against the cylinder at every
  sample in numpy (what one writes first; it also misses conflicts shorter than the sample step);
- ``gcs.deconflict.detect(..., near_m=0)``: the exact check over continuous time
  (slab sweep + sort-and-sweep broad phase + vectorised CPA narrow phase);
- for N <= 100, ``gcs.deconflict.plan``: the whole planner including its final exact check.

and prints times and the ratio to the baseline measured in the same run. Goal: N = 1000 checked
exactly in < 2 s and >= 20x faster than the baseline.

Usage: ``.venv/bin/python benchmarks/bench_deconflict.py [--sizes 10 100 1000] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.deconflict import detect, plan

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
H_M, V_M = 5.0, 2.0
DURATION_S = 600.0


def scene(n: int, rng: np.random.Generator) -> list[Trajectory]:
    side = 120.0 * np.sqrt(n)  # constant density: about one vehicle per 120 m x 120 m
    out = []
    for k in range(n):
        t, p = [0.0], [np.append(rng.uniform(0, side, 2), 0.0)]
        t.append(5.0)
        p.append(np.append(p[0][:2], rng.uniform(10, 60)))
        while t[-1] < DURATION_S - 10:
            dt = rng.uniform(8, 20)
            step = rng.normal(0, 1, 2)
            step *= rng.uniform(4, 10) * dt / np.linalg.norm(step)
            xy = np.clip(p[-1][:2] + step, 0, side)
            t.append(min(t[-1] + dt, DURATION_S - 5))
            p.append(np.append(xy, np.clip(p[-1][2] + rng.normal(0, 3), 10, 60)))
        t.append(DURATION_S)
        p.append(np.append(p[-1][:2], 0.0))
        out.append(Trajectory(np.array(t), np.array(p), ORIGIN, f"v{k}"))
    return out


def sampled_all_pairs(tracks: list[Trajectory], dt_s: float = 1.0) -> int:
    """Baseline: number of (pair, sample) conflicts at ``dt_s`` sampling, all pairs each time."""
    ts = np.arange(0.0, DURATION_S + 1e-9, dt_s)
    pos = np.stack([tr.position_at(ts) for tr in tracks], axis=1)  # (T, N, 3)
    hits = 0
    iu = np.triu_indices(len(tracks), 1)
    for k in range(ts.size):
        p = pos[k]
        d = p[:, None, :] - p[None, :, :]
        inside = (d[..., 0] ** 2 + d[..., 1] ** 2 < H_M**2) & (np.abs(d[..., 2]) < V_M)
        hits += int(inside[iu].sum())
    return hits


def best_of(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--plan-sizes", type=int, nargs="+", default=[10, 100])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    print(f"{'N':>6} {'points':>8} {'baseline s':>11} {'exact s':>9} {'ratio':>7} "
          f"{'pairs->narrow':>14} {'windows':>8} {'missed at 1 s':>14}")
    scenes = {}
    for n in args.sizes:
        tracks = scene(n, rng)
        scenes[n] = tracks
        tb, _ = best_of(lambda tracks=tracks: sampled_all_pairs(tracks), 1 if n >= 1000 else
                           args.repeat)
        te, det = best_of(lambda tracks=tracks: detect(tracks, separation_h_m=H_M,
                                                       separation_v_m=V_M, near_m=0.0),
                          args.repeat)
        ws = [w for p in det.conflicts for w in p.windows]
        # windows the 1 s sampling cannot see: no sample instant strictly inside them
        missed = sum(1 for w in ws if np.floor(w.start_s) + 1 >= w.end_s)
        print(f"{n:>6} {sum(len(t) for t in tracks):>8} {tb:>11.3f} {te:>9.3f} {tb / te:>6.1f}x "
              f"{det.candidate_pairs:>14} {len(ws):>8} {missed:>14}")
    print()
    print(f"{'N':>6} {'baseline s':>11} {'plan s':>9} {'plan/baseline':>14} "
          f"{'before':>7} {'after':>6} {'manoeuvres':>11} {'verdict':>16}")
    for n in args.plan_sizes:
        tracks = scenes.get(n) or scene(n, rng)
        tb, _ = best_of(lambda tracks=tracks: sampled_all_pairs(tracks), args.repeat)
        tp, res = best_of(lambda tracks=tracks: plan(tracks, separation_h_m=H_M,
                                                     separation_v_m=V_M), 1)
        before = sum(len(p.windows) for p in res.before.conflicts)
        after = sum(len(p.windows) for p in res.after.conflicts)
        verdict = "conflict-free" if res.conflict_free else "conflicts remain"
        print(f"{n:>6} {tb:>11.3f} {tp:>9.3f} {tp / tb:>13.1f}x {before:>7} {after:>6} "
              f"{len(res.manoeuvres):>11} {verdict:>16}")


if __name__ == "__main__":
    main()
