"""MAVLink 2 over UDP for one simulated vehicle: who gets what, and what is received.

Like PX4 SITL, the vehicle sends its streams to a fixed target (``target_host:port``) from its own
socket, and answers whoever talks to it at the address the request came from; any peer heard in
the last few seconds also gets the streams (so QGroundControl or MAVProxy can connect with
``udpout`` to the vehicle's own port too).

Stream intervals are in simulated seconds (as PX4 SITL in lockstep), so at ``speedup`` K a 10 Hz
stream arrives 10 K times per wall second, capped at :data:`MAX_WALL_RATE_HZ` per stream.

:class:`VehicleEndpoint` only routes: the messages come from :mod:`gcs.sim.telemetry`, the
stream table from :mod:`gcs.sim.streams`, commands go through :mod:`gcs.sim.commands`, the
parameter, mission, FTP and TIMESYNC protocols have their own modules. The fleet drives it with
:meth:`VehicleEndpoint.tick`; it holds no clock of its own and sends through a callable, so tests
can run it without sockets.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.autopilot import MAV_SEVERITY
from gcs.sim.autopilot import SimAutopilot
from gcs.sim.commands import Command, from_command_int, from_command_long, run_command
from gcs.sim.events import Event, EventKind
from gcs.sim.ftp import nak_payload
from gcs.sim.missionlink import MissionServer
from gcs.sim.paramlink import ParamLink
from gcs.sim.setpoints import from_global_int, from_local_ned
from gcs.sim.streams import Streams, StreamStats
from gcs.sim.telemetry import Telemetry
from gcs.sim.timesync import reply as timesync_reply

log = logging.getLogger(__name__)

#: No stream is sent more often than this per wall second, whatever the speedup.
MAX_WALL_RATE_HZ = 50.0
#: A peer that has not sent anything for this many wall seconds stops getting streams.
PEER_TIMEOUT_S = 5.0

Address = tuple[str, int]

__all__ = ["MAX_WALL_RATE_HZ", "StreamStats", "UdpLink", "VehicleEndpoint"]


class _Sink:
    """File-like object pymavlink writes packed messages into."""

    def __init__(self) -> None:
        self.buf = b""

    def write(self, data: bytes) -> None:
        self.buf = data


class VehicleEndpoint:
    """MAVLink protocol for one :class:`~gcs.sim.autopilot.SimAutopilot`.

    Parameters
    ----------
    autopilot : SimAutopilot
        The vehicle logic it speaks for.
    send : callable(bytes, Address)
        Puts one datagram on the wire.
    target : Address
        Where streams always go (host, port).
    telemetry_rate_hz : float
        Rate of GLOBAL_POSITION_INT, LOCAL_POSITION_NED and ATTITUDE, simulated Hz.
    quiet : bool
        Start with only HEARTBEAT streaming (as a bare ArduPilot serial port does) until the
        client asks with SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM.
    speedup : float
        Simulated seconds per wall second (for the wall-rate cap).
    unix_epoch_s : float
        Unix time at boot, for SYSTEM_TIME.
    """

    def __init__(
        self,
        autopilot: SimAutopilot,
        send: Callable[[bytes, Address], None],
        target: Address,
        *,
        telemetry_rate_hz: float = 10.0,
        quiet: bool = False,
        speedup: float = 1.0,
        unix_epoch_s: float = 0.0,
    ):
        self.ap = autopilot
        self._send_raw = send
        self.target = target
        self.speedup = speedup
        self._sink = _Sink()
        self.mav = mavlink.MAVLink(self._sink, srcSystem=autopilot.system_id, srcComponent=1)
        self.mav.robust_parsing = True
        self.telemetry = Telemetry(autopilot, self.mav, unix_epoch_s=unix_epoch_s)
        self.streams = Streams(
            self.telemetry.builders, telemetry_rate_hz=telemetry_rate_hz, quiet=quiet,
            home_streamed=autopilot.firmware.streams_home_position,
            never_streamed=(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,),
        )  # fmt: skip
        self.peers: dict[Address, float] = {}
        #: Further fixed destinations of the streams (e.g. the shared GCS port 14550).
        self.extra_targets: list[Address] = []
        self.silent_until_s = -math.inf  # fault: link silence (simulated time)
        self._wall_s = 0.0
        self.missions = MissionServer(autopilot, self.mav, self.send, self.text,
                                      self.telemetry.mission_current)
        self.params = ParamLink(autopilot, self.mav, self.send, self.text)
        self._handlers: dict[str, Callable[[Any, Address], None]] = {
            **self.params.handlers,
            "COMMAND_LONG": lambda m, a: self._command(from_command_long(m), m, a),
            "COMMAND_INT": lambda m, a: self._command(from_command_int(m), m, a),
            "REQUEST_DATA_STREAM": self._on_request_data_stream,
            "MANUAL_CONTROL": self._on_manual_control,
            "SET_POSITION_TARGET_LOCAL_NED": lambda m, a: from_local_ned(self.ap.setpoints, m),
            "SET_POSITION_TARGET_GLOBAL_INT": lambda m, a: from_global_int(self.ap.setpoints, m),
            "FILE_TRANSFER_PROTOCOL": self._on_file_transfer_protocol,
            "TIMESYNC": self._on_timesync,
        }

    @property
    def stats(self) -> StreamStats:
        return self.streams.stats

    # --- sending -------------------------------------------------------------------------------
    @property
    def silent(self) -> bool:
        return self.ap.vehicle.t_s < self.silent_until_s

    def _pack(self, msg) -> bytes:
        self.mav.send(msg)
        return self._sink.buf

    def send(self, msg, to: Address | None = None) -> None:
        """Send ``msg`` to ``to``, or to the target and every live peer."""
        if self.silent:
            return
        data = self._pack(msg)
        if to is not None:
            self._send_raw(data, to)
            return
        self._send_raw(data, self.target)
        for addr in self.extra_targets:
            self._send_raw(data, addr)
        for addr, seen in self.peers.items():
            if (addr != self.target and addr not in self.extra_targets
                    and self._wall_s - seen < PEER_TIMEOUT_S):
                self._send_raw(data, addr)

    def text(self, text: str, severity: int = MAV_SEVERITY.INFO) -> None:
        self.send(self.mav.statustext_encode(severity, text.encode()[:50]))

    # --- the periodic work ---------------------------------------------------------------------
    def tick(self, wall_s: float) -> None:
        """Send due streams and events, retry mission transfers; ``wall_s`` is monotonic time."""
        self._wall_s = wall_s
        for ev in self.ap.vehicle.pop_events():
            self._event(ev)
        builders = self.telemetry.builders
        for msg_id in self.streams.due(self.ap.vehicle.t_s, self.speedup / MAX_WALL_RATE_HZ):
            self.send(builders[msg_id]())
        self.missions.tick(wall_s)

    def _event(self, ev: Event) -> None:
        t = self.telemetry
        if ev.kind is EventKind.TEXT:
            self.text(ev.text, ev.severity)
        elif ev.kind is EventKind.REACHED:
            self.send(self.mav.mission_item_reached_encode(ev.seq))
        elif ev.kind is EventKind.CURRENT:
            self.send(t.mission_current())
        elif ev.kind is EventKind.HOME:
            self.send(t.home_position())
        elif ev.kind in (EventKind.MODE, EventKind.LANDED):
            self.send(t.heartbeat())
            self.send(t.extended_sys_state())

    # --- receiving -----------------------------------------------------------------------------
    def datagram(self, data: bytes, addr: Address, wall_s: float) -> None:
        """Handle one received datagram from ``addr``."""
        self._wall_s = wall_s
        if self.silent:
            return
        try:
            msgs = self.mav.parse_buffer(data) or []
        except mavlink.MAVError as e:
            log.debug("vehicle %d: bad datagram from %s: %s", self.ap.system_id, addr, e)
            return
        self.peers[addr] = wall_s
        for msg in msgs:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                continue
            target = getattr(msg, "target_system", None)
            if target not in (None, 0, self.ap.system_id):
                continue
            handler = self._handlers.get(kind)
            if handler is not None:
                handler(msg, addr)
            else:
                self.missions.handle(msg, addr, wall_s)

    def _command(self, c: Command, msg, addr: Address) -> None:
        log.debug("vehicle %d: command %d %s frame %s", self.ap.system_id, c.command, c.p,
                  c.frame)
        result, follow_up = run_command(self, c)
        log.debug("vehicle %d: command %d -> result %d", self.ap.system_id, c.command, result)
        self.send(self.mav.command_ack_encode(c.command, result, 0, 0, msg.get_srcSystem(),
                                              msg.get_srcComponent()), addr)
        if follow_up is not None:
            self.send(follow_up, addr)

    def _on_request_data_stream(self, msg, addr: Address) -> None:
        self.streams.request_data_stream(msg.req_stream_id, msg.req_message_rate,
                                         bool(msg.start_stop))

    def _on_manual_control(self, msg, addr: Address) -> None:
        def axis(v: int, default: float) -> float:
            return default if v == 32767 else max(-1.0, min(1.0, v / 1000.0))

        self.ap.sticks.set(axis(msg.x, 0.0), axis(msg.y, 0.0), axis(msg.z, 0.5),
                             axis(msg.r, 0.0))

    def _on_file_transfer_protocol(self, msg, addr: Address) -> None:
        self.send(self.mav.file_transfer_protocol_encode(
            0, msg.get_srcSystem(), msg.get_srcComponent(), nak_payload(bytes(msg.payload))),
            addr)

    def _on_timesync(self, msg, addr: Address) -> None:
        answer = timesync_reply(msg.tc1, msg.ts1, self.ap.vehicle.t_s)
        if answer is not None:
            self.send(self.mav.timesync_encode(*answer), addr)


class UdpLink(asyncio.DatagramProtocol):
    """The asyncio socket of one vehicle, feeding a :class:`VehicleEndpoint`."""

    def __init__(self, clock: Callable[[], float]):
        self.clock = clock
        self.endpoint: VehicleEndpoint | None = None
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        if self.endpoint is not None:
            self.endpoint.datagram(data, (addr[0], addr[1]), self.clock())

    def error_received(self, exc: Exception) -> None:
        # ICMP "port unreachable" while no client listens yet: normal for UDP streaming.
        log.debug("udp error: %s", exc)

    def sendto(self, data: bytes, addr: Address) -> None:
        if self.transport is not None and not self.transport.is_closing():
            self.transport.sendto(data, addr)
