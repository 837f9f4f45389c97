"""The phases of a flight on the ground: check, prepare, upload, ready.

- :func:`check`: every vehicle has a position and stands at its plan's first point (or, with
  ``goto_start``, can follow setpoints there); no two stand too close (:mod:`gcs.fly.pads`);
  parameters that differ from the plan's vehicle profiles are warned about;
- :func:`prepare`: each vehicle's mission (the one its plan files hold, or encoded again);
- :func:`upload`: uploaded and read back exactly as its autopilot keeps it;
- :func:`ready`: wait, with progress and a deadline, until every vehicle is armable.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable, Sequence

import numpy as np

from gcs.errors import GroundClash, VehicleError, VehicleTimeout
from gcs.export.mission import mission_items
from gcs.fly.context import FlightContext, FlightMissions
from gcs.fly.options import FlyOptions
from gcs.fly.pads import ground_clash
from gcs.fly.params import check_parameters
from gcs.fly.records import VehicleRecord
from gcs.fly.upload import to_link_items, upload_all
from gcs.link import VehicleLink
from gcs.link.retry import each

log = logging.getLogger(__name__)


async def check(ctx: FlightContext) -> None:
    """Every vehicle has a position and stands where its plan starts; parameters that
    differ from the plan's vehicle profiles are warned about, naming them."""
    opt = ctx.opt
    await ctx.fleet.wait_for(lambda: all(x.telemetry.state.has_position for x in ctx.links),
                             what="a position from every vehicle",
                             timeout_s=opt.ready_timeout_s)
    for line in await check_parameters(ctx.links, ctx.plans.profiles):
        log.warning("%s", line)
        ctx.log.say(f"warning: {line}")
    check_ground(ctx)
    for k, link in enumerate(ctx.links):
        off_m = float(np.hypot(*(ctx.position(k)[:2] - ctx.plans.tracks[k].enu_m[0][:2])))
        if opt.goto_start:
            if off_m > opt.max_start_offset_m and not link.offboard.supported:
                raise VehicleError(link.name, f"stands {off_m:.0f} m from the start of its "
                                              "plan and cannot follow setpoints to go there")
            continue
        if off_m > opt.max_start_offset_m:
            raise VehicleError(
                link.name, f"stands {off_m:.0f} m from the start of its plan (limit "
                           f"{opt.max_start_offset_m:g} m): wrong vehicle order or "
                           "plan? (vehicle k flies plan vehicle k; --goto-start takes "
                           "vehicles there)")


def check_ground(ctx: FlightContext) -> None:
    """Refuse (:class:`GroundClash`) two vehicles standing closer than H to each other, or
    one on another vehicle's pad (:mod:`gcs.fly.pads`); ``allow_ground_clash`` only warns."""
    clash = ground_clash(
        ctx.plans.names, np.array([ctx.position(k) for k in range(len(ctx.links))]),
        np.array([p.enu_m[0] for p in ctx.plans.tracks]),
        np.array([not x.telemetry.state.in_air for x in ctx.links]), ctx.plans.separation.h_m,
        own_pads=not ctx.opt.goto_start)
    if clash is None:
        return
    pair, line = clash
    if ctx.opt.allow_ground_clash:
        log.warning("%s", line)
        ctx.log.say(f"warning: {line} (--allow-ground-clash: flying anyway)")
        return
    raise GroundClash(pair, f"{line}: move them apart before flying "
                            "(--allow-ground-clash flies anyway)")


def prepare(links: Sequence[VehicleLink], planned: Sequence, opt: FlyOptions, *,
            written_end: str) -> FlightMissions:
    """Every vehicle's mission (and so its takeoff height): the one its plan files hold.

    ``gcs plan`` wrote each mission from the plan's waypoints and their timing (with ``end``
    = ``written_end``); that is the mission flown (and the one QGroundControl shows). Only a
    folder without them, or a ``--end`` / higher ``--takeoff-alt-m`` than they were written
    with, is encoded again from the planned track (``planned[k].track``, vehicle k's).
    """
    missions, waypoint_t_s, items = [], [], []
    for link, pv in zip(links, planned, strict=True):
        m = pv.missions.get(link.autopilot.name)
        if (m is not None and opt.end == written_end
                and opt.takeoff_alt_m <= m.items[m.takeoff_seq].z + 1e-6):
            wp_t = np.asarray(pv.waypoint_t_s, dtype=float)
        else:
            m = mission_items(pv.track, autopilot=link.autopilot.name,
                              takeoff_alt_m=opt.takeoff_alt_m, end=opt.end)
            wp_t = np.asarray(pv.track.t_s)[list(m.waypoint_points)]
        missions.append(m)
        waypoint_t_s.append(wp_t)
        items.append(to_link_items(m, link.autopilot))
    return FlightMissions(missions, waypoint_t_s, items,
                          [float(m.items[m.takeoff_seq].z) for m in missions])


async def upload(links: Sequence[VehicleLink], missions: FlightMissions, *, concurrency: int,
                 say: Callable[[str], None]) -> None:
    """Upload and verify every vehicle's mission (what each autopilot keeps, exactly)."""
    say(f"uploading {len(links)} missions")
    await upload_all(list(links), missions.items, concurrency=concurrency, progress=say)


async def ready(links: Sequence[VehicleLink], records: Sequence[VehicleRecord], *,
                timeout_s: float, say: Callable[[str], None]) -> float:
    """Wait until every vehicle reports itself armable (position fix, home, pre-arm); each
    record's ``startup["ready_s"]`` says when it was; returns when all were, wall s."""
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    await each(links, lambda x: x.action.prepare_to_arm())
    deadline = t0 + timeout_s
    last_say = -math.inf
    while True:
        now = loop.time()
        waiting = []
        for k, x in enumerate(links):
            if not (x.telemetry.state.health_ok and x.telemetry.state.link_alive):
                waiting.append(x)
            else:
                records[k].startup.setdefault("ready_s", round(now - t0, 2))
        if not waiting:
            break
        if now >= deadline:
            w = waiting[0]
            raise VehicleTimeout(
                ", ".join(x.name for x in waiting),
                f"not armable within {timeout_s:g} s ({w.name}: {w.telemetry.state.health_note})")
        if now - last_say >= 5.0:
            last_say = now
            say("waiting until armable: " + ", ".join(
                f"{x.name} ({x.telemetry.state.health_note})" for x in waiting))
        await asyncio.sleep(0.2)
    ready_s = round(loop.time() - t0, 2)
    say(f"all {len(links)} vehicles armable")
    return ready_s
