"""The latest known state of one vehicle, as its link keeps it.

Times are the running event loop's clock (``loop.time()``): under an ordinary loop that is
``time.monotonic()``; under :class:`gcs.core.clock.VirtualTimeLoop` it is virtual time, so ages
and timeouts stay consistent in in-process tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class VehicleState:
    """Latest known state of one vehicle (loop-clock stamps, SI units)."""

    link_alive: bool = False
    last_heartbeat: float = -math.inf
    last_position: float = -math.inf
    armed: bool = False
    in_air: bool = False
    mode: str = "UNKNOWN"
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    alt_amsl_m: float = math.nan
    rel_alt_m: float = math.nan
    vel_ned_m_s: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    heading_deg: float = math.nan
    home: tuple[float, float, float] | None = None
    battery_pct: float = math.nan
    #: Pre-arm health as the autopilot reports it: global position estimate, home, armable.
    health_ok: bool = False
    health_note: str = "no health report yet"
    #: The vehicle's own clock: (its boot time in seconds, loop-clock stamp of that reading).
    vehicle_time: tuple[float, float] | None = None
    #: One-way link latency, vehicle clock to us and us to it, estimated by the link (half
    #: the quickest command round trip seen), s; 0 for an in-process vehicle.
    latency_s: float = 0.0
    #: Reported position accuracy (1-sigma, the receiver's or estimator's own figure, e.g.
    #: GPS_RAW_INT h_acc / v_acc), metres; NaN where the vehicle does not say.
    pos_accuracy_h_m: float = math.nan
    pos_accuracy_v_m: float = math.nan
    mission_current: int = -1
    mission_total: int = 0
    link_losses: int = 0
    events: list[tuple[float, str]] = field(default_factory=list)

    @property
    def has_position(self) -> bool:
        """A real position: finite, and not the 0, 0 that ArduPilot sends before its EKF has
        an origin."""
        return (math.isfinite(self.lat_deg) and math.isfinite(self.lon_deg)
                and math.isfinite(self.alt_amsl_m)
                and not (self.lat_deg == 0.0 and self.lon_deg == 0.0))
