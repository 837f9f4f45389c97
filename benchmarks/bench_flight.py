"""Flight fidelity: how closely the vehicles fly a deconflicted plan, per scenario and mode.

Each case is written as recorded flights (track CSVs) and planned exactly as ``gcs plan`` does
by default (:func:`gcs.app.plan.plan_files`: the priority planner with the flavour's vehicle
profile, its margins and timing tolerance), the plan folder is read back as ``gcs fly`` reads it
(:func:`gcs.export.load.load_plan_dir`: the timed missions ``gcs plan`` wrote), then flown by
:class:`gcs.fly.fly.Flight` on in-process simulated vehicles (the simulator's autopilot,
``tests/fly/inprocess.py``) in virtual time, with 3 m/s wind and 1 m/s gusts, the monitor only
logging. Per case and autopilot flavour and execution mode (``trajectory`` / ``mission``):

- ``min_norm``: closest truth approach of any pair as a fraction of the cylinder
  (max(d_h / H, d_v / V), >= 1.0 = never inside);
- 4D error: distance between the true position and the plan's position at the plan's clock
  (p50 / p95 / max, metres, while airborne between the common start and the plan's end);
- timing error: the conformance timing error (median |err| / max |err|, seconds);
- alerts (warning or critical) and actions;
- ``pace s``: how much the fleet pace slowed the plan clock (``flight.json``'s
  ``pace.slow_down_s``, :mod:`gcs.fly.pace`); ``rel95``: p95 of the spread of the timing
  errors (truth against each plan) of the vehicles whose plans are airborne at the same
  instant (s), the relative timing the plan's tolerance bounds.

Goals: min_norm >= 1.0 everywhere; 4D p95 <= 1 m (trajectory), <= 3 m (mission); no warning or
critical alert on a conforming flight.

Run: ``.venv/bin/python benchmarks/bench_flight.py [--cases NAME,...] [--quick]
[--flavours px4,ardupilot] [--modes trajectory,mission] [--pace auto|off]
[--pace-max-rate R] [--gps-noise-m M]``
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gcs.app.plan import plan_files
from gcs.core.clock import run_virtual
from gcs.core.limits import AIRBORNE_FRACTION, TAKEOFF_ALT_M, Separation
from gcs.core.trackcsv import write_track_csv
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.export.load import load_plan_dir
from gcs.fly.conformance import conformance
from gcs.fly.fleet import LinkFleet
from gcs.fly.fly import Flight
from gcs.fly.options import FlyOptions
from gcs.fly.separation import Level

# The in-process simulated vehicle lives with the tests that use it.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.fly.inprocess import homes_of, sim_links

HOME = (47.3977, 8.5456, 488.0)
ORIGIN = GeodeticOrigin(*HOME)
H, V = 5.0, 2.0
LOG_ONLY = {Level.ADVISORY: "log", Level.WARNING: "log", Level.CRITICAL: "log"}
WIND = (3.0, 0.0, 0.0)
GUST_M_S = 1.0


def _line(name, p0, p1, *, t_up=3.0, t_leg=None, speed=4.0, alt=6.0, hover_s=0.0, t_down=3.0):
    """A recorded-like flight: take off at ``p0``, (hover,) fly to ``p1``, land there."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = float(np.linalg.norm(p1 - p0))
    t_leg = t_leg or d / speed
    pts = [(*p0, 0.0), (*p0, alt)]
    ts = [0.0, t_up]
    if hover_s:
        pts.append((*p0, alt))
        ts.append(t_up + hover_s)
    pts.append((*p1, alt))
    ts.append(ts[-1] + t_leg)
    # it lands where it ends: a recording that stops in the air would leave the vehicle hovering
    pts.append((*p1, 0.0))
    ts.append(ts[-1] + t_down)
    return Trajectory(np.array(ts), np.array(pts), ORIGIN, name)


def cases() -> dict[str, list[Trajectory]]:
    return {
        # two recorded-like flights crossing at right angles at the same time and height
        "paper_crossing": [_line("a", (-30, 0), (30, 0)), _line("b", (0, -30), (0, 30))],
        "head_on": [_line("a", (-30, 0), (30, 0)), _line("b", (30, 1), (-30, 1))],
        "overtake": [_line("a", (-30, 0), (30, 0), speed=2.0),
                     _line("b", (-40, 0.5), (40, 0.5), speed=5.0)],
        "hover_while_pass": [_line("a", (0, 0), (0, 0.01), t_leg=20.0),
                             _line("b", (-30, 0.5), (30, 0.5))],
        "two_pads_crossing": [_line("a1", (-30, 0), (30, 0)), _line("a2", (-30, 8), (30, 8)),
                              _line("b1", (0, -30), (0, 30)), _line("b2", (8, -30), (8, 30))],
        "pad_fleet_10": [_line(f"p{k}", (-25, 6 * k), (25, 6 * (9 - k))) for k in range(10)],
    }


def _bundle(tracks, autopilot: str):
    """Plan ``tracks`` as ``gcs plan`` does by default and read the folder back as ``gcs fly``."""
    with tempfile.TemporaryDirectory(prefix="bench-flight-") as tmp:
        flights = [f"{t.name}={write_track_csv(Path(tmp) / f'{t.name}.csv', t)}" for t in tracks]
        out = Path(tmp) / "plan"
        outcome = plan_files(flights, out, separation=Separation(H, V),
                             vehicle_profile=autopilot)
        return load_plan_dir(out), outcome.conflict_free


def _airborne_windows(plans) -> list[tuple[float, float]]:
    """Per plan, (first, last) plan time it is airborne, s (an empty window if never)."""
    windows = []
    for tr in plans:
        up = np.flatnonzero(tr.enu_m[:, 2] >= AIRBORNE_FRACTION * TAKEOFF_ALT_M)
        windows.append((tr.t_s[up[0]], tr.t_s[up[-1]]) if up.size else (np.inf, -np.inf))
    return windows


def _relative_timing_p95(samples, plans) -> float:
    """p95 over truth samples of the spread (max - min) of the timing errors (truth against
    each plan, :func:`gcs.fly.conformance.conformance`) of the vehicles whose plan is airborne
    then, s: the relative timing the plan's tolerance bounds (0 with fewer than two)."""
    windows = _airborne_windows(plans)
    spread = []
    for plan_t, p, air in samples[::5]:  # 4 Hz of the 20 Hz truth
        errs = [conformance(tr, p[k], plan_t[k]).timing_error_s
                for k, tr in enumerate(plans)
                if air[k] and windows[k][0] <= plan_t[k] <= windows[k][1]]
        if len(errs) > 1:
            spread.append(max(errs) - min(errs))
    return float(np.percentile(spread, 95)) if spread else 0.0


def fly_case(tracks, autopilot: str, follow: str, seed: int = 0, pace: str = "auto",
             gps_noise_m: float = 0.0, log: list | None = None,
             pace_max_rate: float = 1.0) -> dict:
    bundle, conflict_free = _bundle(tracks, autopilot)
    samples: list[tuple[float, np.ndarray]] = []

    async def main():
        links = sim_links(homes_of(bundle), autopilot, seed=seed, wind_enu_m_s=WIND,
                          gust_std_m_s=GUST_M_S, gps_noise_m=gps_noise_m)
        async with LinkFleet(links) as fleet:
            def truth():
                p = np.array([x.true_enu(bundle.origin) for x in links])
                flight_ref = flight_holder[0]
                clock = flight_ref.ctx.clock
                if clock.started:
                    plan_t = np.array([clock.plan_time_s(k) for k in range(len(links))])
                    samples.append((plan_t, p, np.array([x.ap.vehicle.in_air for x in links])))
                return p

            flight_holder: list[Flight] = []
            flight = Flight(fleet, bundle, FlyOptions(follow=follow, actions=LOG_ONLY, pace=pace,
                                                   pace_max_rate=pace_max_rate),
                            truth=truth)
            flight_holder.append(flight)
            return await flight.run()

    r = run_virtual(main)
    if log is not None:
        log.extend(r.log)
    plans = [pv.track for pv in bundle.vehicles]
    errs = []
    windows = _airborne_windows(plans)
    for plan_t, p, air in samples:
        for k, tr in enumerate(plans):
            if air[k] and windows[k][0] <= plan_t[k] <= windows[k][1]:
                errs.append(float(np.linalg.norm(p[k] - tr.position_at(plan_t[k]))))
    e = np.array(errs) if errs else np.array([np.nan])
    timing = np.concatenate([np.abs([x[1] for x in v.timing_error_s]) for v in r.vehicles])
    norms = [p["min_normalised_separation"] for p in (r.truth_pairs or [])
             if p["min_normalised_separation"] is not None]
    return {
        "planned_free": conflict_free, "completed": r.completed,
        "min_norm": min(norms) if norms else float("inf"),
        "p50": float(np.percentile(e, 50)), "p95": float(np.percentile(e, 95)),
        "max": float(e.max()),
        "timing_med": float(np.median(timing)), "timing_max": float(timing.max()),
        "alerts": sum(1 for x in r.log if x["kind"] == "alert"
                      and x["level"] in ("warning", "critical")),
        "actions": sum(1 for x in r.log if x["kind"] == "action"),
        "pace_s": (r.pace or {}).get("slow_down_s") or 0.0,
        "rel_p95": _relative_timing_p95(samples, plans),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", help="comma-separated case names (default: all)")
    ap.add_argument("--quick", action="store_true", help="PX4 only")
    ap.add_argument("--flavours", default="px4,ardupilot", help="autopilot flavours")
    ap.add_argument("--modes", default="trajectory,mission", help="execution modes")
    ap.add_argument("--pace", choices=("auto", "off"), default="auto",
                    help="the fleet pace of gcs fly (off: the plan clock never waits)")
    ap.add_argument("--pace-max-rate", type=float, default=1.0,
                    help="fastest rate at which the pace gives slow-down back (1: never)")
    ap.add_argument("--gps-noise-m", type=float, default=0.0,
                    help="reported-position noise of the simulated vehicles, std (m)")
    args = ap.parse_args(argv)
    all_cases = cases()
    names = args.cases.split(",") if args.cases else list(all_cases)
    flavours = ["px4"] if args.quick else args.flavours.split(",")
    print(f"{'case':<18} {'ap':<9} {'mode':<10} {'free':>4} {'done':>4} {'min_norm':>8} "
          f"{'4D p50':>7} {'p95':>6} {'max':>6} {'|dt| med':>8} {'max':>5} {'alerts':>6} "
          f"{'acts':>4} {'pace s':>6} {'rel95':>5} {'wall s':>6}")
    for name in names:
        for flav in flavours:
            for follow in args.modes.split(","):
                t0 = time.perf_counter()
                m = fly_case(all_cases[name], flav, follow, pace=args.pace,
                             gps_noise_m=args.gps_noise_m, pace_max_rate=args.pace_max_rate)
                print(f"{name:<18} {flav:<9} {follow:<10} {m['planned_free']!s:>4.4} "
                      f"{m['completed']!s:>4.4} {m['min_norm']:>8.2f} {m['p50']:>7.2f} "
                      f"{m['p95']:>6.2f} {m['max']:>6.2f} {m['timing_med']:>8.2f} "
                      f"{m['timing_max']:>5.1f} {m['alerts']:>6} {m['actions']:>4} "
                      f"{m['pace_s']:>6.1f} {m['rel_p95']:>5.2f} "
                      f"{time.perf_counter() - t0:>6.1f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
