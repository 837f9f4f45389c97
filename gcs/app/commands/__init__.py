"""The ``gcs`` subcommands: which module defines each, and its one-line help.

A command module parses and checks its arguments, calls one workflow and prints its outcome; it
has ``register(subparsers)`` and imports its workflow at module level. :data:`COMMANDS` is the
one table the entry point (:mod:`gcs.cli`) dispatches on: ``gcs --help`` lists the commands from
it without importing any of them, and ``gcs NAME ...`` imports only NAME's module. This module
must stay free of imports so that listing stays fast.
"""

from __future__ import annotations

from typing import NamedTuple


class Command(NamedTuple):
    """Where a subcommand is defined and what ``gcs --help`` says about it."""

    module: str
    help: str


#: Every subcommand, in the order of the pipeline.
COMMANDS: dict[str, Command] = {
    "revise": Command("gcs.app.commands.revise",
                      "remove spikes, smooth and simplify recorded flights (3D Douglas-Peucker)"),
    "plan": Command("gcs.app.commands.plan",
                    "deconflict recorded flights in 4D and export missions"),
    "sim": Command("gcs.sim.cli",
                   "run simulated multicopters that speak MAVLink 2 (PX4- or ArduPilot-like)"),
    "record": Command("gcs.app.commands.flight",
                      "record live flights: DIR/NAME.csv (t_s,lat_deg,lon_deg,alt_m) and "
                      "NAME.tlog"),
    "pilot": Command("gcs.app.commands.flight",
                     "fly a route with a scripted, imperfect pilot through manual-control sticks"),
    "fly": Command("gcs.app.commands.flight",
                   "upload a plan, fly all vehicles together on one clock, monitor, report"),
    "demo": Command("gcs.app.commands.flight",
                    "the whole workflow on simulated vehicles: pilot+record, plan, upload, fly, "
                    "report"),
}
