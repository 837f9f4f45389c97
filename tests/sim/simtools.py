"""Helpers for the simulator tests: virtual time, waiting, a raw asyncio MAVLink client."""

from __future__ import annotations

import asyncio
import functools
import math
from collections.abc import Awaitable, Callable

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.core.clock import run_virtual


def in_virtual_time(test):
    """Run an async test on :class:`gcs.core.clock.VirtualTimeLoop`: sleeps and timeouts take
    no wall time. Sound for in-process vehicles and for the simulator's own loopback UDP with
    a client in the same loop (a loopback datagram is readable as soon as it is sent); never
    for MAVSDK, whose threads live on the wall clock."""

    @functools.wraps(test)
    def run(*args, **kwargs):
        return run_virtual(lambda: test(*args, **kwargs))

    return run


async def wait_until(
    predicate: Callable[[], Awaitable[bool]], *, timeout_s: float, what: str, poll_s: float = 0.05
) -> None:
    """Poll an async predicate until it is true; fail the test naming ``what`` on timeout."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while True:
        if await predicate():
            return
        if loop.time() > deadline:
            pytest.fail(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(poll_s)


class RawClient(asyncio.DatagramProtocol):
    """A minimal asyncio MAVLink 2 ground station on one UDP port (pymavlink encoding)."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
        self.mav.robust_parsing = True
        self.queue: asyncio.Queue = asyncio.Queue()
        self.peer = None
        self.transport = None
        self.received: list = []

    @classmethod
    async def listen(cls, port: int) -> RawClient:
        loop = asyncio.get_running_loop()
        _t, proto = await loop.create_datagram_endpoint(cls, local_addr=("127.0.0.1", port))
        return proto

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data, addr) -> None:
        self.peer = addr
        for m in self.mav.parse_buffer(data) or []:
            m._wall = asyncio.get_running_loop().time()
            self.received.append(m)
            self.queue.put_nowait(m)

    def send(self, msg) -> None:
        assert self.peer is not None, "no vehicle heard yet"
        self.transport.sendto(msg.pack(self.mav), self.peer)
        self.mav.seq = (self.mav.seq + 1) % 256

    async def recv(self, mtype: str | tuple[str, ...], *, timeout_s: float = 5.0, cond=None):
        """Next message of ``mtype`` (optionally satisfying ``cond``), failing on timeout."""
        types = (mtype,) if isinstance(mtype, str) else mtype
        try:
            async with asyncio.timeout(timeout_s):
                while True:
                    m = await self.queue.get()
                    if m.get_type() in types and (cond is None or cond(m)):
                        return m
        except TimeoutError:
            pytest.fail(f"no {types} within {timeout_s} s")

    def drain(self) -> None:
        while not self.queue.empty():
            self.queue.get_nowait()

    async def command(self, command: int, *params: float, sysid: int = 1, timeout_s=3.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(sysid, 1, command, 0, *p))
        return await self.recv("COMMAND_ACK", cond=lambda m: m.command == command,
                               timeout_s=timeout_s)

    def close(self) -> None:
        self.transport.close()


def horizontal_distance_m(lat1, lon1, lat2, lon2) -> float:
    import pymap3d

    e, n, _ = pymap3d.geodetic2enu(lat2, lon2, 0.0, lat1, lon1, 0.0)
    return math.hypot(e, n)
