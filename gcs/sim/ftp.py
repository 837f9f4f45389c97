"""MAVLink FTP of a simulated vehicle: there is none, and it says so at once.

Every FILE_TRANSFER_PROTOCOL request is NAKed with "unknown command", so clients (MAVSDK's
parameter and mission plugins try FTP first) fall back to the parameter and mission protocols
without waiting for timeouts.
"""

from __future__ import annotations

#: FTP opcode of a NAK, and the error "unknown command" (MAVLink FTP spec).
OP_NAK = 129
ERR_UNKNOWN_COMMAND = 7


def nak_payload(request: bytes) -> list[int]:
    """The 251-byte FTP payload refusing ``request`` (sequence + 1, same session)."""
    seq = (request[0] | request[1] << 8) + 1
    nak = bytearray(251)
    nak[0:2] = (seq & 0xFFFF).to_bytes(2, "little")
    nak[2] = request[2]  # session
    nak[3] = OP_NAK
    nak[4] = 1  # size: one byte of data, the error code
    nak[5] = request[3]  # the opcode refused
    nak[12] = ERR_UNKNOWN_COMMAND
    return list(nak)
