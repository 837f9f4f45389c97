"""``gcs sim``: run simulated vehicles until Ctrl-C / SIGTERM.

Prints one line per vehicle (system id, the port a client listens on, home) and then runs; faults
can be scheduled from the command line with ``--fault`` (times in simulated seconds).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import signal
import sys
from dataclasses import dataclass
from pathlib import Path

from gcs.errors import InputError, SimError

FAULT_KINDS = (
    "link-silence", "gps-glitch", "reject-upload", "low-battery", "deny-mission-start",
)


@dataclass(frozen=True)
class FaultSpec:
    """A fault scheduled from the command line."""

    system_id: int
    kind: str
    at_s: float
    duration_s: float = 0.0
    offset_m: float = 0.0


def parse_fault(text: str) -> FaultSpec:
    """Parse ``SYSID:KIND:AT_S[:DURATION_S[:OFFSET_M]]``."""
    parts = text.split(":")
    try:
        if len(parts) < 3:
            raise ValueError
        sysid, kind, at_s = int(parts[0]), parts[1], float(parts[2])
        duration = float(parts[3]) if len(parts) > 3 else 10.0
        offset = float(parts[4]) if len(parts) > 4 else 20.0
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--fault {text!r}: expected SYSID:KIND:AT_S[:DURATION_S[:OFFSET_M]]"
        ) from None
    if kind not in FAULT_KINDS:
        raise argparse.ArgumentTypeError(f"--fault kind must be one of {', '.join(FAULT_KINDS)}")
    return FaultSpec(sysid, kind, at_s, duration, offset)


def parse_home(text: str) -> tuple[float, float, float]:
    """Parse ``LAT,LON,ALT`` (degrees, degrees, metres AMSL)."""
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--home {text!r}: expected LAT,LON,ALT (degrees, degrees, metres AMSL)"
        ) from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
        raise argparse.ArgumentTypeError(f"--home {text!r}: latitude/longitude out of range")
    return lat, lon, alt


def homes_from_plan_dir(folder: str | Path) -> list[tuple[float, float, float]]:
    """Each vehicle's home (lat_deg, lon_deg, alt_m AMSL) from a plan folder, in its vehicle
    order: the first point of its planned trajectory, where ``gcs plan`` put the missions' home.
    The folder is read as ``gcs fly`` reads it (:func:`gcs.export.load.load_plan_dir`)."""
    from gcs.core.trajectory import enu_to_geodetic
    from gcs.export.load import load_plan_dir

    homes = []
    for v in load_plan_dir(folder).vehicles:
        lat, lon, alt = enu_to_geodetic(v.track.enu_m[0], v.track.origin)
        homes.append((float(lat), float(lon), float(alt)))
    return homes


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sim",
        help="run simulated multicopters that speak MAVLink 2 (PX4- or ArduPilot-like)",
        description=(
            "Run N simulated vehicles on UDP. Vehicle i has system id SYSID+i and streams to "
            "TARGET_HOST:(BASE_PORT+i) like PX4 SITL: connect a client with "
            "udpin://0.0.0.0:(BASE_PORT+i). Runs until Ctrl-C or SIGTERM."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--count", type=int, default=None,
                   help="number of vehicles (default 1, or one per vehicle of --homes-from)")
    p.add_argument("--sysid", type=int, default=1,
                   help="system id of vehicle 1; the others count up (one vehicle per "
                        "container: --count 1 --sysid K)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                   help="autopilot flavour the vehicles imitate")
    p.add_argument("--base-port", type=int, default=14540,
                   help="UDP port vehicle 1 streams to; vehicle i uses BASE_PORT+i-1")
    p.add_argument("--target-host", default="127.0.0.1", help="host the streams go to")
    p.add_argument("--gcs-port", type=int, default=0,
                   help="also stream all vehicles to TARGET_HOST:GCS_PORT, e.g. 14550 "
                        "(QGroundControl's default UDP port, like PX4 SITL); 0: off. Off by "
                        "default: a real SITL beside the simulator streams there too, and "
                        "QGroundControl would see two vehicles with one system id (use --sysid "
                        "to keep them apart)")
    p.add_argument("--home", type=parse_home, default=None,
                   help="home of vehicle 1 as LAT,LON,ALT (deg, deg, m AMSL); "
                        "default PX4 SITL's 47.397742,8.545594,488")
    p.add_argument("--spacing-m", type=float, default=10.0,
                   help="distance between neighbouring homes, eastwards (m)")
    p.add_argument("--homes-from", metavar="PLAN_DIR", default=None,
                   help="take one home per vehicle from a plan folder (report.json order, "
                        "NAME.plan plannedHomePosition)")
    p.add_argument("--speedup", type=float, default=1.0,
                   help="simulated seconds per wall second")
    p.add_argument("--truth-dir", default=None,
                   help="write each vehicle's true state to DIR/vehicle-SYSID.truth.csv")
    p.add_argument("--seed", type=int, default=0, help="seed of wind gusts and GPS noise")
    p.add_argument("--rate-hz", type=float, default=10.0,
                   help="position/attitude stream rate (simulated Hz)")
    p.add_argument("--wind", type=float, nargs=2, default=(0.0, 0.0), metavar=("EAST", "NORTH"),
                   help="steady wind the air moves with (m/s east, m/s north)")
    p.add_argument("--gust-m-s", type=float, default=0.0, help="gust strength, std (m/s)")
    p.add_argument("--gps-noise-m", type=float, default=0.3,
                   help="reported-position noise, std (m, horizontal)")
    p.add_argument("--ready-after-s", type=float, default=None,
                   help="simulated seconds until armable (default PX4 3, ArduPilot 8)")
    p.add_argument("--quiet-streams", action="store_true",
                   help="ArduPilot vehicles stream only HEARTBEAT until asked, like a bare port")
    p.add_argument("--fault", type=parse_fault, action="append", default=[],
                   metavar="SYSID:KIND:AT_S[:DURATION_S[:OFFSET_M]]",
                   help=f"schedule a fault at simulated time AT_S; KIND one of "
                        f"{', '.join(FAULT_KINDS)} (DURATION_S default 10 s, OFFSET_M of a "
                        f"GPS glitch northwards default 20 m)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gcs.sim.fleet import DEFAULT_HOME, SimFleet

    homes = homes_from_plan_dir(args.homes_from) if args.homes_from else None
    count = args.count if args.count is not None else (len(homes) if homes else 1)
    if homes is not None and len(homes) != count:
        raise InputError(f"--count {count} but the plan has {len(homes)} vehicles",
                         path=args.homes_from)
    last = args.sysid + count - 1
    for f in args.fault:
        if not args.sysid <= f.system_id <= last:
            raise SimError(f"--fault for system id {f.system_id}, but ids are {args.sysid}..{last}")
    fleet = SimFleet(
        count,
        autopilot=args.autopilot,
        base_port=args.base_port,
        target_host=args.target_host,
        home=args.home or DEFAULT_HOME,
        spacing_m=args.spacing_m,
        homes=homes,
        speedup=args.speedup,
        truth_dir=args.truth_dir,
        seed=args.seed,
        telemetry_rate_hz=args.rate_hz,
        wind_enu_m_s=(args.wind[0], args.wind[1], 0.0),
        gust_std_m_s=args.gust_m_s,
        gps_noise_m=args.gps_noise_m,
        ready_after_s=args.ready_after_s,
        quiet_streams=args.quiet_streams,
        gcs_port=args.gcs_port or None,
        first_system_id=args.sysid,
    )
    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(_serve(fleet, args.fault))
    return 0


async def _serve(fleet, faults: list[FaultSpec]) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    with contextlib.suppress(NotImplementedError, RuntimeError):
        loop.add_signal_handler(signal.SIGINT, stop.set)
    with contextlib.suppress(ValueError):  # not the main thread: no signals to handle
        signal.signal(signal.SIGTERM, lambda signum, frame: _stop_once(loop, stop))
    async with fleet:
        for v in fleet.vehicles:
            h = v.home
            print(f"vehicle {v.system_id}: {v.autopilot.firmware.name} streaming to "
                  f"{fleet.target_host}:{v.port} (connect udpin://0.0.0.0:{v.port}), "
                  f"home {h.lat_deg:.7f},{h.lon_deg:.7f},{h.alt_m:.2f}", flush=True)
        if fleet.gcs_port is not None:
            last = fleet.first_system_id + len(fleet.vehicles) - 1
            print(f"all vehicles also stream to {fleet.target_host}:{fleet.gcs_port} (system "
                  f"ids {fleet.first_system_id}..{last}: anything else streaming there must "
                  "use other ids, see --sysid)", flush=True)
        print(f"simulating at {fleet.speedup:g}x; Ctrl-C to stop", flush=True)
        async with asyncio.TaskGroup() as tg:
            for f in faults:
                tg.create_task(_fault_at(fleet, f, stop))
            await stop.wait()
    print("gcs sim: stopped", file=sys.stderr, flush=True)


def _stop_once(loop: asyncio.AbstractEventLoop, stop: asyncio.Event) -> None:
    """The first SIGTERM stops the simulator; later ones are ignored until the process has
    gone, so a second one during the shutdown (the loop's own handlers are gone once it is
    closed) does not kill it before its files are closed."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if not loop.is_closed():
        loop.call_soon_threadsafe(stop.set)


async def _fault_at(fleet, f: FaultSpec, stop: asyncio.Event) -> None:
    delay_s = (f.at_s - fleet.sim_time_s()) / fleet.speedup
    with contextlib.suppress(TimeoutError):
        async with asyncio.timeout(max(delay_s, 0.0)):
            await stop.wait()
            return
    v = fleet.vehicles[f.system_id - fleet.first_system_id]
    if f.kind == "link-silence":
        v.faults.link_silence(f.duration_s)
    elif f.kind == "gps-glitch":
        v.faults.gps_glitch(f.offset_m, f.duration_s)
    elif f.kind == "reject-upload":
        v.faults.reject_next_upload()
    elif f.kind == "deny-mission-start":
        v.faults.deny_next_mission_start()
    else:
        v.faults.low_battery()
    print(f"vehicle {f.system_id}: fault {f.kind} at t = {fleet.sim_time_s():.1f} s", flush=True)
