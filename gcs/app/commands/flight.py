"""``gcs record``, ``gcs pilot``, ``gcs fly``, ``gcs demo``: the commands that talk to vehicles.

Each runs one asyncio program (``asyncio.run``); Ctrl-C cancels it, every ``async with`` closes
its files and links on the way out, and the top-level CLI turns it into exit code 130.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
from pathlib import Path

import numpy as np

from gcs.app.commands import COMMANDS
from gcs.app.commands.common import Subparsers, add_strict
from gcs.app.demo import run_demo
from gcs.core.limits import TAKEOFF_ALT_M
from gcs.errors import GcsError, InputError
from gcs.export.bundle import PlanBundle
from gcs.export.load import load_plan_dir
from gcs.fly.fleet import Fleet, sitl_endpoints
from gcs.fly.fly import fly_plan
from gcs.fly.missionspeed import SpeedPolicy
from gcs.fly.monitor import parse_actions
from gcs.fly.options import FlyOptions
from gcs.fly.pilot import PilotStyle, fly_route, route_from_text, route_from_track
from gcs.fly.recorder import Recording
from gcs.fly.report import write_report
from gcs.fly.separation import Thresholds
from gcs.fly.view import LiveView, Progress
from gcs.link import VehicleLink
from gcs.record import read_track

log = logging.getLogger(__name__)

_FMT = argparse.ArgumentDefaultsHelpFormatter


def _add_connect(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--connect", nargs="+", metavar="URL",
                   help="MAVSDK connection URL per vehicle/endpoint, e.g. udpin://0.0.0.0:14540 "
                        "(PX4 SITL) or tcpout://127.0.0.1:5760 (ArduPilot SITL)")
    g.add_argument("--sitl", type=int, metavar="N",
                   help="N PX4-SITL-style vehicles: udpin://0.0.0.0:(base port + i)")
    p.add_argument("--base-port", type=int, default=14540,
                   help="first UDP port for --sitl (vehicle i on base + i)")
    p.add_argument("--per-endpoint", type=int, default=1,
                   help="vehicles expected on each endpoint (several system ids on one port)")
    p.add_argument("--time-scale", type=float, default=None,
                   help="fix the plan clock at this many vehicle seconds per wall second "
                        "(default: follow the vehicles' own clocks, time_boot_ms)")
    p.add_argument("--connect-timeout-s", type=float, default=60.0,
                   help="wait this long (wall s) for all vehicles to appear")


def _endpoints(args: argparse.Namespace) -> list[str]:
    return list(args.connect) if args.connect else sitl_endpoints(args.sitl, args.base_port)


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "record", formatter_class=_FMT,
        help=COMMANDS["record"].help,
        description="Record every connected vehicle's position at the telemetry rate from "
                    "arming until it has landed and disarmed. Rows are flushed as written.")
    _add_connect(p)
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--names", help="comma-separated vehicle names in endpoint order "
                                   "(default v<system id>)")
    p.add_argument("--no-tlog", action="store_true", help="do not write .tlog files")
    p.add_argument("--timeout-s", type=float, default=None,
                   help="stop after this many wall seconds (default: when all have landed)")
    p.set_defaults(func=_cmd_record)

    p = subparsers.add_parser(
        "pilot", formatter_class=_FMT,
        help=COMMANDS["pilot"].help,
        description="Arms, takes off, flies the route in position control with human-like "
                    "imperfections (uneven speed, wobble, overshoot) and lands; optionally "
                    "records the flight like `gcs record`.")
    _add_connect(p)
    p.add_argument("--route", required=True,
                   help="waypoints 'E,N,U E,N,U ...' in metres from the takeoff point, or a "
                        "track file (any format gcs reads) whose shape is flown")
    p.add_argument("--speed-m-s", type=float, default=3.0, help="cruise ground speed, m/s")
    p.add_argument("--wobble-m-s", type=float, default=0.4, help="sideways wobble, m/s")
    p.add_argument("--seed", type=int, default=0, help="seed of the pilot's imperfections")
    p.add_argument("--record", type=Path, default=None, help="also record into this folder")
    add_strict(p)
    p.set_defaults(func=_cmd_pilot)

    p = subparsers.add_parser(
        "fly", formatter_class=_FMT,
        help=COMMANDS["fly"].help,
        description="PLAN_DIR is a `gcs plan` output folder. Vehicle k of its report.json "
                    "flies on the k-th endpoint (or the k-th lowest system id).")
    p.add_argument("plan_dir", type=Path, metavar="PLAN_DIR", help="`gcs plan` output folder")
    _add_connect(p)
    _add_fly_options(p)
    p.add_argument("--report-dir", type=Path, default=None,
                   help="where flight.json/flight.png go (default PLAN_DIR)")
    p.set_defaults(func=_cmd_fly)

    p = subparsers.add_parser(
        "demo", formatter_class=_FMT,
        help=COMMANDS["demo"].help,
        description="Starts simulated vehicles, flies the example flights with the scripted "
                    "pilot and records them, plans them conflict-free, uploads, flies the plan "
                    "with live monitoring and writes recordings, plan and flight report to DIR.")
    p.add_argument("--out", type=Path, default=Path("demo-out"), help="output folder")
    p.add_argument("--speedup", type=float, default=3.0,
                   help="simulator time factor (vehicle seconds per wall second)")
    p.add_argument("--base-port", type=int, default=14640,
                   help="first UDP port of the simulated vehicles")
    p.add_argument("--quiet", action="store_true", help="no live view, only progress lines")
    p.set_defaults(func=_cmd_demo)


def _add_fly_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--follow", choices=("trajectory", "mission"), default="trajectory",
                   help="trajectory: stream the plan as position+velocity setpoints on the "
                        "shared clock (PX4 offboard / ArduPilot GUIDED), the mission as "
                        "fallback; mission: fly the uploaded missions in AUTO with speed "
                        "correction")
    p.add_argument("--pace", choices=("auto", "off"), default="auto",
                   help="auto: the plan clock slows down (to half speed at most, the same for "
                        "every vehicle) while the latest vehicle lags its plan by more than half "
                        "the plan's timing tolerance; off: the plan clock never waits")
    p.add_argument("--takeoff-alt-m", type=float, default=TAKEOFF_ALT_M,
                   help="minimum takeoff altitude above home, m")
    p.add_argument("--end", choices=("land", "rtl"), default="land",
                   help="what each mission does at its end")
    p.add_argument("--actions", default="advisory=log,warning=log,critical=hold",
                   help="monitor action per alert level: log, hold (pause the give-way vehicle "
                        "and resume when clear), rtl, land")
    p.add_argument("--critical-ttlos-s", type=float, default=4.0,
                   help="critical when loss of separation is predicted within this, s")
    p.add_argument("--warning-ttlos-s", type=float, default=10.0,
                   help="warning when predicted within this, s")
    p.add_argument("--advisory-ttlos-s", type=float, default=20.0,
                   help="advisory when predicted within this (the look-ahead), s")
    p.add_argument("--timing-threshold-s", type=float, default=SpeedPolicy.threshold_s,
                   help="mission mode: correct a leg's speed when behind/ahead of the plan by "
                        "more than this (or 2 m at the leg's speed, if less), s")
    p.add_argument("--no-timing-correction", action="store_true",
                   help="report timing errors but send no speed commands")
    p.add_argument("--goto-start", action="store_true",
                   help="first take the vehicles from where they stand to their plans' first "
                        "points, each on its own altitude layer (after recording a flight)")
    p.add_argument("--max-start-offset-m", type=float, default=25.0,
                   help="refuse to fly when a vehicle stands further than this from its plan's "
                        "first point, m")
    p.add_argument("--allow-ground-clash", action="store_true",
                   help="only warn when two vehicles stand closer than the plan's horizontal "
                        "separation on the ground, or one stands on another's pad (refused "
                        "by default: they would lift off inside each other's cylinder)")
    p.add_argument("--quiet", action="store_true", help="no live view")


def _fly_options(args: argparse.Namespace, bundle: PlanBundle) -> FlyOptions:
    try:
        actions = parse_actions(args.actions)
        th = Thresholds(separation=bundle.separation, critical_ttlos_s=args.critical_ttlos_s,
                        warning_ttlos_s=args.warning_ttlos_s,
                        advisory_ttlos_s=args.advisory_ttlos_s)
    except ValueError as e:
        raise InputError(str(e)) from None
    return FlyOptions(follow=args.follow, takeoff_alt_m=args.takeoff_alt_m, end=args.end,
                      actions=actions,
                      thresholds=th, correct_timing=not args.no_timing_correction,
                      speed_policy=SpeedPolicy(threshold_s=args.timing_threshold_s),
                      max_start_offset_m=args.max_start_offset_m, goto_start=args.goto_start,
                      allow_ground_clash=args.allow_ground_clash, pace=args.pace)


def _cmd_record(args: argparse.Namespace) -> int:
    say = Progress()

    async def main() -> int:
        rec = Recording(args.out, tlog=not args.no_tlog)
        names = args.names.split(",") if args.names else None
        async with Fleet(_endpoints(args), per_endpoint=args.per_endpoint, names=names,
                         time_scale=args.time_scale, discover_timeout_s=args.connect_timeout_s,
                         raw_sink=None if args.no_tlog else rec.raw_sink,
                         progress=say) as fleet:
            rec.attach(fleet)
            say("recording (Ctrl-C to stop)")
            paths = await rec.run(fleet, timeout_s=args.timeout_s, progress=say)
        for pth in paths:
            say(f"wrote {pth}")
        return 0

    return asyncio.run(main())


def _load_route(text: str, *, strict: bool) -> np.ndarray:
    path = Path(text)
    if path.exists():
        return route_from_track(read_track(path, strict=strict))
    return route_from_text(text)


def _cmd_pilot(args: argparse.Namespace) -> int:
    say = Progress()
    route = _load_route(args.route, strict=args.strict)

    async def main() -> int:
        rec = Recording(args.record) if args.record else None
        async with Fleet(_endpoints(args), per_endpoint=args.per_endpoint,
                         time_scale=args.time_scale, discover_timeout_s=args.connect_timeout_s,
                         raw_sink=rec.raw_sink if rec else None, progress=say) as fleet:
            if rec:
                rec.attach(fleet)
            style = PilotStyle(speed_m_s=args.speed_m_s, wobble_m_s=args.wobble_m_s)
            say(f"flying a {len(route)}-point route on {len(fleet.links)} vehicle(s)")
            failed: list[str] = []

            async def one(k: int, link: VehicleLink) -> None:
                try:
                    await fly_route(link, route, sleep=fleet.sleep, style=style,
                                    rng=np.random.default_rng(args.seed + k),
                                    rate_hz=min(20.0, 50.0 / fleet.time_scale))
                except GcsError as e:  # one line for this vehicle; the others fly on
                    say(f"{e}")
                    failed.append(link.name)

            try:
                async with asyncio.TaskGroup() as tg:
                    for k, link in enumerate(fleet.links):
                        tg.create_task(one(k, link))
            finally:
                if rec:
                    rec.close()
        if failed:
            raise GcsError(f"vehicle(s) {', '.join(failed)} did not fly the route (see above)")
        say("done")
        return 0

    return asyncio.run(main())


def _cmd_fly(args: argparse.Namespace) -> int:
    bundle = load_plan_dir(args.plan_dir)
    opts = _fly_options(args, bundle)
    say = Progress()

    endpoints = _endpoints(args)
    if len(endpoints) * args.per_endpoint != len(bundle.vehicles):
        raise InputError(f"the plan has {len(bundle.vehicles)} vehicles but "
                         f"{len(endpoints)} endpoint(s) x {args.per_endpoint} vehicle(s) were "
                         "given (vehicle k of the plan flies on the k-th)", path=args.plan_dir)

    async def main() -> int:
        names = [pv.name for pv in bundle.vehicles]
        async with Fleet(endpoints, per_endpoint=args.per_endpoint, names=names,
                         time_scale=args.time_scale, discover_timeout_s=args.connect_timeout_s,
                         progress=say) as fleet:
            result = await fly_plan(fleet, bundle, opts, progress=say,
                                    on_tick=LiveView(quiet=args.quiet))
        j, p = write_report(result, args.report_dir or args.plan_dir)
        say(f"wrote {j} and {p}")
        for pr in result.pairs:
            say(f"pair {'-'.join(pr['pair'])}: min distance {pr['min_distance_m']} m "
                f"(normalised {pr['min_normalised_separation']}), worst {pr['worst_level']}")
        if not result.separation_kept:
            say("separation was lost (see the report)")
        if not result.completed:
            say("not every vehicle finished its plan")
        return result.exit_code

    return asyncio.run(main())


def _cmd_demo(args: argparse.Namespace) -> int:
    return asyncio.run(run_demo(args.out, speedup=args.speedup, base_port=args.base_port,
                                quiet=args.quiet))
