"""How fast is revision? Noisy 3D tracks of 1e4, 1e5 and 1e6 points against two baselines.

Run: ``.venv/bin/python benchmarks/bench_revise.py`` (needs the ``bench`` extra).

Baselines, timed in the same run on the same noisy track (the recording a revision starts from):

* ``rdp`` -- the pure-Python Ramer-Douglas-Peucker package, on the 3D points. It is slow enough
  that it is timed on 2,500 and 5,000 points first, then on 1e4 (the goal's size) and on bigger
  sizes only while the run is predicted (from its own fitted growth exponent) to take under
  ``--rdp-budget-s``; beyond that its time is *extrapolated* with that exponent, and the output
  says so.
* ``simplification`` -- Rust-backed Douglas-Peucker, on the 2D (east, north) projection (it is
  2D only).

Goals: >= 100x faster than rdp at 1e4 points, within 2x of simplification at 1e6 points, and
roughly linear growth (the fitted exponent of time against size is printed).

Timings are the best of five runs (three at 1e6) with ``time.perf_counter``. Two figures are
given for gcs: the whole revision (spike gate + smoothing + SED Douglas-Peucker) and its
Douglas-Peucker step alone (spatial 3D distance, as the baselines use), both on the noisy track.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gcs.record.synthetic import noisy_recording, waypoint_track
from gcs.revise import douglas_peucker, revise

SIZES = (10_000, 100_000, 1_000_000)
TOLERANCE_M = 1.0


def noisy_track(n: int, seed: int = 0):
    """A 10 Hz noisy recording of about ``n`` samples: random legs of 50-150 m at 5 m/s."""
    rng = np.random.default_rng(seed)
    legs = int(n / 10 * 5.0 / 100.0 * 1.3) + 2  # enough legs to last n samples
    heading = np.cumsum(rng.uniform(-2.0, 2.0, legs))
    step = rng.uniform(50, 150, legs)[:, None] * np.column_stack(
        [np.sin(heading), np.cos(heading), rng.uniform(-0.05, 0.05, legs)]
    )
    wp = np.vstack([[0.0, 0.0, 20.0], 20.0 + np.cumsum(step, axis=0) * [1, 1, 0]])
    wp[:, 2] = 20.0 + np.cumsum(np.r_[0.0, step[:, 2]])
    truth = waypoint_track(wp, speed_m_s=5.0, rate_hz=10.0)
    truth = truth.replace(t_s=truth.t_s[:n], enu_m=truth.enu_m[:n])
    return noisy_recording(truth, rng=rng)


def best_s(repeat: int, fn, *args, **kwargs) -> float:
    """Shortest wall time of ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args, **kwargs)
        times.append(time.perf_counter() - t0)
    return min(times)


def exponent(sizes, times) -> float:
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rdp-budget-s", type=float, default=120.0,
                    help="longest predicted rdp run that is actually timed, s")
    args = ap.parse_args()
    from rdp import rdp
    from simplification.cutil import simplify_coords_idx

    rows = []
    # rdp's own growth, measured on small tracks, predicts (and if need be stands in for) big runs
    rdp_sizes: list[int] = []
    rdp_times: list[float] = []
    for n in (2_500, 5_000):
        xyz = np.ascontiguousarray(noisy_track(n).enu_m)
        rdp_times.append(best_s(1, rdp, xyz, epsilon=TOLERANCE_M, algo="iter",
                                return_mask=True))
        rdp_sizes.append(n)
    for n in SIZES:
        track = noisy_track(n)
        xyz = np.ascontiguousarray(track.enu_m)
        xy = np.ascontiguousarray(xyz[:, :2])
        repeat = 5 if n <= 100_000 else 3
        t_rev = best_s(repeat, revise, track, tolerance_m=TOLERANCE_M)
        r = revise(track, tolerance_m=TOLERANCE_M)
        t_dp = best_s(repeat, douglas_peucker, track.t_s, xyz, tolerance_m=TOLERANCE_M,
                      mode="spatial")
        n_dp = len(douglas_peucker(track.t_s, xyz, tolerance_m=TOLERANCE_M, mode="spatial"))
        t_simp = best_s(repeat, simplify_coords_idx, xy, TOLERANCE_M)
        n_simp = len(simplify_coords_idx(xy, TOLERANCE_M))
        # rdp: run it only when the prediction from smaller sizes fits the budget
        predicted = rdp_times[-1] * (n / rdp_sizes[-1]) ** exponent(rdp_sizes, rdp_times)
        if n == SIZES[0] or predicted <= args.rdp_budget_s:  # the goal's size is always run
            t_rdp = best_s(1, rdp, xyz, epsilon=TOLERANCE_M, algo="iter", return_mask=True)
            rdp_sizes.append(n)
            rdp_times.append(t_rdp)
            rdp_note = "measured"
        else:
            t_rdp = predicted
            rdp_note = f"extrapolated (exponent {exponent(rdp_sizes, rdp_times):.2f})"
        rows.append(dict(n=n, t_rev=t_rev, t_dp=t_dp, t_simp=t_simp, t_rdp=t_rdp,
                         rdp_note=rdp_note, out=r.points_out, outliers=r.outliers_removed,
                         n_dp=n_dp, n_simp=n_simp))
        print(
            f"n={n:>9,}  revise {t_rev * 1e3:9.1f} ms ({r.points_out:,} points out, "
            f"{r.outliers_removed:,} outliers)  DP alone {t_dp * 1e3:9.1f} ms ({n_dp:,} kept)  "
            f"simplification-2D {t_simp * 1e3:9.1f} ms ({n_simp:,} kept)  "
            f"rdp-3D {t_rdp * 1e3:11.1f} ms [{rdp_note}]",
            flush=True,
        )

    print()
    print("ratios (baseline time / gcs time; > 1 means gcs is faster)")
    for row in rows:
        print(
            f"n={row['n']:>9,}  vs rdp: revise {row['t_rdp'] / row['t_rev']:8.1f}x, "
            f"DP {row['t_rdp'] / row['t_dp']:8.1f}x [{row['rdp_note']}]   "
            f"vs simplification: revise {row['t_simp'] / row['t_rev']:5.2f}x, "
            f"DP {row['t_simp'] / row['t_dp']:5.2f}x"
        )
    sizes = [row["n"] for row in rows]
    e_rev = exponent(sizes, [row["t_rev"] for row in rows])
    e_dp = exponent(sizes, [row["t_dp"] for row in rows])
    e_simp = exponent(sizes, [row["t_simp"] for row in rows])
    print(f"fitted growth exponent (time ~ n^k): revise k={e_rev:.2f}, DP alone k={e_dp:.2f}, "
          f"simplification k={e_simp:.2f}")
    print()
    small, big = rows[0], rows[-1]
    goals = [
        (f">= 100x faster than rdp at {small['n']:,}", small["t_rdp"] / small["t_rev"] >= 100,
         f"{small['t_rdp'] / small['t_rev']:.0f}x (whole revision)"),
        (f"within 2x of simplification at {big['n']:,}", big["t_rev"] <= 2 * big["t_simp"],
         f"revise takes {big['t_rev'] / big['t_simp']:.2f}x, DP alone "
         f"{big['t_dp'] / big['t_simp']:.2f}x simplification's time"),
        ("linear-ish growth (k <= 1.2)", e_rev <= 1.2, f"k = {e_rev:.2f}"),
    ]
    for name, ok, detail in goals:
        print(f"goal {name}: {'MET' if ok else 'NOT MET'} -- {detail}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
