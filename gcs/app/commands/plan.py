"""``gcs plan``: deconflict recorded flights and write the plan folder (missions + report)."""

from __future__ import annotations

import argparse

from gcs.app.commands import COMMANDS
from gcs.app.commands.common import FLIGHT_HELP, add_strict
from gcs.app.plan import plan_files
from gcs.core.limits import DEFAULT_KINEMATICS, DEFAULT_SEPARATION, TAKEOFF_ALT_M
from gcs.errors import InputError


def register(subparsers) -> None:
    """Add the ``plan`` subcommand."""
    p = subparsers.add_parser(
        "plan",
        help=COMMANDS["plan"].help,
        description="Revise recorded flights, plan avoidance (the paper's stage 3), check the "
        "result exactly over continuous time and write per vehicle NAME.trajectory.csv, "
        "NAME.plan, NAME.waypoints, plus report.json and report.png. Exit 0: conflict-free; "
        "1: conflicts remain (files still written, conflicts printed); 2: bad input.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("flights", nargs="+", metavar="FLIGHT", help=FLIGHT_HELP)
    p.add_argument("--out", required=True, metavar="DIR", default=argparse.SUPPRESS,
                   help="plan folder to write")
    p.add_argument("--separation-h-m", type=float, default=DEFAULT_SEPARATION.h_m,
                   help="horizontal radius of the protected cylinder (m)")
    p.add_argument("--separation-v-m", type=float, default=DEFAULT_SEPARATION.v_m,
                   help="half-height of the protected cylinder (m)")
    p.add_argument("--tolerance-m", type=float, default=1.0,
                   help="revision tolerance: max deviation of the revised track at any time (m)")
    p.add_argument("--step-s", type=float, default=1.0,
                   help="spacing of the planner's computation times t'_m (s)")
    p.add_argument("--priority", default=argparse.SUPPRESS, metavar="NAME,...",
                   help="vehicle names, highest priority first (keeps its path); "
                   "default: the order of FLIGHT")
    p.add_argument("--no-revise", dest="revise", action="store_false",
                   default=argparse.SUPPRESS,
                   help="plan the flights as recorded, without revision")
    p.add_argument("--max-speed-h-m-s", type=float, default=DEFAULT_KINEMATICS.speed_h_m_s,
                   help="fastest horizontal speed the vehicles fly (m/s)")
    p.add_argument("--max-speed-v-m-s", type=float, default=DEFAULT_KINEMATICS.climb_m_s,
                   help="fastest vertical speed the vehicles fly (m/s)")
    p.add_argument("--takeoff-alt-m", type=float, default=TAKEOFF_ALT_M,
                   help="lowest takeoff altitude above home in the missions (m)")
    p.add_argument("--end", choices=("land", "rtl"), default="land",
                   help="how each mission ends")
    add_strict(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan, print the manoeuvres, warnings and verdict. Exit 0 conflict-free, 1 conflicts."""
    for flag in ("separation_h_m", "separation_v_m", "step_s", "max_speed_h_m_s",
                 "max_speed_v_m_s"):
        if not getattr(args, flag) > 0:
            raise InputError(f"--{flag.replace('_', '-')} must be positive")
    if args.tolerance_m < 0:
        raise InputError("--tolerance-m must not be negative")
    given = getattr(args, "priority", None)
    priority = [n.strip() for n in given.split(",") if n.strip()] if given else None
    out = plan_files(
        args.flights, args.out,
        separation_h_m=args.separation_h_m, separation_v_m=args.separation_v_m,
        tolerance_m=args.tolerance_m, step_s=args.step_s, priority=priority,
        revise=getattr(args, "revise", True), max_speed_h_m_s=args.max_speed_h_m_s,
        max_speed_v_m_s=args.max_speed_v_m_s, takeoff_alt_m=args.takeoff_alt_m, end=args.end,
        strict=args.strict,
    )
    res = out.result
    names = [tr.name for tr in res.tracks]
    print(f"{len(names)} vehicles; conflicts before planning: "
          f"{sum(len(p.windows) for p in res.before.conflicts)} window(s)")
    for m in res.manoeuvres:
        what = (f"detour {tuple(round(x, 2) for x in m.displacement_m)} m over "
                f"t = {m.window_s[0]:.2f}..{m.window_s[1]:.2f} s" if m.kind == "detour"
                else f"delay {m.delay_s:g} s at t = {m.window_s[0]:.2f} s")
        print(f"  {names[m.vehicle]} gives way to {names[m.against]}: {what} "
              f"(predicted CPA t = {m.t_cpa_s:.2f} s, miss {m.miss_m:.2f} m, {m.source})")
    for w in out.warnings:
        print(f"  warning: {w}")
    print(f"wrote {len(out.files)} files to {out.out_dir}")
    if out.conflict_free:
        print("verdict: conflict-free (exact check over continuous time)")
        return 0
    print(f"verdict: {len(out.remaining)} conflict window(s) remain:")
    for line in out.remaining:
        print(f"  {line}")
    return 1
