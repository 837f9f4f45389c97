"""The MAVLink mission protocol of one simulated vehicle (mission, fence and rally).

Upload: MISSION_COUNT -> MISSION_REQUEST_INT (or MISSION_REQUEST once the client answers with
legacy float MISSION_ITEMs) per item -> MISSION_ACK; lost items are re-requested every
:data:`TRANSFER_RETRY_S` wall seconds, and a resent last item gets the ACK again. Download:
MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT / MISSION_REQUEST -> the item.
MISSION_CLEAR_ALL and MISSION_SET_CURRENT. Items go to and come from the
:class:`~gcs.sim.autopilot.SimAutopilot`, which flies them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.sim.autopilot import SimAutopilot
from gcs.sim.mission import MissionItem, item_problem

#: Re-request an item after this many wall seconds, give up after this many tries.
TRANSFER_RETRY_S = 0.25
TRANSFER_RETRIES = 10
#: Largest mission accepted (MAV_MISSION_NO_SPACE above).
MAX_ITEMS = 1000

Address = tuple[str, int]


@dataclass
class _Upload:
    mission_type: int
    count: int
    items: list
    addr: Address
    last_wall_s: float
    retries: int = 0
    use_int: bool = True


class MissionServer:
    """Vehicle side of the mission protocol.

    Parameters
    ----------
    autopilot : SimAutopilot
        Where missions are stored and flown.
    mav : pymavlink MAVLink
        Encoder of the vehicle's link.
    send : callable(message, Address | None)
        Sends a message to an address (None: to everyone the link streams to).
    text : callable(str, severity)
        Sends a STATUSTEXT.
    current_msg : callable() -> MISSION_CURRENT message
    """

    def __init__(self, autopilot: SimAutopilot, mav, send: Callable, text: Callable,
                 current_msg: Callable):
        self.ap = autopilot
        self.mav = mav
        self.send = send
        self.text = text
        self._current_msg = current_msg
        self.reject_next_upload = False  # fault: refuse the next upload
        self._upload: _Upload | None = None
        self._last_upload_done: tuple[int, int] | None = None  # (type, count) for lost ACKs
        self._peer_ids = (255, 190)
        self._wall_s = 0.0

    def handle(self, msg, addr: Address, wall_s: float) -> bool:
        """Handle ``msg`` if it belongs to the mission protocol; False if it does not."""
        handler = getattr(self, "_on_" + msg.get_type().lower(), None)
        if handler is None:
            return False
        self._wall_s = wall_s
        handler(msg, addr)
        return True

    def tick(self, wall_s: float) -> None:
        """Retry a stalled upload (call periodically)."""
        self._wall_s = wall_s
        self._retry_upload()

    def _mission_ack(self, addr: Address, result: int, mission_type: int, msg) -> None:
        self.send(
            self.mav.mission_ack_encode(
                msg.get_srcSystem(), msg.get_srcComponent(), result, mission_type
            ),
            addr,
        )

    def _request_item(self, up: _Upload) -> None:
        seq = len(up.items)
        ts, tc = self._peer_ids
        if up.use_int:
            m = self.mav.mission_request_int_encode(ts, tc, seq, up.mission_type)
        else:
            m = self.mav.mission_request_encode(ts, tc, seq, up.mission_type)
        up.last_wall_s = self._wall_s
        self.send(m, up.addr)

    def _on_mission_count(self, msg, addr: Address) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        self._peer_ids = (msg.get_srcSystem(), msg.get_srcComponent())
        if self.reject_next_upload:
            self.reject_next_upload = False
            self._upload = None
            self.text("Mission upload rejected", mavlink.MAV_SEVERITY_CRITICAL)
            self._mission_ack(addr, mavlink.MAV_MISSION_DENIED, mission_type, msg)
            return
        if msg.count == 0:
            self.ap.set_mission(mission_type, [])
            self._upload = None
            self._mission_ack(addr, mavlink.MAV_MISSION_ACCEPTED, mission_type, msg)
            return
        if msg.count > MAX_ITEMS:
            self._mission_ack(addr, mavlink.MAV_MISSION_NO_SPACE, mission_type, msg)
            return
        self._upload = _Upload(mission_type, msg.count, [], addr, self._wall_s)
        self._request_item(self._upload)

    def _on_mission_item_int(self, msg, addr: Address) -> None:
        self._mission_item(MissionItem.from_int_message(msg), msg, addr, use_int=True)

    def _on_mission_item(self, msg, addr: Address) -> None:
        self._mission_item(MissionItem.from_float_message(msg), msg, addr, use_int=False)

    def _mission_item(self, item: MissionItem, msg, addr: Address, *, use_int: bool) -> None:
        up = self._upload
        if up is None:
            # Our ACK got lost and the client resends the last item: ACK again.
            if self._last_upload_done == (item.mission_type, item.seq + 1):
                self._mission_ack(addr, mavlink.MAV_MISSION_ACCEPTED, item.mission_type, msg)
            return
        up.use_int = use_int
        if item.mission_type != up.mission_type:
            self._mission_ack(addr, mavlink.MAV_MISSION_INVALID_SEQUENCE, up.mission_type, msg)
            self._upload = None
            return
        if item.seq != len(up.items):
            self._request_item(up)  # duplicate or out of order: ask again for the one we need
            return
        problem = item_problem(item)
        if problem is not None:
            self._mission_ack(addr, problem, up.mission_type, msg)
            self._upload = None
            return
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            self._request_item(up)
            return
        self.ap.set_mission(up.mission_type, up.items)
        self._last_upload_done = (up.mission_type, up.count)
        self._upload = None
        self._mission_ack(addr, mavlink.MAV_MISSION_ACCEPTED, up.mission_type, msg)

    def _retry_upload(self) -> None:
        up = self._upload
        if up is None or self._wall_s - up.last_wall_s < TRANSFER_RETRY_S:
            return
        up.retries += 1
        if up.retries > TRANSFER_RETRIES:
            self.text("Mission upload timed out", mavlink.MAV_SEVERITY_WARNING)
            self._upload = None
            return
        self._request_item(up)

    def _on_mission_request_list(self, msg, addr: Address) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        items = self.ap.executor.store.for_download(mission_type)
        self.send(
            self.mav.mission_count_encode(
                msg.get_srcSystem(), msg.get_srcComponent(), len(items), mission_type
            ),
            addr,
        )

    def _send_item(self, msg, addr: Address, *, use_int: bool) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        items = self.ap.executor.store.for_download(mission_type)
        if not 0 <= msg.seq < len(items):
            self._mission_ack(addr, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type, msg)
            return
        it = items[msg.seq]
        ts, tc = msg.get_srcSystem(), msg.get_srcComponent()
        current = 1 if msg.seq == self.ap.executor.store.current else 0
        if use_int:
            m = self.mav.mission_item_int_encode(
                ts, tc, it.seq, it.frame, it.command, current, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, mission_type,
            )  # fmt: skip
        else:
            x, y = it.float_xy()
            frame = {
                mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
            }.get(it.frame, it.frame)
            m = self.mav.mission_item_encode(
                ts, tc, it.seq, frame, it.command, current, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, x, y, it.z, mission_type,
            )  # fmt: skip
        self.send(m, addr)

    def _on_mission_request_int(self, msg, addr: Address) -> None:
        self._send_item(msg, addr, use_int=True)

    def _on_mission_request(self, msg, addr: Address) -> None:
        self._send_item(msg, addr, use_int=False)

    def _on_mission_clear_all(self, msg, addr: Address) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        types = (
            list(self.ap.executor.store.missions) if mission_type == mavlink.MAV_MISSION_TYPE_ALL
            else [mission_type]
        )
        for t in types:
            if t in self.ap.executor.store.missions:
                self.ap.set_mission(t, [])
        self._mission_ack(addr, mavlink.MAV_MISSION_ACCEPTED, mission_type, msg)

    def _on_mission_set_current(self, msg, addr: Address) -> None:
        self.ap.executor.jump_to(msg.seq)
        self.send(self._current_msg(), addr)
