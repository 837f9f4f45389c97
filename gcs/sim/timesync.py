"""TIMESYNC of a simulated vehicle, answered on its own clock.

A request (``tc1 == 0``) is answered with ``tc1`` = the vehicle's time in nanoseconds since
boot (simulated, so it runs ``speedup`` times faster than the wall clock) and ``ts1`` echoed,
as PX4 and ArduPilot answer it; a client estimates the vehicle's clock offset from that.
"""

from __future__ import annotations


def reply(request_tc1: int, request_ts1: int, vehicle_t_s: float) -> tuple[int, int] | None:
    """(tc1, ts1) of the answer to a TIMESYNC, or None when it is itself an answer."""
    if request_tc1 != 0:
        return None
    return int(vehicle_t_s * 1e9), int(request_ts1)
