"""An in-process :class:`~gcs.fly.link.VehicleLink` on the simulator's autopilot, for virtual time.

:class:`SimLink` steps a :class:`gcs.sim.autopilot.Autopilot` on the running loop's timers and
calls it directly (no sockets, no MAVSDK), so a whole flight — fleet, monitor, setpoints — runs
under :func:`gcs.core.clock.run_virtual` in milliseconds and the same every run. Each command
takes ``latency_s`` of vehicle time, answers like the autopilot would (MAV_RESULT names through
:func:`gcs.fly.link.retry`), and the state is what the autopilot reports (noisy GPS), stamped
with the loop clock and the vehicle's own boot time.

``speedup`` makes the vehicle's clock run that many times faster than the loop's, as a SITL at
``--speedup`` does, so the plan clock's following of vehicle time can be tested.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs.autopilot import Mode
from gcs.autopilot import autopilot_for as firmware_for
from gcs.core.trajectory import GeodeticOrigin, enu_to_geodetic, geodetic_to_enu
from gcs.errors import CommandRejected
from gcs.export.mission import MissionItem
from gcs.fly.link import VehicleLink, VehicleState, autopilot_for, retry
from gcs.fly.link.retry import SETTLING_RESULTS
from gcs.fly.vclock import ScaledClock
from gcs.sim.autopilot import Autopilot
from gcs.sim.mission import MissionItem as SimItem
from gcs.sim.model import Environment

STEP_S = 0.02
TELEMETRY_HZ = 10.0


def _result_name(code: int) -> str:
    return mavlink.enums["MAV_RESULT"][code].name.removeprefix("MAV_RESULT_")


class SimLink(VehicleLink):
    """A simulated vehicle behind the :class:`VehicleLink` interface (see module docstring)."""

    supports_setpoints = True

    def __init__(self, name: str, autopilot: str, home: tuple[float, float, float], *,
                 system_id: int = 1, seed: int = 0, speedup: float = 1.0,
                 ready_after_s: float = 2.0, latency_s: float = 0.05,
                 wind_enu_m_s=(0.0, 0.0, 0.0), gust_std_m_s: float = 0.0,
                 gps_noise_m: float = 0.0):
        super().__init__()
        self.name = name
        self.system_id = system_id
        self.autopilot = autopilot_for(autopilot)
        self.state = VehicleState()
        self.origin = GeodeticOrigin(*home)
        env = Environment(wind_enu_m_s=np.asarray(wind_enu_m_s, float), gust_std_m_s=gust_std_m_s,
                          gps_noise_h_m=gps_noise_m, gps_noise_v_m=gps_noise_m)
        self.ap = Autopilot(firmware_for(autopilot), system_id, self.origin,
                            np.random.default_rng(seed), environment=env,
                            ready_after_s=ready_after_s)
        self.speedup = speedup
        self.latency_s = latency_s
        self.silent_until_s = -math.inf
        self.uploaded: list[MissionItem] = []

    # ---- the vehicle's side ------------------------------------------------------------

    def true_enu(self, origin: GeodeticOrigin) -> np.ndarray:
        ts = self.ap.true_state()
        return geodetic_to_enu(ts.lat_deg, ts.lon_deg, ts.alt_m, origin)

    def silence(self, duration_s: float) -> None:
        """Fault: the vehicle sends nothing and hears nothing for ``duration_s`` vehicle s."""
        self.silent_until_s = self.ap.t_s + duration_s

    @property
    def _silent(self) -> bool:
        return self.ap.t_s < self.silent_until_s

    async def run(self, heartbeat_timeout_s: float = 2.5) -> None:
        loop = asyncio.get_running_loop()
        clock = ScaledClock(self.speedup)
        next_tel = 0.0
        s = self.state
        while True:
            await clock.sleep(STEP_S)
            self.ap.step(STEP_S)
            now = loop.time()
            if not self._silent:
                if not s.link_alive:
                    s.link_alive = True
                    self.event("link up (heartbeat)")
                s.last_heartbeat = now
            elif s.link_alive and (self.ap.t_s - self.silent_until_s) > -1e9 and \
                    (now - s.last_heartbeat) * self.speedup > heartbeat_timeout_s:
                s.link_alive = False
                s.link_losses += 1
                self.event(f"link lost: no heartbeat for {heartbeat_timeout_s:.1f} s")
            if self.ap.t_s + 1e-9 >= next_tel and not self._silent:
                next_tel = self.ap.t_s + 1.0 / TELEMETRY_HZ
                self._report(now)

    def _report(self, now: float) -> None:
        ap, s = self.ap, self.state
        lat, lon, alt = ap.geodetic(ap.body.reported_enu_m())
        s.lat_deg, s.lon_deg, s.alt_amsl_m = lat, lon, alt
        s.rel_alt_m = float(ap.body.reported_enu_m()[2] - ap.home_enu_m[2])
        v = ap.body.vel_enu_m_s
        s.vel_ned_m_s = (float(v[1]), float(v[0]), float(-v[2]))
        s.heading_deg = math.degrees(ap.body.yaw_rad)
        s.armed, s.in_air = ap.armed, ap.in_air
        s.mode = ap.firmware.mode_name(ap.mode)
        s.home = ap.geodetic(ap.home_enu_m)
        s.health_ok = ap.ready
        s.health_note = "ready" if ap.ready else "waiting for position estimate"
        s.vehicle_time = (ap.t_s, now)
        n = len(ap.mission)
        s.mission_total = n
        s.mission_current = n if ap.mission_finished else ap.mission_current
        s.last_position = now
        self._notify_position()

    # ---- commands ----------------------------------------------------------------------

    async def _do(self, what: str, fn, *, attempts: int = 3, transient=None,
                  delay_s: float = 0.5):
        self.require_alive(what)

        async def once():
            await asyncio.sleep(self.latency_s / self.speedup)
            if self._silent:
                await asyncio.sleep(3600.0)  # no answer: the retry deadline ends it
            code = fn()
            if code is not None and code is not True and code != mavlink.MAV_RESULT_ACCEPTED:
                raise CommandRejected(self.name, f"{what} refused",
                                      "DENIED" if code is False else _result_name(code))

        kw = {} if transient is None else {"transient": transient}
        await retry(once, vehicle=self.name, what=what, attempts=attempts, timeout_s=2.0,
                    delay_s=delay_s / self.speedup, **kw)

    async def arm(self) -> None:
        if self.autopilot.name == "ardupilot" and self.ap.mode not in (Mode.GUIDED,):
            await self._do("set mode GUIDED", lambda: self.ap.set_mode(Mode.GUIDED))
        await self._do("arm", self.ap.arm, attempts=8, transient=SETTLING_RESULTS, delay_s=1.0)

    async def takeoff(self, alt_m: float) -> None:
        ap = self.ap
        px4 = ap.firmware.name == "px4"
        param7 = (self.origin.alt_m + ap.home_enu_m[2] + alt_m) if px4 else alt_m
        await self._do("takeoff", lambda: ap.takeoff(param7), attempts=5,
                       transient=SETTLING_RESULTS, delay_s=1.0)

    async def land(self) -> None:
        await self._do("land", self.ap.land)

    async def return_to_launch(self) -> None:
        await self._do("return to launch", self.ap.rtl)

    async def hold(self) -> None:
        await self._do("hold", self.ap.hold)

    async def goto(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None:
        await self._do("goto", lambda: self.ap.reposition(lat_deg, lon_deg, alt_amsl_m))

    async def set_speed(self, speed_m_s: float) -> None:
        await self._do("change speed", lambda: self.ap.change_speed(speed_m_s), attempts=2)

    async def upload_mission(self, items: list[MissionItem]) -> None:
        wire = [self.autopilot.to_wire(it) for it in items]

        def store():
            self.ap.set_mission(mavlink.MAV_MISSION_TYPE_MISSION,
                                [SimItem(**vars(it)) for it in wire])

        await self._do("mission upload", store, attempts=2)
        self.uploaded = list(items)

    async def download_mission(self) -> list[MissionItem]:
        await self._do("mission download", lambda: None, attempts=2)
        got = self.ap.mission_for_download(mavlink.MAV_MISSION_TYPE_MISSION)
        # As the real autopilot hands it back (ArduPilot: whole centimetres, zeroed params).
        fields = [f.name for f in dataclasses.fields(MissionItem)]
        return [self.autopilot.quantise(MissionItem(**{k: getattr(it, k) for k in fields}))
                for it in got]

    async def set_current_item(self, seq: int) -> None:
        await self._do("set current item", lambda: self.ap.set_mission_current(seq))

    async def start_mission(self) -> None:
        await self._do("start mission", self.ap.start_mission, attempts=5, delay_s=1.0)

    async def pause_mission(self) -> None:
        await self._do("pause mission", self.ap.hold)

    async def start_manual(self) -> None:
        for _ in range(5):
            await self.manual_input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.05 / self.speedup)
        await self._do("start position control", lambda: self.ap.set_mode(Mode.POSCTL))

    async def manual_input(self, x: float, y: float, z: float, r: float) -> None:
        if not self._silent:
            self.ap.manual_input(x, y, z, r)

    # ---- setpoints ---------------------------------------------------------------------

    def _enu_of(self, lat_deg, lon_deg, alt_amsl_m) -> np.ndarray:
        return geodetic_to_enu(lat_deg, lon_deg, alt_amsl_m, self.origin)

    async def configure_setpoint_loss(self) -> None:
        for name, value in self.autopilot.setpoint_loss_params().items():
            ok = self.ap.set_param(name, value)
            self.event(f"{name} = {value}" if ok else f"could not set {name} = {value}")

    async def start_setpoints(self, geo, vel_ned_m_s) -> None:
        await self.send_setpoint(geo, vel_ned_m_s)
        mode = Mode.OFFBOARD if self.ap.firmware.name == "px4" else Mode.GUIDED
        await self._do("start offboard", lambda: self.ap.set_mode(mode))
        await self.send_setpoint(geo, vel_ned_m_s)

    async def send_setpoint(self, geo, vel_ned_m_s) -> None:
        if self._silent:
            return
        n, e, d = vel_ned_m_s
        self.ap.offboard_setpoint(position_enu_m=self._enu_of(*geo),
                                  velocity_enu_m_s=np.array([e, n, -d], float))

    async def stop_setpoints(self) -> None:
        await self._do("stop offboard", self.ap.hold)


def sim_links(homes, autopilot="px4", **kw) -> list[SimLink]:
    """One :class:`SimLink` per home (lat, lon, alt), names ``v1``.. unless given."""
    names = kw.pop("names", None) or [f"v{k + 1}" for k in range(len(homes))]
    aps = [autopilot] * len(homes) if isinstance(autopilot, str) else list(autopilot)
    seed = kw.pop("seed", 0)
    return [SimLink(names[k], aps[k], tuple(h), system_id=k + 1, seed=seed + k, **kw)
            for k, h in enumerate(homes)]


def homes_of(bundle) -> list[tuple[float, float, float]]:
    """Each planned vehicle's first point (its home), geodetic."""
    out = []
    for pv in bundle.vehicles:
        lat, lon, alt = enu_to_geodetic(np.asarray(pv.track.enu_m[0], float), pv.track.origin)
        out.append((float(lat), float(lon), float(alt)))
    return out
