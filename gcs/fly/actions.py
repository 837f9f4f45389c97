"""What the separation monitor does to a flying vehicle: holds, resumes, escapes, land, RTL.

:class:`FlightActions` implements :class:`gcs.fly.monitor.Actions` on the vehicles of a flight
(:class:`~gcs.fly.context.FlightContext`):

- a hold freezes the vehicle's plan time (:meth:`gcs.fly.context.PlanClock.hold`); a vehicle
  following setpoints holds at its frozen setpoint, a mission is paused;
- a resume shifts that vehicle's schedule by the time it held, so it does not race to catch up
  into the conflict it just avoided;
- an escape moves a held vehicle by an offset: the follower's held setpoint moves
  (:attr:`gcs.fly.context.FleetState.escape_offset`), a vehicle flying its mission is held at
  the offset point with setpoints (a goto is DO_REPOSITION, which not every PX4 takes from
  MAVSDK) until it resumes;
- land and RTL end its plan.

Commands run as tasks in the flight's task group (:attr:`FlightActions.tg`), so the monitor's
tick never waits on a vehicle; a failed command is logged, never raised into the monitor.
"""

from __future__ import annotations

import asyncio
import logging

import numpy as np

from gcs.core.trajectory import enu_to_geodetic
from gcs.errors import GcsError
from gcs.fly.context import FlightContext
from gcs.fly.follow import SETPOINT_MAX_WALL_HZ

log = logging.getLogger(__name__)


class FlightActions:
    """The monitor's actions on the vehicles of a flight."""

    def __init__(self, ctx: FlightContext):
        self.ctx = ctx
        #: The flight's task group while it flies (commands run in it); None otherwise.
        self.tg: asyncio.TaskGroup | None = None
        #: Commands still running (cancelled when the flight ends).
        self.pending: set[asyncio.Task] = set()
        self._stations: dict[int, asyncio.Task] = {}

    def _spawn(self, coro, what: str) -> None:
        async def guarded():
            try:
                await coro
            except GcsError as e:
                self.ctx.log.error(what, str(e))
                log.warning("%s: %s", what, e)

        if self.tg is None:
            coro.close()
            return
        task = self.tg.create_task(guarded())
        self.pending.add(task)
        task.add_done_callback(self.pending.discard)

    def hold(self, v: int) -> None:
        f = self.ctx
        f.clock.hold(v)
        if not f.state.following[v]:
            self._spawn(f.links[v].mission.pause(), f"hold {f.links[v].name}")

    def resume(self, v: int) -> None:
        f = self.ctx
        f.records[v].schedule_shift_s = f.clock.resume(v)
        f.state.escape_offset.pop(v, None)
        station = self._stations.pop(v, None)
        if station is not None:
            station.cancel()
        if not f.state.following[v]:
            self._spawn(f.links[v].mission.start(), f"resume {f.links[v].name}")

    def escape(self, v: int, offset_enu_m: np.ndarray) -> None:
        # Following: the held setpoint moves by the offset. Mission: the vehicle is held there
        # with setpoints, and "start mission" takes it back when it resumes.
        f = self.ctx
        offsets = f.state.escape_offset
        offsets[v] = offsets.get(v, np.zeros(3)) + offset_enu_m
        if f.state.following[v] or not f.links[v].offboard.supported:
            return
        old = self._stations.pop(v, None)
        if old is not None:
            old.cancel()
        lat, lon, alt = enu_to_geodetic(f.position(v) + offset_enu_m, f.plans.origin)
        geo = (float(lat), float(lon), float(alt))
        if self.tg is not None:
            self._stations[v] = self.tg.create_task(self._station(v, geo))
            self.pending.add(self._stations[v])
            self._stations[v].add_done_callback(self.pending.discard)

    async def _station(self, v: int, geo: tuple[float, float, float]) -> None:
        """Hold vehicle ``v`` at ``geo`` with setpoints until cancelled (mission-mode escape)."""
        f = self.ctx
        link = f.links[v]
        try:
            await link.offboard.start(geo, (0.0, 0.0, 0.0))
            while True:
                await link.offboard.send(geo, (0.0, 0.0, 0.0))
                await f.fleet.sleep(max(0.1, f.fleet.time_scale / SETPOINT_MAX_WALL_HZ))
        except GcsError as e:
            log.warning("escape %s: %s", link.name, e)

    def rtl(self, v: int) -> None:
        f = self.ctx
        f.state.following[v] = False
        self._spawn(f.links[v].action.return_to_launch(), f"rtl {f.links[v].name}")

    def land(self, v: int) -> None:
        f = self.ctx
        f.state.following[v] = False
        self._spawn(f.links[v].action.land(), f"land {f.links[v].name}")
