"""``gcs plan``: deconflict recorded flights and write the plan folder (missions + report)."""

from __future__ import annotations

import argparse
import sys

from gcs.app.commands import COMMANDS
from gcs.app.commands.common import FLIGHT_HELP, Subparsers, add_strict
from gcs.app.plan import PlanOutcome, plan_files
from gcs.app.progress import Progress, timing_lines
from gcs.core.limits import (
    DEFAULT_KINEMATICS,
    DEFAULT_SEPARATION,
    TAKEOFF_ALT_M,
    Margins,
    Separation,
)
from gcs.core.stages import StageWatcher, watching
from gcs.deconflict.dense import MARGIN_H_M, MARGIN_V_M, TIMING_TOLERANCE_S
from gcs.deconflict.result import PlanResult
from gcs.errors import InputError


def register(subparsers: Subparsers) -> None:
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
    _add_planner_options(p)
    add_strict(p)
    p.set_defaults(func=run)



def _add_planner_options(p: argparse.ArgumentParser) -> None:
    """The planner, its limits and margins, and what ``gcs plan`` prints while it runs."""
    p.add_argument("--planner", choices=("priority", "delay", "paper"), default="priority",
                   help="priority: retime with the vehicle profile, then plan each vehicle "
                   "against the ones before it (altitude layer, lateral offset, speed, hover, "
                   "departure delay) with margins and timing tolerance; delay: the same with "
                   "departure delays only; paper: the paper's pairwise planner on the revised "
                   "tracks (uses --max-speed-*, --step-s)")
    p.add_argument("--vehicle-profile", default="px4", metavar="px4|ardupilot|FILE",
                   help="vehicle limits (speeds, acceleration, jerk, acceptance radius, "
                   "takeoff/landing speed): the autopilot's defaults, or a TOML file "
                   "([vehicles.NAME] sections per vehicle)")
    p.add_argument("--margin-h-m", type=float, default=MARGIN_H_M,
                   help="horizontal margin the plan keeps beyond the cylinder (m)")
    p.add_argument("--margin-v-m", type=float, default=MARGIN_V_M,
                   help="vertical margin the plan keeps beyond the cylinder (m)")
    p.add_argument("--timing-tolerance-s", type=float, default=TIMING_TOLERANCE_S,
                   help="the plan stays conflict-free with any two vehicles this much early "
                   "or late against each other (s)")
    p.add_argument("--plan-anyway", action="store_true",
                   help="plan even when pads or landing spots are closer than the cylinder "
                   "(those pairs stay in conflict)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress on stderr (the stage, vehicles done and time left)")
    p.add_argument("--timings", action="store_true",
                   help="print each stage's wall and CPU time on stderr at the end "
                   "(read, revise, retime, plan, verify, export, report)")


def _check(args: argparse.Namespace) -> None:
    """InputError naming the first flag out of its range."""
    for flag in ("separation_h_m", "separation_v_m", "step_s", "max_speed_h_m_s",
                 "max_speed_v_m_s"):
        if not getattr(args, flag) > 0:
            raise InputError(f"--{flag.replace('_', '-')} must be positive")
    if args.tolerance_m < 0:
        raise InputError("--tolerance-m must not be negative")
    for flag in ("margin_h_m", "margin_v_m", "timing_tolerance_s"):
        if not getattr(args, flag) >= 0:
            raise InputError(f"--{flag.replace('_', '-')} must not be negative")


def _plan(args: argparse.Namespace) -> PlanOutcome:
    given = getattr(args, "priority", None)
    priority = [n.strip() for n in given.split(",") if n.strip()] if given else None
    return plan_files(
        args.flights, args.out,
        separation=Separation(args.separation_h_m, args.separation_v_m),
        tolerance_m=args.tolerance_m, step_s=args.step_s, priority=priority,
        revise=getattr(args, "revise", True), max_speed_h_m_s=args.max_speed_h_m_s,
        max_speed_v_m_s=args.max_speed_v_m_s, takeoff_alt_m=args.takeoff_alt_m, end=args.end,
        strict=args.strict, planner=args.planner, vehicle_profile=args.vehicle_profile,
        margins=Margins(args.margin_h_m, args.margin_v_m),
        timing_tolerance_s=args.timing_tolerance_s, plan_anyway=args.plan_anyway,
    )


def _print_changes(res: PlanResult, names: list[str]) -> None:
    """One line per vehicle the planner moved: what it does and what that costs."""
    for c in res.choices:
        if c.kind == "none":
            continue
        what = {"layer": f"altitude layer {c.dz_m:+.1f} m", "lateral":
                f"lateral offset {c.lateral_m:+.1f} m", "speed": f"{c.speed_factor:g}x slower",
                "hover": f"hover {c.hover_s:g} s", "delay": f"departure delay {c.delay_s:g} s",
                "layer+delay": f"altitude layer {c.dz_m:+.1f} m and departure delay "
                f"{c.delay_s:g} s", "paper": "the paper's CPA avoidance",
                "unresolved": "nothing clear within the limits"}.get(c.kind, c.kind)
        print(f"  {names[c.vehicle]} gives way to {', '.join(names[k] for k in c.against)}: "
              f"{what} (adds {c.added_time_s:.1f} s, {c.added_distance_m:.0f} m)")
    for m in () if res.choices else res.manoeuvres:
        what = (f"detour {tuple(round(x, 2) for x in m.displacement_m)} m over "
                f"t = {m.window_s[0]:.2f}..{m.window_s[1]:.2f} s" if m.kind == "detour"
                else f"delay {m.delay_s:g} s at t = {m.window_s[0]:.2f} s")
        print(f"  {names[m.vehicle]} gives way to {names[m.against]}: {what} "
              f"(predicted CPA t = {m.t_cpa_s:.2f} s, miss {m.miss_m:.2f} m, {m.source})")


def _verdict(out: PlanOutcome, names: list[str]) -> int:
    tol = out.result.tolerant
    if out.conflict_free:
        extra = "" if tol is None else (
            f", at every relative offset within ±{tol.tolerance_s:g} s; closest "
            f"{tol.min_ratio:.2f} of the cylinder")
        print(f"verdict: conflict-free (exact check over continuous time{extra})")
        return 0
    lines = list(out.remaining)
    if tol is not None:
        lines += [f"{names[c.i]} / {names[c.j]}: in conflict when {names[c.j]} runs "
                  f"{c.offset_s:+.1f} s off its plan (closest {c.ratio:.2f} of the cylinder)"
                  for c in tol.conflicts]
    print(f"verdict: {len(lines)} conflict(s) remain:")
    for line in lines:
        print(f"  {line}")
    return 1


def run(args: argparse.Namespace) -> int:
    """Plan, print the manoeuvres, warnings and verdict. Exit 0 conflict-free, 1 conflicts."""
    _check(args)
    progress = StageWatcher() if args.quiet else Progress(sys.stderr)
    try:
        with watching(progress):
            out = _plan(args)
    finally:
        if args.timings:
            for line in timing_lines(progress):
                print(line, file=sys.stderr)
    res = out.result
    names = [tr.name for tr in res.tracks]
    print(f"{len(names)} vehicles; conflicts before planning: "
          f"{sum(len(p.windows) for p in res.before.conflicts)} window(s)")
    _print_changes(res, names)
    for w in out.warnings:
        print(f"  warning: {w}")
    print(f"wrote {len(out.files)} files to {out.out_dir}")
    return _verdict(out, names)
