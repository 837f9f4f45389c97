"""A vehicle's telemetry through MAVSDK 4.x: :class:`MavsdkTelemetry`.

Telemetry streams are drained each by its own task in one ``TaskGroup`` (MAVSDK queues updates
without limit, so a slow reader would fall behind); only the latest value is kept, in
:class:`~gcs.link.state.VehicleState`. Besides MAVSDK's telemetry it reads SYSTEM_TIME through
MavlinkDirect for the vehicle's own clock (``time_boot_ms``, about 1 Hz: light to parse), which
the fleet's plan clock follows, and HEARTBEAT for the link watchdog.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math

import numpy as np

from gcs.autopilot import MAV_MODE_FLAG, Autopilot
from gcs.core.trajectory import GeodeticOrigin, enu_to_geodetic
from gcs.errors import VehicleError
from gcs.link.facets import Telemetry
from gcs.link.interface import note_event
from gcs.link.mavsdk.commander import now_s
from gcs.link.retry import retry

log = logging.getLogger(__name__)


class LagAllowance:
    """How late this process runs, to allow for in a wall-clock deadline.

    The heartbeat deadline is the vehicle's (``timeout_s`` vehicle seconds), but the gap
    between two heartbeats as seen here also holds how long the sender and this process sat
    unscheduled on a busy machine. Both share the machine's load, so the allowance is twice
    the worst lateness of this process's own sleeps over the last ``window_s`` wall seconds
    (a quiet machine: ~0.03 s; at load 8 on 2 cores: up to 0.35 s). A lost link is still
    lost: a silent vehicle is declared lost ``allowance_s`` later, never not at all.
    """

    def __init__(self, window_s: float = 10.0):
        self.window_s = window_s
        self._worst: list[tuple[float, float]] = []  # (loop s, lateness s), decreasing

    def observe(self, late_s: float, now_s: float) -> None:
        while self._worst and self._worst[-1][1] <= late_s:
            self._worst.pop()
        self._worst.append((now_s, max(late_s, 0.0)))

    def allowance_s(self, now_s: float) -> float:
        while self._worst and self._worst[0][0] < now_s - self.window_s:
            self._worst.pop(0)
        return 2.0 * self._worst[0][1] if self._worst else 0.0


class MavsdkTelemetry(Telemetry):
    """One vehicle's state from MAVSDK's Telemetry, MissionRaw progress and raw messages.

    Parameters
    ----------
    name : str
        The vehicle's name in events.
    autopilot : Autopilot
        Its streams to ask for and its mode names.
    telemetry, mission, direct :
        The vehicle's MAVSDK ``TelemetryAsync``, ``MissionRawAsync`` and
        ``MavlinkDirectAsync`` plugins.
    time_scale : float
        Vehicle seconds per wall second (heartbeat timeouts are in vehicle seconds).
    """

    def __init__(self, name: str, autopilot: Autopilot, telemetry, mission, direct, *,
                 time_scale: float = 1.0):
        super().__init__()
        self.name = name
        self.autopilot = autopilot
        self.plugin = telemetry
        self.mission = mission
        self.direct = direct
        self.time_scale = time_scale
        self._link_up = asyncio.Event()
        #: The vehicle's local NED frame: latest local position (loop stamp, ENU m) and the
        #: geodetic origin estimates it gives with the global position (median used).
        self._local: tuple[float, np.ndarray] | None = None
        self._origins: list[np.ndarray] = []

    def event(self, text: str) -> None:
        note_event(self, self.name, text)

    async def run(self, heartbeat_timeout_s: float = 2.5) -> None:
        """Keep :attr:`state` current until cancelled."""
        t, d = self.plugin, self._drain
        async with asyncio.TaskGroup() as tg:
            tg.create_task(d(t.subscribe_position(), self._on_position))
            tg.create_task(d(t.subscribe_velocity_ned(), self._on_vel))
            tg.create_task(d(t.subscribe_armed(), self._on_armed))
            tg.create_task(d(t.subscribe_in_air(), self._on_in_air))
            tg.create_task(d(t.subscribe_flight_mode(), self._on_mode))
            tg.create_task(d(t.subscribe_battery(), self._on_battery))
            tg.create_task(d(t.subscribe_home(), self._on_home))
            tg.create_task(d(t.subscribe_heading(), self._on_heading))
            tg.create_task(d(t.subscribe_health(), self._on_health))
            tg.create_task(d(t.subscribe_position_velocity_ned(), self._on_local))
            tg.create_task(d(t.subscribe_raw_gps(), self._on_raw_gps))
            tg.create_task(d(self.mission.subscribe_mission_progress(), self._on_progress))
            tg.create_task(d(self.direct.subscribe_message("HEARTBEAT"), self._on_heartbeat))
            tg.create_task(d(self.direct.subscribe_message("SYSTEM_TIME"),
                             self._on_system_time))
            tg.create_task(self._watchdog(heartbeat_timeout_s))
            tg.create_task(self._stream_requests())

    async def _drain(self, stream, handler) -> None:
        try:
            async for value in stream:
                handler(value)
        finally:
            await stream.aclose()

    async def _stream_requests(self) -> None:
        """On every (re)connection, ask for the telemetry this autopilot does not stream."""
        while True:
            await self._link_up.wait()
            self._link_up.clear()
            for topic, hz in self.autopilot.stream_rates_hz.items():
                setter = getattr(self.plugin, f"set_rate_{topic}")
                try:
                    await retry(lambda s=setter, h=hz: s(h), vehicle=self.name,  # type: ignore[misc]
                                what=f"set_rate_{topic}", attempts=2, timeout_s=3.0)
                except VehicleError as e:
                    log.info("%s", e)
            with contextlib.suppress(Exception):
                async with asyncio.timeout(3.0):
                    self._on_home(await self.plugin.home())

    async def _watchdog(self, timeout_s: float) -> None:
        """Link lost when no heartbeat came for ``timeout_s`` vehicle seconds, plus what this
        machine's own scheduling delays a heartbeat by (:class:`LagAllowance`): at load 8 on
        2 cores this process sat up to 0.35 s unscheduled, and heartbeats of a simulator at
        6x (2.5 vehicle s = 0.42 wall s) arrived up to 0.44 s apart with the link alive."""
        period = min(0.2, timeout_s / 5 / self.time_scale)
        lag = LagAllowance()
        while True:
            t0 = now_s()
            await asyncio.sleep(period)
            late_s = now_s() - t0 - period
            lag.observe(late_s, now_s())
            if late_s > period + 0.05:
                # The loop itself was stalled (busy CPU): heartbeats may be waiting in the
                # queue. Let them in before judging the link.
                for _ in range(3):
                    await asyncio.sleep(0)
                continue
            gap_s = now_s() - self.state.last_heartbeat
            alive = gap_s <= timeout_s / self.time_scale + lag.allowance_s(now_s())
            if alive != self.state.link_alive:
                self.state.link_alive = alive
                if alive:
                    self._came_up()
                else:
                    self.state.link_losses += 1
                    self.event(f"link lost: no heartbeat for {timeout_s:.1f} s")

    def _came_up(self) -> None:
        self.event("link up (heartbeat)")
        self._link_up.set()

    def _on_heartbeat(self, msg) -> None:
        self.state.last_heartbeat = now_s()
        if not self.state.link_alive:
            self.state.link_alive = True
            self._came_up()
        with contextlib.suppress(Exception):
            f = json.loads(msg.fields_json)
            self.state.armed = bool(int(f.get("base_mode", 0))
                                    & MAV_MODE_FLAG.SAFETY_ARMED)

    def _on_system_time(self, msg) -> None:
        with contextlib.suppress(Exception):
            boot_ms = int(json.loads(msg.fields_json)["time_boot_ms"])
            self.state.vehicle_time = (boot_ms / 1000.0, now_s())

    def _on_position(self, p) -> None:
        s = self.state
        s.lat_deg, s.lon_deg = p.latitude_deg, p.longitude_deg
        s.alt_amsl_m, s.rel_alt_m = p.absolute_altitude_m, p.relative_altitude_m
        s.last_position = now_s()
        self._estimate_origin()
        self.notify_position()

    def _on_raw_gps(self, g) -> None:
        # GPS_RAW_INT h_acc / v_acc; 0 or NaN: the receiver does not say
        h, v = float(g.horizontal_uncertainty_m), float(g.vertical_uncertainty_m)
        self.state.pos_accuracy_h_m = h if h > 0 else math.nan
        self.state.pos_accuracy_v_m = v if v > 0 else math.nan

    def _on_local(self, pv) -> None:
        p = pv.position
        enu = np.array([p.east_m, p.north_m, -p.down_m], float)
        if np.isfinite(enu).all():
            self._local = (now_s(), enu)

    def _estimate_origin(self) -> None:
        """Where the local NED frame's origin is, from a global and a local position taken
        within 0.2 s of each other (kept: the median of the last 50 estimates)."""
        s = self.state
        if self._local is None or not s.has_position or now_s() - self._local[0] > 0.2:
            return
        here = GeodeticOrigin(s.lat_deg, s.lon_deg, s.alt_amsl_m)
        lat, lon, alt = enu_to_geodetic(-self._local[1], here)
        self._origins.append(np.array([float(lat), float(lon), float(alt)]))
        del self._origins[:-50]

    def local_origin(self) -> GeodeticOrigin | None:
        """The local NED frame's geodetic origin, None until estimated."""
        if len(self._origins) < 5:
            return None
        lat, lon, alt = np.median(np.array(self._origins), axis=0)
        return GeodeticOrigin(float(lat), float(lon), float(alt))

    def _on_vel(self, v) -> None:
        self.state.vel_ned_m_s = (v.north_m_s, v.east_m_s, v.down_m_s)

    def _on_armed(self, a) -> None:
        self.state.armed = bool(a)

    def _on_in_air(self, a) -> None:
        self.state.in_air = bool(a)

    def _on_mode(self, m) -> None:
        self.state.mode = self.autopilot.mavsdk_mode_name(getattr(m, "name", str(m)))

    def _on_heading(self, h) -> None:
        self.state.heading_deg = h.heading_deg

    def _on_battery(self, b) -> None:
        self.state.battery_pct = b.remaining_percent

    def _on_health(self, h) -> None:
        missing = [what for ok, what in ((h.is_global_position_ok, "position estimate"),
                                         (h.is_home_position_ok, "home"),
                                         (h.is_armable, "pre-arm checks")) if not ok]
        self.state.health_ok = not missing
        self.state.health_note = "ready" if not missing else "waiting for " + ", ".join(missing)

    def _on_home(self, h) -> None:
        if math.isfinite(h.latitude_deg):
            self.state.home = (h.latitude_deg, h.longitude_deg, h.absolute_altitude_m)

    def _on_progress(self, p) -> None:
        self.state.mission_current, self.state.mission_total = p.current, p.total
