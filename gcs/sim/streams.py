"""Which telemetry a simulated vehicle streams, how often, and when each message is due.

Rates are in simulated seconds (as PX4 SITL in lockstep). A client changes them with
SET_MESSAGE_INTERVAL (or ArduPilot's REQUEST_DATA_STREAM groups); a quiet vehicle (a bare
ArduPilot port) starts with only HEARTBEAT. Successive messages of a stream keep their average
rate through small delays, but after a stall the catch-up is not bunched.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.autopilot import MAV_RESULT

M = mavlink  # message ids below read as M.MAVLINK_MSG_ID_...

#: Default stream rates in simulated Hz; ``None`` entries use the telemetry rate.
DEFAULT_RATES_HZ: dict[int, float | None] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: None,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: None,
    M.MAVLINK_MSG_ID_ATTITUDE: None,
    M.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
}

#: REQUEST_DATA_STREAM groups (ArduPilot's SRn_* streams) -> messages.
DATA_STREAMS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_GPS_RAW_INT,
        M.MAVLINK_MSG_ID_MISSION_CURRENT,
    ),
    M.MAV_DATA_STREAM_POSITION: (
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    ),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (
        M.MAVLINK_MSG_ID_BATTERY_STATUS, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_HOME_POSITION,
    ),
}  # fmt: skip


@dataclass
class Stream:
    interval_s: float  # simulated seconds; 0 = off
    next_s: float = 0.0


class StreamStats:
    """Counters for the benchmark: stream messages sent on time and late."""

    def __init__(self) -> None:
        self.sent = 0
        self.late = 0


class Streams:
    """The stream table of one vehicle.

    Parameters
    ----------
    known : iterable of int
        Message ids the vehicle can send (others are refused with UNSUPPORTED).
    telemetry_rate_hz : float
        Rate of the position/attitude streams, simulated Hz.
    quiet : bool
        Start with only HEARTBEAT.
    home_streamed : bool
        HOME_POSITION is streamed by default (PX4) rather than only sent when asked (ArduPilot).
    never_streamed : iterable of int
        Messages that can be requested once but never streamed (AUTOPILOT_VERSION).
    """

    def __init__(self, known: Iterable[int], *, telemetry_rate_hz: float = 10.0,
                 quiet: bool = False, home_streamed: bool = True,
                 never_streamed: Iterable[int] = ()):
        self.known = frozenset(known)
        self.never_streamed = frozenset(never_streamed)
        self.telemetry_rate_hz = telemetry_rate_hz
        self.home_streamed = home_streamed
        self.stats = StreamStats()
        self.table: dict[int, Stream] = {}
        for msg_id in DEFAULT_RATES_HZ:
            hz = self.default_hz(msg_id)
            on = not quiet or msg_id == M.MAVLINK_MSG_ID_HEARTBEAT
            self.table[msg_id] = Stream(1.0 / hz if on and hz > 0 else 0.0)

    def default_hz(self, msg_id: int) -> float:
        if msg_id == M.MAVLINK_MSG_ID_HOME_POSITION and not self.home_streamed:
            return 0.0  # ArduPilot sends HOME_POSITION only when it changes or is requested
        hz = DEFAULT_RATES_HZ.get(msg_id, 0.0)
        return self.telemetry_rate_hz if hz is None else hz

    def due(self, now_s: float, min_interval_s: float) -> Iterator[int]:
        """Message ids due at ``now_s`` (simulated s), each scheduled on as it is yielded."""
        for msg_id, st in self.table.items():
            if st.interval_s <= 0.0 or now_s < st.next_s:
                continue
            interval = max(st.interval_s, min_interval_s)
            if st.next_s > 0.0 and now_s - st.next_s > interval:
                self.stats.late += 1
            self.stats.sent += 1
            # Keep the average rate through small delays, but after a stall do not bunch the
            # catch-up: successive messages stay at least half an interval apart.
            nxt = st.next_s + interval if st.next_s > 0 else now_s + interval
            st.next_s = max(nxt, now_s + 0.5 * interval)
            yield msg_id

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        """SET_MESSAGE_INTERVAL: -1 off, 0 default, else microseconds; the MAV_RESULT."""
        if msg_id not in self.known or msg_id in self.never_streamed:
            return MAV_RESULT.UNSUPPORTED
        st = self.table.setdefault(msg_id, Stream(0.0))
        if interval_us < 0:
            st.interval_s = 0.0
        elif interval_us == 0:
            hz = self.default_hz(msg_id)
            st.interval_s = 1.0 / hz if hz > 0 else 0.0
        else:
            st.interval_s = interval_us / 1e6
        st.next_s = 0.0
        return MAV_RESULT.ACCEPTED

    def interval_us(self, msg_id: int) -> int | None:
        """GET_MESSAGE_INTERVAL: microseconds, -1 when off, None when unknown."""
        st = self.table.get(msg_id)
        if st is None:
            return None
        return int(st.interval_s * 1e6) if st.interval_s > 0 else -1

    def request_data_stream(self, stream_id: int, rate_hz: float, start: bool) -> None:
        """REQUEST_DATA_STREAM (0 = every group)."""
        groups = DATA_STREAMS.keys() if stream_id == 0 else [stream_id]
        for g in groups:
            for msg_id in DATA_STREAMS.get(g, ()):
                self.set_interval(msg_id, 1e6 / rate_hz if start and rate_hz > 0 else -1)
