"""Many vehicles from one process: connect, identify, keep each one's state alive.

``async with Fleet(endpoints) as fleet:`` opens one MAVSDK instance per endpoint URL, waits until
the expected vehicles have shown up (heartbeat + autopilot type), orders them (endpoint order,
then system id — the k-th vehicle of a plan flies on the k-th), wraps each in a
:class:`~gcs.link.MavsdkLink` with the right :class:`~gcs.autopilot.Autopilot` and runs
every link's telemetry tasks in one ``TaskGroup`` owned by the fleet. Leaving the block (normally,
on error or on Ctrl-C/cancellation) cancels those tasks and destroys the MAVSDK instances, so
nothing keeps running.

:class:`LinkFleet` is the part that does not know MAVSDK: it runs any :class:`VehicleLink`
(in-process simulated vehicles in virtual time, in tests) the same way.

Time: ``fleet.now_s()`` is the fleet's clock in *vehicle* seconds. By default it follows the
vehicles' own clocks (:class:`~gcs.fly.vclock.VehicleClock`), so a simulator at any speedup stays
on plan; ``time_scale=`` fixes it to that many vehicle seconds per wall second instead.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import weakref
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from concurrent.futures.thread import _worker

from gcs.autopilot import AUTOPILOTS, PX4
from gcs.errors import InputError, VehicleTimeout
from gcs.fly.vclock import ScaledClock, VehicleClock
from gcs.link import MavsdkLink, VehicleLink

log = logging.getLogger(__name__)

_mavsdk_log_routed = False


def route_mavsdk_logging() -> None:
    """Send MAVSDK's own log lines to Python logging (they print to stdout otherwise)."""
    global _mavsdk_log_routed
    if _mavsdk_log_routed:
        return
    from mavsdk.logging import LogLevel, log_subscribe

    mlog = logging.getLogger("mavsdk")
    levels = {LogLevel.DEBUG: logging.DEBUG, LogLevel.INFO: logging.DEBUG,
              LogLevel.WARN: logging.INFO, LogLevel.ERROR: logging.WARNING}

    def on_log(level, message, _file, _line):
        mlog.log(levels.get(level, logging.INFO), "%s", message)
        return True

    log_subscribe(on_log)
    _mavsdk_log_routed = True


def sitl_endpoints(count: int, base_port: int = 14540) -> list[str]:
    """PX4-SITL-style endpoints: vehicle i sends to UDP ``base_port + i``."""
    if count < 1:
        raise InputError(f"--sitl needs at least 1 vehicle, got {count}")
    return [f"udpin://0.0.0.0:{base_port + i}" for i in range(count)]


class FleetExecutor(ThreadPoolExecutor):
    """The loop's default executor while a fleet is open (MAVSDK runs its blocking calls there).

    Counts calls in flight, so the fleet can let them finish before it destroys the MAVSDK
    instances (destroying one under a running call can leave that call stuck), and uses daemon
    threads with a bounded join, so a C call that never returns cannot hang the process exit.
    """

    def __init__(self, max_workers: int):
        super().__init__(max_workers=max_workers, thread_name_prefix="mavsdk")
        self._count_lock = threading.Lock()
        self.in_flight = 0

    def submit(self, fn, /, *args, **kwargs):
        fut = super().submit(fn, *args, **kwargs)
        with self._count_lock:
            self.in_flight += 1
        fut.add_done_callback(self._done)
        return fut

    def _done(self, _fut) -> None:
        with self._count_lock:
            self.in_flight -= 1

    def _adjust_thread_count(self) -> None:
        # As ThreadPoolExecutor's, but daemon threads not registered for the exit-time join.
        if self._idle_semaphore.acquire(timeout=0):
            return

        def weakref_cb(_, q=self._work_queue):
            q.put(None)

        if len(self._threads) < self._max_workers:
            t = threading.Thread(
                name=f"{self._thread_name_prefix}_{len(self._threads)}", target=_worker,
                args=(weakref.ref(self, weakref_cb), self._work_queue, self._initializer,
                      self._initargs), daemon=True)
            t.start()
            self._threads.add(t)  # type: ignore[attr-defined]

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        super().shutdown(wait=False, cancel_futures=cancel_futures)
        if wait:
            for t in list(self._threads):
                t.join(timeout=2.0)


class _RawSink(asyncio.DatagramProtocol):
    def __init__(self, callback: Callable[[bytes], None]):
        self.callback = callback

    def datagram_received(self, data, addr):
        self.callback(data)


class LinkFleet:
    """Vehicle links, their telemetry tasks, and the fleet clock.

    ``async with LinkFleet(links) as fleet:`` runs every link's :meth:`VehicleLink.run` in one
    ``TaskGroup`` and waits for the first heartbeat of each; leaving the block cancels them.

    Parameters
    ----------
    links : sequence of VehicleLink
    time_scale : float, optional
        Fixed vehicle seconds per loop second; None (default): follow the vehicles' clocks.
    heartbeat_timeout_s : float
        A vehicle whose heartbeats stop for this long (vehicle seconds) is shown as lost.
    progress : callable, optional
        ``progress(text)`` for long waits.
    """

    def __init__(self, links: Sequence[VehicleLink] = (), *, time_scale: float | None = None,
                 heartbeat_timeout_s: float = 2.5,
                 progress: Callable[[str], None] | None = None):
        if time_scale is not None and not time_scale > 0:
            raise InputError(f"--time-scale must be > 0, got {time_scale}")
        self.links: list[VehicleLink] = list(links)
        self.fixed_scale = time_scale
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.progress = progress or (lambda text: None)
        self._stack = contextlib.AsyncExitStack()
        self._tasks: list[asyncio.Task] = []
        self.clock: VehicleClock | ScaledClock | None = None

    # ---- clock -------------------------------------------------------------------------

    def _clock(self) -> VehicleClock | ScaledClock:
        if self.clock is None:
            self.clock = ScaledClock(self.fixed_scale) if self.fixed_scale is not None \
                else VehicleClock([x.telemetry.state for x in self.links])
        return self.clock

    @property
    def time_scale(self) -> float:
        """Vehicle seconds per loop second, as measured (or as fixed)."""
        return self._clock().rate()

    def now_s(self) -> float:
        """Fleet clock, vehicle seconds since the fleet opened (or since :meth:`zero_clock`)."""
        return self._clock().now_s()

    def zero_clock(self) -> None:
        """Make now t = 0 of the fleet clock (the plan's common start)."""
        self._clock().zero()

    def age_s(self, stamp: float) -> float:
        """Age in vehicle seconds of a loop-clock stamp."""
        return self._clock().age_s(stamp)

    async def sleep(self, vehicle_s: float) -> None:
        await self._clock().sleep(vehicle_s)

    def __getitem__(self, k: int) -> VehicleLink:
        return self.links[k]

    def __len__(self) -> int:
        return len(self.links)

    def by_name(self, name: str) -> VehicleLink:
        for link in self.links:
            if link.name == name:
                return link
        raise KeyError(name)

    def links_by_endpoint(self) -> dict[int, list[VehicleLink]]:
        """Links grouped by the index of the endpoint they were found on (0 if not known)."""
        out: dict[int, list[VehicleLink]] = {}
        for link in self.links:
            out.setdefault(int(getattr(link, "endpoint", 0)), []).append(link)
        return out

    # ---- lifecycle ---------------------------------------------------------------------

    async def __aenter__(self):
        try:
            await self._open()
        except BaseException:
            await self._stack.aclose()
            raise
        return self

    async def __aexit__(self, *exc) -> None:
        await self._stack.aclose()

    async def _open(self) -> None:
        await self._run_links()

    async def _run_links(self) -> None:
        tg = asyncio.TaskGroup()
        await self._stack.enter_async_context(tg)
        # Registered after the group is entered, so it runs first on exit: the link tasks are
        # endless by design, the group would otherwise wait for them forever.
        self._stack.callback(self._cancel_tasks)
        for link in self.links:
            self._tasks.append(tg.create_task(link.run(self.heartbeat_timeout_s),
                                              name=f"link-{link.name}"))
        self._clock()
        await self.wait_for(lambda: all(x.telemetry.state.link_alive for x in self.links),
                            what="first heartbeat from every vehicle", timeout_s=10.0)

    def _cancel_tasks(self) -> None:
        for t in self._tasks:
            t.cancel()

    # ---- waiting -----------------------------------------------------------------------

    async def wait_for(self, predicate: Callable[[], bool], *, what: str, timeout_s: float,
                       poll_s: float = 0.05, vehicle: str = "fleet") -> None:
        """Wait (loop ``timeout_s``) until ``predicate()`` holds, else :class:`VehicleTimeout`."""
        try:
            async with asyncio.timeout(timeout_s):
                # The state is written by the link tasks; polling it is simpler than an Event
                # per predicate and costs nothing at this rate.
                while not predicate():  # noqa: ASYNC110
                    await asyncio.sleep(poll_s)
        except TimeoutError:
            raise VehicleTimeout(vehicle, f"{what}: not reached within {timeout_s:g} s") \
                from None


class Fleet(LinkFleet):
    """A set of vehicles reached through MAVSDK, with their live state.

    Parameters
    ----------
    endpoints : sequence of str
        MAVSDK connection URLs (``udpin://0.0.0.0:14540``, ``tcpout://127.0.0.1:5760``, ...).
    per_endpoint : int or sequence of int
        How many vehicles to expect on each endpoint (several share one port with their own
        system ids).
    names : sequence of str, optional
        Vehicle names in fleet order; default ``v<system id>``.
    time_scale : float, optional
        Fixed vehicle seconds per wall second; None (default): follow the vehicles' clocks.
    heartbeat_timeout_s : float
        A vehicle whose heartbeats stop for this long (vehicle seconds) is shown as lost.
    discover_timeout_s : float
        How long to wait for all vehicles to appear, wall seconds.
    raw_sink : callable, optional
        ``raw_sink(endpoint_index, datagram)`` receives every MAVLink datagram the vehicles on
        that endpoint send (through MAVSDK forwarding), for ``.tlog`` files.
    progress : callable, optional
        ``progress(text)`` for long waits.
    """

    def __init__(
        self,
        endpoints: Sequence[str],
        *,
        per_endpoint: int | Sequence[int] = 1,
        names: Sequence[str] | None = None,
        time_scale: float | None = None,
        heartbeat_timeout_s: float = 2.5,
        discover_timeout_s: float = 60.0,
        command_timeout_s: float = 5.0,
        raw_sink: Callable[[int, bytes], None] | None = None,
        progress: Callable[[str], None] | None = None,
    ):
        super().__init__(time_scale=time_scale, heartbeat_timeout_s=heartbeat_timeout_s,
                         progress=progress)
        if not endpoints:
            raise InputError("no vehicle endpoints given (use --connect URL... or --sitl N)")
        self.endpoints = list(endpoints)
        counts = [per_endpoint] * len(endpoints) if isinstance(per_endpoint, int) \
            else list(per_endpoint)
        if len(counts) != len(self.endpoints) or min(counts) < 1:
            raise InputError("per_endpoint must give a count >= 1 for each endpoint")
        self.counts = counts
        self.names = list(names) if names is not None else None
        if self.names is not None and len(self.names) != sum(counts):
            raise InputError(
                f"{len(self.names)} vehicle names for {sum(counts)} expected vehicles")
        self.discover_timeout_s = discover_timeout_s
        self.command_timeout_s = command_timeout_s
        self.raw_sink = raw_sink

    async def _open(self) -> None:
        from mavsdk.asyncio import (
            ComponentType,
            Configuration,
            ForwardingOption,
            Mavsdk,
            MavsdkConnectionError,
        )

        route_mavsdk_logging()
        n = sum(self.counts)
        loop = asyncio.get_running_loop()
        # MAVSDK runs each blocking C call in the default executor: size it so one slow
        # vehicle's command does not queue the others (a few calls in flight per vehicle).
        executor = FleetExecutor(max_workers=8 + 4 * n)
        loop.set_default_executor(executor)
        self._executor = executor
        self._stack.callback(executor.shutdown, wait=False, cancel_futures=True)

        instances = []
        for k, url in enumerate(self.endpoints):
            m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
            self._stack.callback(m.destroy)
            fwd = ForwardingOption.ON if self.raw_sink else ForwardingOption.OFF
            try:
                await m.add_any_connection(url, fwd)
            except MavsdkConnectionError as e:
                raise InputError(f"cannot open vehicle endpoint {url}: {e}") from e
            if self.raw_sink:
                sink = self.raw_sink
                transport, _ = await loop.create_datagram_endpoint(
                    lambda k=k, sink=sink: _RawSink(lambda data: sink(k, data)),  # type: ignore[misc]
                    local_addr=("127.0.0.1", 0))
                self._stack.callback(transport.close)
                port = transport.get_extra_info("sockname")[1]
                await m.add_any_connection(f"udpout://127.0.0.1:{port}", ForwardingOption.ON)
            instances.append(m)

        # Runs after the link tasks are gone and before the MAVSDK instances are destroyed.
        self._stack.push_async_callback(self._let_calls_finish)
        found = await self._discover(instances)
        for idx, (k, sysid, system, kind) in enumerate(found):
            name = self.names[idx] if self.names else f"v{sysid}"
            self.links.append(MavsdkLink(system, name, sysid, AUTOPILOTS.get(kind, PX4), endpoint=k,
                                         command_timeout_s=self.command_timeout_s,
                                         time_scale=self.fixed_scale or 1.0))
        await self._run_links()

    async def _let_calls_finish(self, timeout_s: float = 5.0) -> None:
        try:
            async with asyncio.timeout(timeout_s):
                while self._executor.in_flight > 0:  # noqa: ASYNC110 - counter set by threads
                    await asyncio.sleep(0.05)
        except TimeoutError:
            log.info("fleet: %d MAVSDK call(s) still running at close", self._executor.in_flight)

    async def _discover(self, instances) -> list[tuple[int, int, object, str]]:
        """Wait until every endpoint shows its expected number of autopilots."""
        want = sum(self.counts)
        self.progress(f"connecting: waiting for {want} vehicle(s) on "
                      f"{len(self.endpoints)} endpoint(s)")
        deadline_s = self.discover_timeout_s
        seen: dict[int, dict[int, tuple[object, str]]] = {k: {} for k in range(len(instances))}
        try:
            async with asyncio.timeout(deadline_s):
                while True:
                    for k, m in enumerate(instances):
                        for s in await m.get_systems():
                            if not await s.has_autopilot() or not await s.is_connected():
                                continue
                            sysid = await s.get_system_id()
                            kind = (await s.autopilot_type()).name.lower()
                            if kind in ("unknown",):
                                continue  # heartbeat with autopilot type not seen yet
                            if sysid not in seen[k]:
                                seen[k][sysid] = (s, kind)
                                self.progress(f"connecting: {self.endpoints[k]}: system id "
                                              f"{sysid} ({kind})")
                    if all(len(seen[k]) >= self.counts[k] for k in seen):
                        break
                    await asyncio.sleep(0.2)
        except TimeoutError:
            missing = [f"{self.endpoints[k]} ({len(seen[k])}/{self.counts[k]})"
                       for k in seen if len(seen[k]) < self.counts[k]]
            raise VehicleTimeout(", ".join(missing),
                                 f"no vehicle found within {deadline_s:g} s") from None
        out = []
        for k in range(len(instances)):
            for sysid in sorted(seen[k])[: self.counts[k]]:
                s, kind = seen[k][sysid]
                out.append((k, sysid, s, kind))
        return out
