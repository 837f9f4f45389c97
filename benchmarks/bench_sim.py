"""How far one simulator process goes: vehicles at 10 Hz telemetry, and speedup with 3 vehicles.

1. Fleet size: N vehicles at speedup 1 stream GLOBAL_POSITION_INT (and the rest of the default
   streams) to N ports; a separate receiver process counts the GLOBAL_POSITION_INT datagrams per
   port. A 10 Hz tick is *missed* when the message went out more than one interval late (the
   endpoint counts these) or never arrived. Goal: >= 50 vehicles with < 5 % missed ticks.
2. Speedup: 3 vehicles at increasing speedup; the simulated clock is wall x speedup by
   construction, so what can fail is keeping up: fleet ticks overrunning their 10 ms and streams
   sent late. Reported: the largest speedup with < 5 % late ticks.
3. Virtual time: N vehicles without sockets (``SimFleet(udp=False)``) hovering and flying a
   setpoint stream through their in-process links under ``VirtualTimeLoop``: simulated seconds
   per wall second, i.e. how much faster than real time in-process tests and benchmarks run.

Numbers are printed against the 1-vehicle / 1x baseline measured in the same run.
Run: ``.venv/bin/python benchmarks/bench_sim.py [--quick]``.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import socket
import time

from gcs.core.clock import run_virtual
from gcs.sim import SimFleet
from gcs.sim.fleet import TICK_S
from gcs.sim.ports import free_udp_base

GPI_ID = 33  # GLOBAL_POSITION_INT


def _receiver(base_port: int, count: int, ready, stop, out) -> None:
    """Count MAVLink 2 GLOBAL_POSITION_INT datagrams per port (separate process)."""
    import selectors

    sel = selectors.DefaultSelector()
    socks = []
    for i in range(count):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        s.bind(("127.0.0.1", base_port + i))
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, i)
        socks.append(s)
    counts = [0] * count
    ready.set()
    while not stop.is_set():
        for key, _ in sel.select(timeout=0.1):
            s = key.fileobj
            while True:
                try:
                    data = s.recv(2048)
                except BlockingIOError:
                    break
                if len(data) > 9 and data[0] == 0xFD:
                    if data[7] | data[8] << 8 | data[9] << 16 == GPI_ID:
                        counts[key.data] += 1
    out.put(counts)
    for s in socks:
        s.close()


async def run_fleet(count: int, speedup: float, seconds: float, *, receive: bool):
    base = free_udp_base(count)
    ctx = mp.get_context("spawn")
    ready, stop, out = ctx.Event(), ctx.Event(), ctx.Queue()
    proc = None
    if receive:
        proc = ctx.Process(target=_receiver, args=(base, count, ready, stop, out))
        proc.start()
        ready.wait(10)
    async with SimFleet(count, base_port=base, speedup=speedup, seed=0) as fleet:
        await asyncio.sleep(1.0)  # settle: first packets, caches
        sent0, late0 = fleet.stream_stats()
        gpi0 = [v.endpoint.stats.sent for v in fleet.vehicles]
        ticks0, lticks0 = fleet.ticks, fleet.late_ticks
        cpu0, wall0 = time.process_time(), time.monotonic()
        await asyncio.sleep(seconds)
        wall = time.monotonic() - wall0
        cpu = time.process_time() - cpu0
        sent, late = fleet.stream_stats()
        ticks, lticks = fleet.ticks - ticks0, fleet.late_ticks - lticks0
        del gpi0
    counts = None
    if proc is not None:
        stop.set()
        counts = out.get(timeout=10)
        proc.join(10)
    return dict(
        wall_s=wall,
        cpu_fraction=cpu / wall,
        stream_sent=sent - sent0,
        stream_late=late - late0,
        ticks=ticks,
        late_ticks=lticks,
        gpi_counts=counts,
    )


def missed_fraction(r, count: int, seconds_measured: float) -> tuple[float, float]:
    """(missed 10 Hz ticks as a fraction, delivered GLOBAL_POSITION_INT Hz per vehicle)."""
    expected = 10.0 * (r["wall_s"] + 1.0) * count  # receiver counted from before the settle
    delivered = sum(r["gpi_counts"])
    late = r["stream_late"] / max(r["stream_sent"], 1)
    lost = max(0.0, 1.0 - delivered / expected)
    return max(late, lost), delivered / count / (r["wall_s"] + 1.0)


async def virtual_fleet(count: int, sim_s: float) -> float:
    """Simulated seconds per wall second for ``count`` in-process vehicles (see 3.)."""
    async with SimFleet(count, udp=False, ready_after_s=0.5, spacing_m=20.0) as fleet:
        links = fleet.links()
        async with asyncio.TaskGroup() as tg:
            runs = [tg.create_task(x.run()) for x in links]
            await asyncio.sleep(1.0)
            wall0 = time.perf_counter()
            for x in links:
                await x.action.arm()
                await x.action.takeoff(5.0)
            await asyncio.sleep(5.0)
            for x in links:
                lat, lon, alt = x.telemetry.state.home or (0.0, 0.0, 0.0)
                await x.offboard.start((lat, lon, alt + 5.0), (0.0, 0.0, 0.0))
            t0 = fleet.sim_time_s()
            while fleet.sim_time_s() - t0 < sim_s:
                for x in links:  # a 10 Hz setpoint stream north at 3 m/s
                    t = fleet.sim_time_s() - t0
                    lat, lon, alt = x.telemetry.state.home or (0.0, 0.0, 0.0)
                    north_deg = 3.0 * t / 111_195.0  # metres north as degrees of latitude
                    await x.offboard.send((lat + north_deg, lon, alt + 5.0), (3.0, 0, 0))
                await asyncio.sleep(0.1)
            wall = time.perf_counter() - wall0
            for r in runs:
                r.cancel()
    return (fleet.sim_time_s() - 1.0) / wall


async def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs, fewer sizes")
    args = ap.parse_args()
    seconds = 2.0 if args.quick else 4.0
    sizes = [1, 25, 50, 100] if args.quick else [1, 10, 25, 50, 75, 100, 150]
    print(f"fleet size at 10 Hz telemetry, speedup 1, {seconds:.0f} s each "
          f"(tick {TICK_S * 1000:.0f} ms)")
    print(f"{'N':>5} {'GPI Hz/veh':>10} {'missed':>7} {'late ticks':>10} {'CPU':>6} "
          f"{'CPU/veh vs N=1':>15}")
    base_cpu = None
    best = 0
    for n in sizes:
        r = await run_fleet(n, 1.0, seconds, receive=True)
        missed, hz = missed_fraction(r, n, seconds)
        per_vehicle = r["cpu_fraction"] / n
        base_cpu = base_cpu or per_vehicle
        print(f"{n:>5} {hz:>10.2f} {missed:>7.1%} {r['late_ticks'] / max(r['ticks'], 1):>10.1%} "
              f"{r['cpu_fraction']:>6.0%} {per_vehicle / base_cpu:>15.2f}")
        if missed < 0.05:
            best = n
        else:
            break
    print(f"=> sustained with < 5 % missed ticks: {best} vehicles (goal >= 50)")

    print(f"\nspeedup with 3 vehicles, {seconds:.0f} s each")
    print(f"{'speedup':>8} {'late ticks':>10} {'late streams':>12} {'CPU':>6}")
    best_speedup = 0.0
    for k in ([1, 10, 50, 100] if args.quick else [1, 5, 10, 20, 50, 100, 200]):
        r = await run_fleet(3, float(k), seconds, receive=False)
        late_t = r["late_ticks"] / max(r["ticks"], 1)
        late_s = r["stream_late"] / max(r["stream_sent"], 1)
        print(f"{k:>8} {late_t:>10.1%} {late_s:>12.1%} {r['cpu_fraction']:>6.0%}")
        if max(late_t, late_s) < 0.05:
            best_speedup = k
        else:
            break
    print(f"=> speedup kept with 3 vehicles (< 5 % late): {best_speedup:g}x")

    sim_s = 30.0 if args.quick else 120.0
    print(f"\nvirtual time, in-process links, {sim_s:.0f} simulated s each")
    print(f"{'N':>5} {'sim s / wall s':>15}")
    for n in ([1, 10] if args.quick else [1, 2, 10, 25]):
        rate = await asyncio.to_thread(run_virtual, lambda n=n: virtual_fleet(n, sim_s))
        print(f"{n:>5} {rate:>15.0f}")


if __name__ == "__main__":
    asyncio.run(main())
