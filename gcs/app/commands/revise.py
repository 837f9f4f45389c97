"""``gcs revise``: recorded flights in, revised track CSVs out (one per input)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gcs.app.commands import COMMANDS
from gcs.app.commands.common import FLIGHT_HELP, Subparsers, add_strict
from gcs.app.inputs import read_flights
from gcs.core.trackcsv import write_track_csv
from gcs.errors import InputError
from gcs.revise.revision import revise
from gcs.revise.simplify import MODES, check_parameters


def register(subparsers: Subparsers) -> None:
    """Add the ``revise`` subcommand."""
    p = subparsers.add_parser(
        "revise",
        help=COMMANDS["revise"].help,
        description=(
            "Read recorded flights (track CSV t_s,lat_deg,lon_deg,alt_m; MAVLink .tlog; "
            "ArduPilot .bin; PX4 .ulg), drop single-sample spikes, smooth without shifting "
            "time, simplify with 3D Douglas-Peucker and write OUTDIR/NAME.csv "
            "(t_s,lat_deg,lon_deg,alt_m, altitude AMSL) per input."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("inputs", nargs="+", metavar="IN", help=FLIGHT_HELP)
    p.add_argument("-o", "--out-dir", required=True, metavar="OUTDIR", type=Path,
                   default=argparse.SUPPRESS,  # required: no default to show
                   help="folder for the revised track CSVs (created if needed)")
    p.add_argument("--tolerance-m", type=float, default=1.0, metavar="M",
                   help="Douglas-Peucker tolerance in metres (3D, or horizontal when "
                        "--tolerance-v-m is given)")
    p.add_argument("--tolerance-v-m", type=float, default=None, metavar="M",
                   help="separate vertical tolerance in metres; None: one 3D tolerance")
    p.add_argument("--mode", choices=MODES, default="sed",
                   help="distance used: sed = to the chord point at the same time (keeps "
                        "timing, e.g. hovers); spatial = plain 3D point-to-segment")
    p.add_argument("--system-id", type=int, default=None, metavar="ID",
                   help="MAVLink system id of the vehicle to take from logs holding several; "
                        "None: the only vehicle in the log")
    add_strict(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Revise every input; print one line per track. Returns the exit code."""
    try:
        check_parameters(args.tolerance_m, args.tolerance_v_m, args.mode)
    except ValueError as e:
        raise InputError(
            str(e).replace("tolerance_", "--tolerance-").replace("_m ", "-m ")
        ) from None
    flights = read_flights(args.inputs, system_id=args.system_id, strict=args.strict)
    for flight in flights:
        track = flight.track
        for w in flight.warnings:
            print(f"gcs: warning: {w}", file=sys.stderr)
        r = revise(
            track, tolerance_m=args.tolerance_m, tolerance_v_m=args.tolerance_v_m, mode=args.mode
        )
        out = write_track_csv(args.out_dir / f"{track.name}.csv", r.track)
        print(
            f"{track.name}: {r.points_in} points in, {r.points_out} out, "
            f"{r.outliers_removed} outliers removed, max deviation {r.max_deviation_m:.2f} m "
            f"-> {out}"
        )
    return 0
