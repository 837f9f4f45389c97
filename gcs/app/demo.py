"""``gcs demo``: the whole workflow on simulated vehicles, in a few minutes.

1. start simulated vehicles (``gcs.sim.SimFleet``, sped up) at the example flights' homes;
2. fly each example route with the scripted pilot while recording (``DIR/recordings``);
3. plan the recordings conflict-free (:func:`gcs.app.plan.plan_files` -> ``DIR/plan``);
4. restart the vehicles at the plan's homes, upload, take off, common start, fly with the live
   monitor, land;
5. write the flight report (``DIR/flight.json``, ``DIR/flight.png``) with flown separation from
   telemetry and from the simulator's ground truth.

The example is the paper's experiment: two UAVs whose flights cross twice. When ``missions/``
holds recorded example flights, their shapes are flown; otherwise a built-in pair of routes
that cross twice is.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gcs.app.plan import plan_files
from gcs.core.trajectory import GeodeticOrigin, enu_to_geodetic, geodetic_to_enu
from gcs.export.load import load_plan_dir
from gcs.fly.fleet import Fleet
from gcs.fly.fly import fly_plan
from gcs.fly.options import FlyOptions
from gcs.fly.pilot import PilotStyle, fly_route, route_from_track
from gcs.fly.recorder import Recording
from gcs.fly.report import write_report
from gcs.fly.view import LiveView, Progress
from gcs.record import read_track
from gcs.revise.revision import revise
from gcs.sim import SimFleet

log = logging.getLogger(__name__)

#: Built-in example: A flies north; B weaves across A's line twice (metres from each home).
HOME = (47.397742, 8.545594, 488.0)
BUILTIN_HOMES_ENU = [(0.0, 0.0, 0.0), (10.0, 0.0, 0.0)]
BUILTIN_ROUTES = [
    np.array([(0.0, 0.0, 5.0), (0.0, 14.0, 5.0), (0.0, 30.0, 5.0)]),
    np.array([(0.0, 0.0, 5.0), (-20.0, 14.0, 5.0), (0.0, 30.0, 5.0)]),
]
BUILTIN_SPEEDS_M_S = [2.0, 3.0]


Example = tuple[list[str], list[tuple[float, float, float]], list[np.ndarray], list[float], str]


def _example_flights() -> Example:
    """(names, homes (lat, lon, alt), routes ENU, speeds, source) of the example to fly."""
    missions = Path(__file__).resolve().parents[2] / "missions"
    files: list[Path] = []
    for folder in [missions / "paper-crossing", missions, *sorted(missions.glob("*/"))]:
        found = sorted(p for p in folder.glob("*.csv") if not p.name.endswith(".trajectory.csv"))
        if len(found) >= 2:
            files = found
            break
    if len(files) >= 2:
        try:
            # Fly the shape of the revised flight: the raw one carries the recording's GPS noise.
            tracks = [revise(read_track(p)).track for p in files[:2]]
            names = [t.name for t in tracks]
            homes = [(float(la[0]), float(lo[0]), float(al[0]))
                     for la, lo, al in (t.geodetic() for t in tracks)]
            routes = [route_from_track(t) for t in tracks]
            speeds = []
            for t in tracks:
                d = np.linalg.norm(np.diff(np.asarray(t.enu_m), axis=0), axis=1).sum()
                speeds.append(float(np.clip(d / max(t.duration_s, 1e-6), 1.0, 5.0)))
            return names, homes, routes, speeds, str(files[0].parent.relative_to(missions.parent))
        except Exception as e:  # the example folder is someone else's: fall back, say why
            log.warning("demo: cannot use missions/ (%s); flying the built-in example", e)
    origin = GeodeticOrigin(*HOME)
    homes = []
    for enu in BUILTIN_HOMES_ENU:
        lat, lon, alt = enu_to_geodetic(np.array(enu), origin)
        homes.append((float(lat), float(lon), float(alt)))
    return ["uav1", "uav2"], homes, BUILTIN_ROUTES, BUILTIN_SPEEDS_M_S, "built-in"


def truth_sampler(sim: SimFleet, origin: GeodeticOrigin) -> Callable[[], np.ndarray]:
    """Callable returning the simulated vehicles' true ENU positions in ``origin``'s frame."""

    def sample() -> np.ndarray:
        states = [v.true_state() for v in sim.vehicles]
        return geodetic_to_enu(np.array([s.lat_deg for s in states]),
                               np.array([s.lon_deg for s in states]),
                               np.array([s.alt_m for s in states]), origin)

    return sample


async def run_demo(out_dir: Path, *, speedup: float = 3.0, base_port: int = 14640,
                   quiet: bool = False) -> int:
    t_wall0 = time.monotonic()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)  # noqa: ASYNC240 - once, before anything runs
    say = Progress()
    names, homes, routes, speeds, source = _example_flights()
    n = len(names)
    say(f"demo: {n} vehicles, example from {source}, simulator speedup {speedup:g}x, "
        f"output in {out}")

    # ---- 1-2: pilot + record ----------------------------------------------------------------
    rec_dir = out / "recordings"
    rec = Recording(rec_dir)
    async with SimFleet(n, homes=homes, base_port=base_port, speedup=speedup, seed=1) as sim:
        async with Fleet(sim.endpoints, names=names, time_scale=speedup, raw_sink=rec.raw_sink,
                         progress=say) as fleet:
            rec.attach(fleet)
            say("recording: the scripted pilots fly the example routes")
            try:
                async with asyncio.TaskGroup() as tg:
                    for k, link in enumerate(fleet.links):
                        tg.create_task(fly_route(
                            link, routes[k], sleep=fleet.sleep,
                            style=PilotStyle(speed_m_s=speeds[k]),
                            rng=np.random.default_rng(10 + k),
                            rate_hz=min(20.0, 50.0 / speedup), timeout_s=300.0))
                    tg.create_task(rec.run(fleet, progress=say))
            finally:
                rec.close()
    csvs = [rec_dir / f"{nm}.csv" for nm in names]
    say("recorded: " + ", ".join(f"{r.path.name} ({r.rows} rows)" for r in rec.recorders))

    # ---- 3: plan ------------------------------------------------------------------------
    plan_dir = out / "plan"
    outcome = plan_files(csvs, plan_dir)
    say(f"planned: conflict-free = {outcome.conflict_free} -> {plan_dir}")
    bundle = load_plan_dir(plan_dir)

    # ---- 4: fly the plan ------------------------------------------------------------------
    plan_homes = []
    for pv in bundle.vehicles:
        lat, lon, alt = pv.track.geodetic()
        plan_homes.append((float(lat[0]), float(lon[0]), float(alt[0])))
    origin = bundle.vehicles[0].track.origin
    truth_dir = out / "truth"
    async with SimFleet(n, homes=plan_homes, base_port=base_port, speedup=speedup,
                        truth_dir=truth_dir, seed=2) as sim:
        async with Fleet(sim.endpoints, names=[pv.name for pv in bundle.vehicles],
                         time_scale=speedup, progress=say) as fleet:
            result = await fly_plan(fleet, bundle, FlyOptions(), progress=say,
                                    on_tick=LiveView(quiet=quiet),
                                    truth=truth_sampler(sim, origin))

    # ---- 5: report ----------------------------------------------------------------------
    j, p = write_report(result, out)
    rep = json.loads(j.read_text())
    for pr in rep["pairs_truth"] or rep["pairs_telemetry"]:
        say(f"flown {'-'.join(pr['pair'])}: min 3D {pr['min_distance_m']} m, "
            f"min horizontal {pr['min_distance_h_m']} m, normalised "
            f"{pr['min_normalised_separation']} ({rep['separation_basis']})")
    say(f"separation kept: {rep['separation_kept']}; alerts {len(rep['alerts'])}, actions "
        f"{len(rep['actions'])}; wrote {j}, {p}")
    say(f"demo finished in {time.monotonic() - t_wall0:.0f} s wall")
    return 0 if (result.completed and rep["separation_kept"]) else 1

