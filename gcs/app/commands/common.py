"""Arguments shared by the commands that read recordings."""

from __future__ import annotations

import argparse

#: What ``register(subparsers)`` is given: ``ArgumentParser.add_subparsers()``'s result.
Subparsers = argparse._SubParsersAction

FLIGHT_HELP = ("recorded flight: PATH or NAME=PATH (track CSV t_s,lat_deg,lon_deg,alt_m, .tlog, "
               ".bin, .ulg); the vehicle is named NAME, else after the file stem (repeated stems: "
               "after the parent folder)")


def add_strict(p: argparse.ArgumentParser) -> None:
    """``--strict``: refuse logs cut inside their last message instead of warning."""
    p.add_argument("--strict", action="store_true",
                   help="refuse a .tlog/.bin/.ulg that ends inside a message (power-off, "
                        "crash); by default it is read up to the cut, with a warning")
