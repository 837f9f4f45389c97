"""Benchmark of the live separation monitor.

1. Tick cost of :func:`gcs.fly.separation.assess` (all pairs, look-ahead, levels) for 10, 100
   and 500 vehicles, against a plain per-pair Python loop doing the same maths
   (`tests/fly/pairloop.py`) measured in the same run. Goal: < 1 ms at 100.
2. Tick cost of the whole :class:`gcs.fly.monitor.Monitor` with the plans' intent
   (:class:`gcs.fly.intent.PlanIntent`: every vehicle fitted to its plan, conforming pairs
   judged along their plans) for 10, 30 and 100 vehicles flying a pad fleet, against the same
   monitor without intent (straight lines only) measured in the same run. Goal: < 10 ms at 30
   (the monitor ticks at most 25 times a wall second).
3. Telemetry-to-alert latency on the built-in simulator: two simulated vehicles are flown
   towards each other; for every monitor tick we take the time from the position update that
   woke it (MAVSDK callback in the GCS) to the finished assessment, and the time from the first
   position update showing a loss of separation within the critical look-ahead to the critical
   alert being raised.

Run: ``.venv/bin/python benchmarks/bench_monitor.py [--no-sim]``
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from gcs.fly.separation import Thresholds, assess

# The per-pair baseline lives with the tests that check the vectorised maths against it.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.fly.pairloop import assess_loop


def _scene(n: int, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # A dense field: ~20 m between neighbours, 10-30 m altitude, 3 m/s random headings.
    side = 20.0 * np.sqrt(n)
    p = rng.uniform(0, side, (n, 3))
    p[:, 2] = rng.uniform(10, 30, n)
    v = rng.normal(0, 3.0, (n, 3))
    v[:, 2] *= 0.2
    age = np.where(rng.random(n) < 0.02, 5.0, 0.1)
    return p, v, age


def bench_ticks() -> None:
    rng = np.random.default_rng(0)
    th = Thresholds()
    print("monitor tick cost (all pairs, look-ahead 20 s)")
    print(f"{'N':>5} {'pairs':>7} {'vectorised ms':>14} {'python loop ms':>15} {'ratio':>7}")
    for n in (10, 100, 500):
        p, v, age = _scene(n, rng)
        reps = 200 if n <= 100 else 10
        assess(p, v, age, th)
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            assess(p, v, age, th)
            times.append(time.perf_counter() - t0)
        vec = statistics.median(times)
        pl, vl, al = p.tolist(), v.tolist(), age.tolist()
        loops = []
        for _ in range(3 if n <= 100 else 1):
            t0 = time.perf_counter()
            assess_loop(pl, vl, al, th)
            loops.append(time.perf_counter() - t0)
        base = statistics.median(loops)
        print(f"{n:>5} {n * (n - 1) // 2:>7} {vec * 1e3:>14.3f} {base * 1e3:>15.3f} "
              f"{base / vec:>6.1f}x")


class _Link:
    """Just what the monitor reads of a link."""

    def __init__(self, name):
        from gcs.link import Telemetry, VehicleState

        self.name = name
        self.telemetry = Telemetry(VehicleState(link_alive=True, armed=True, in_air=True))


def bench_intent() -> None:
    from gcs.core.trajectory import GeodeticOrigin, Trajectory, enu_to_geodetic
    from gcs.fly.intent import PlanIntent
    from gcs.fly.monitor import Monitor
    from gcs.fly.separation import Level

    origin = GeodeticOrigin(47.0, 8.0, 500.0)
    th = Thresholds()
    log_only = {Level.ADVISORY: "log", Level.WARNING: "log", Level.CRITICAL: "log"}
    print("monitor tick with plan intent (pad fleet on its plans, 20 s look-ahead)")
    print(f"{'N':>5} {'with intent ms':>15} {'straight lines ms':>18} {'ratio':>7}")
    for n in (10, 30, 100):
        # pads 8 m apart in a row, each flying 60 m north-east then landing
        plans = []
        for k in range(n):
            x = 8.0 * k
            pts = [(x, 0, 0), (x, 0, 6), (x + 40, 40, 6), (x + 40, 40, 0)]
            plans.append(Trajectory([0.0, 3.0, 14.0, 18.0], np.array(pts), origin, f"v{k}"))
        t_now = 8.0  # all in level flight, side by side

        def clock(*_args, t=t_now):
            return t

        pos = np.array([p.position_at(t_now) for p in plans]) + 0.3
        vel = np.array([(p.position_at(t_now + 0.1) - p.position_at(t_now)) / 0.1 for p in plans])
        links = [_Link(p.name) for p in plans]
        lat, lon, alt = enu_to_geodetic(pos, origin)
        for k, link in enumerate(links):
            s = link.telemetry.state
            s.lat_deg, s.lon_deg, s.alt_amsl_m = float(lat[k]), float(lon[k]), float(alt[k])
            s.vel_ned_m_s = (float(vel[k, 1]), float(vel[k, 0]), -float(vel[k, 2]))
            s.last_position = 0.0
        costs = []
        for intent in (True, False):
            m = Monitor(links, origin, th, lambda stamp: 0.1, clock, policy=log_only)
            if intent:
                m.intent = PlanIntent(plans, plan_time_s=clock, held=lambda k: False,
                                      thresholds=th)
            m.tick()
            times = []
            for _ in range(50 if n <= 30 else 10):
                t0 = time.perf_counter()
                m.tick()
                times.append(time.perf_counter() - t0)
            costs.append(statistics.median(times))
        print(f"{n:>5} {costs[0] * 1e3:>15.2f} {costs[1] * 1e3:>18.2f} "
              f"{costs[0] / costs[1]:>6.1f}x")


async def bench_latency(speedup: float = 1.0) -> None:
    from gcs.fly.fleet import Fleet
    from gcs.fly.monitor import Monitor
    from gcs.fly.separation import Level
    from gcs.sim import SimFleet

    th = Thresholds()
    async with SimFleet(2, base_port=14940, spacing_m=60.0, speedup=speedup) as sim:
        async with Fleet(sim.endpoints, time_scale=speedup) as fleet:
            a, b = fleet.links
            for link in (a, b):
                await link.action.arm()
                await link.action.takeoff(5.0)
            sa, sb = a.telemetry.state, b.telemetry.state
            await fleet.wait_for(lambda: sa.in_air and sb.in_air and
                                 sa.rel_alt_m > 4.5 and sb.rel_alt_m > 4.5,
                                 what="airborne", timeout_s=60)
            lat0, lon0, alt0 = sa.lat_deg, sa.lon_deg, sa.alt_amsl_m
            from gcs.core.trajectory import GeodeticOrigin

            mon = Monitor([a, b], GeodeticOrigin(lat0, lon0, alt0), th, fleet.age_s,
                          fleet.now_s, policy={})
            lat_ticks: list[float] = []
            alert_at: list[float] = []
            first_seen: list[float] = []

            def on_tick(asm):
                newest = max(sa.last_position, sb.last_position)
                lat_ticks.append(time.monotonic() - newest)
                if asm.worst == Level.CRITICAL and not alert_at:
                    alert_at.append(time.monotonic())

            def watch(_state):
                # the first position pair whose geometry is critical (computed independently)
                if first_seen:
                    return
                pos, vel, age, _active = mon.snapshot()
                asm = assess(pos, vel, age, th)
                if asm.worst == Level.CRITICAL:
                    first_seen.append(time.monotonic())

            a.telemetry.on_position(watch)
            b.telemetry.on_position(watch)
            task = asyncio.get_running_loop().create_task(mon.run(on_tick=on_tick))
            try:
                await b.action.goto(lat0, lon0, alt0)  # b flies at a
                await fleet.wait_for(lambda: bool(alert_at), what="critical alert",
                                     timeout_s=90)
                await asyncio.sleep(1.0)
            finally:
                task.cancel()
                await b.action.hold()
    lt = np.array(lat_ticks) * 1e3
    print(f"telemetry-to-assessment latency over {len(lt)} ticks: median {np.median(lt):.2f} ms,"
          f" p95 {np.percentile(lt, 95):.2f} ms, max {lt.max():.2f} ms")
    if first_seen and alert_at:
        print(f"first critical telemetry -> critical alert: "
              f"{(alert_at[0] - first_seen[0]) * 1e3:.2f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-sim", action="store_true", help="skip the simulator latency part")
    args = ap.parse_args()
    bench_ticks()
    bench_intent()
    if not args.no_sim:
        asyncio.run(bench_latency())


if __name__ == "__main__":
    main()
