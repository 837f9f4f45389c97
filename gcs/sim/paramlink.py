"""The parameter protocol of one simulated vehicle: PARAM_REQUEST_LIST / _READ, PARAM_SET.

Integer parameters travel the way each autopilot puts them in PARAM_VALUE's float: PX4 copies
the int32's bytes (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), ArduPilot casts the value.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from gcs.autopilot import MAV_PARAM_TYPE, MAV_SEVERITY
from gcs.sim.autopilot import SimAutopilot

Address = tuple[str, int]


class ParamLink:
    """Vehicle side of the parameter protocol.

    Parameters
    ----------
    autopilot : SimAutopilot
        Where the parameters live.
    mav : pymavlink MAVLink
        Encoder of the vehicle's link.
    send : callable(message, Address | None)
    text : callable(str, severity)
        Sends a STATUSTEXT.
    """

    def __init__(self, autopilot: SimAutopilot, mav, send: Callable[[Any, Address | None], None],
                 text: Callable[[str, int], None]):
        self.ap = autopilot
        self.mav = mav
        self.send = send
        self.text = text
        self.handlers: dict[str, Callable[[Any, Address], None]] = {
            "PARAM_REQUEST_LIST": self._on_request_list,
            "PARAM_REQUEST_READ": self._on_request_read,
            "PARAM_SET": self._on_set,
        }

    def value_message(self, name: str):
        """PARAM_VALUE of ``name``."""
        ap = self.ap
        names = list(ap.vehicle.params)
        value, kind = ap.vehicle.params[name]
        if kind == MAV_PARAM_TYPE.INT32 and ap.firmware.params_bytewise:
            wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        else:
            wire = float(value)
        return self.mav.param_value_encode(name.encode(), wire, kind, len(names),
                                           names.index(name))

    def _on_request_list(self, msg, addr: Address) -> None:
        for name in self.ap.vehicle.params:
            self.send(self.value_message(name), addr)

    def _on_request_read(self, msg, addr: Address) -> None:
        names = list(self.ap.vehicle.params)
        name = msg.param_id if msg.param_index < 0 else (
            names[msg.param_index] if msg.param_index < len(names) else None)
        if name in self.ap.vehicle.params:
            self.send(self.value_message(name), addr)

    def _on_set(self, msg, addr: Address) -> None:
        ap = self.ap
        name = msg.param_id
        if name not in ap.vehicle.params:
            self.text(f"Parameter {name} not found", MAV_SEVERITY.WARNING)
            return
        kind = ap.vehicle.params[name][1]
        value = msg.param_value
        if kind == MAV_PARAM_TYPE.INT32:
            if ap.firmware.params_bytewise and msg.param_type == MAV_PARAM_TYPE.INT32:
                value = struct.unpack("<i", struct.pack("<f", value))[0]
            else:
                value = round(value)
        ap.vehicle.set_param(name, value)
        self.send(self.value_message(name), addr)
