"""``gcs revise``: recorded flights in, revised track CSVs out (one per input)."""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs.core.trackcsv import write_track_csv
from gcs.errors import InputError
from gcs.record import read_track
from gcs.revise.revision import revise
from gcs.revise.simplify import MODES, check_parameters


def register(subparsers) -> None:
    """Add the ``revise`` subcommand."""
    p = subparsers.add_parser(
        "revise",
        help="remove spikes, smooth and simplify recorded flights (3D Douglas-Peucker)",
        description=(
            "Read recorded flights (track CSV t_s,lat_deg,lon_deg,alt_m; MAVLink .tlog; "
            "ArduPilot .bin; PX4 .ulg), drop single-sample spikes, smooth without shifting "
            "time, simplify with 3D Douglas-Peucker and write OUTDIR/NAME.csv "
            "(t_s,lat_deg,lon_deg,alt_m, altitude AMSL) per input."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("inputs", nargs="+", metavar="IN", help="recorded flight files")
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
    p.add_argument("--allow-truncated", action="store_true",
                   help="read a .tlog/.bin/.ulg that ends inside a message (power-off, crash) "
                        "up to the cut, with a warning, instead of refusing it")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Revise every input; print one line per track. Returns the exit code."""
    try:
        check_parameters(args.tolerance_m, args.tolerance_v_m, args.mode)
    except ValueError as e:
        raise InputError(
            str(e).replace("tolerance_", "--tolerance-").replace("_m ", "-m ")
        ) from None
    paths = [Path(x) for x in args.inputs]
    names = [p.stem for p in paths]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(
            f"several inputs would write {dup[0]}.csv: give inputs with different file names"
        )
    tracks = [read_track(p, system_id=args.system_id, allow_truncated=args.allow_truncated)
              for p in paths]  # all checked first
    for track in tracks:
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
