"""An in-process vehicle link: :class:`gcs.link.VehicleLink` driving a simulated vehicle.

:class:`InProcessLink` calls a :class:`~gcs.sim.autopilot.SimAutopilot` directly — no sockets,
no MAVLink, no MAVSDK — so flight logic (fleet, upload, monitor, setpoints) runs under
:func:`gcs.core.clock.run_virtual` in milliseconds and the same every run. It keeps the
semantics a ground station sees through MAVSDK, one class per facet of the link
(:class:`InProcessAction`, :class:`InProcessMission`, :class:`InProcessParam`,
:class:`InProcessOffboard`, :class:`InProcessManualControl`):

- every command takes ``latency_s`` of vehicle time and answers as the autopilot would: a
  refusal raises through :func:`gcs.link.retry` with the MAV_RESULT's name (``DENIED``,
  ``TEMPORARILY_REJECTED``, ``FAILED``), which ``retry`` retries or not as for MAVSDK;
- ``action.arm`` on ArduPilot first switches to GUIDED (as the MAVSDK link does), ``takeoff``
  sends each autopilot's NAV_TAKEOFF (PX4 param7 AMSL, ArduPilot above home);
- a mission upload is stored as the autopilot stores it and a download returns exactly what the
  autopilot hands back (:meth:`gcs.autopilot.Autopilot.quantise`; ArduPilot: home in seq 0,
  truncated centimetres);
- the state is what the autopilot reports (noisy GPS position at ``telemetry_hz``, mode names as
  its own ground station shows them, pre-arm health, mission progress as MAVSDK reports it) and
  the vehicle's own clock (``vehicle_time``), stamped with the loop clock;
- setpoints (``offboard.start`` / ``send`` / ``stop``) go to PX4 OFFBOARD or
  ArduPilot GUIDED with the autopilot's own rules (stream before switching, loss failsafes);
- a link silence (:meth:`InProcessLink.silence`) stops telemetry and answers, so heartbeats time
  out as on a real link.

``speedup`` runs the vehicle's clock that many times faster than the loop's, as a SITL at
``--speedup`` does. A link either steps its own vehicle (``run`` does it) or wraps one a
:class:`~gcs.sim.fleet.SimFleet` steps (``SimFleet(..., udp=False).links()``).
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from gcs.autopilot import MAV_MISSION_TYPE, MAV_RESULT, Mode, autopilot_for
from gcs.autopilot.items import MissionItem
from gcs.core.clock import LoopClock
from gcs.core.trajectory import GeodeticOrigin
from gcs.errors import CommandRejected
from gcs.link.facets import Action, Geo, ManualControl, Mission, Ned, Offboard, Param, Telemetry
from gcs.link.interface import VehicleLink, require_alive
from gcs.link.retry import SETTLING_RESULTS, retry
from gcs.sim.autopilot import SimAutopilot
from gcs.sim.mission import MissionItem as StoredItem
from gcs.sim.model import Environment

#: Physics step of a link that steps its own vehicle, vehicle s.
STEP_S = 0.02
#: Telemetry rate (position, state), vehicle Hz.
TELEMETRY_HZ = 10.0
#: Deadline of one command attempt, vehicle s.
COMMAND_TIMEOUT_S = 2.0

_ITEM_FIELDS = tuple(f.name for f in dataclasses.fields(MissionItem))


def _result_name(code: int) -> str:
    try:
        return MAV_RESULT(code).name
    except ValueError:
        return f"MAV_RESULT {code}"


class InProcessLink(VehicleLink):
    """A simulated vehicle behind the :class:`VehicleLink` interface (see module docstring).

    Parameters
    ----------
    name : str
        The vehicle's name in messages.
    autopilot : str
        ``"px4"`` or ``"ardupilot"``: the autopilot it imitates.
    home : (lat_deg, lon_deg, alt_m)
        Where it boots (AMSL).
    system_id, seed : int
        MAVLink system id; seed of its noise.
    speedup : float
        Vehicle seconds per loop second.
    ready_after_s : float
        Vehicle seconds from boot until armable.
    latency_s : float
        Vehicle seconds each command takes to be answered.
    wind_enu_m_s, gust_std_m_s, gps_noise_m :
        Environment: steady wind (ENU m/s), gust strength (m/s), GPS noise (m, horizontal).
    vehicle : SimAutopilot, optional
        Wrap this vehicle instead of making one; ``run`` then only reports (whoever made it
        steps it, e.g. a :class:`~gcs.sim.fleet.SimFleet`).
    """

    def __init__(self, name: str, autopilot: str = "px4",
                 home: tuple[float, float, float] = (47.397742, 8.545594, 488.0), *,
                 system_id: int = 1, seed: int = 0, speedup: float = 1.0,
                 ready_after_s: float = 2.0, latency_s: float = 0.05,
                 wind_enu_m_s: Sequence[float] = (0.0, 0.0, 0.0), gust_std_m_s: float = 0.0,
                 gps_noise_m: float = 0.0, telemetry_hz: float = TELEMETRY_HZ,
                 vehicle: SimAutopilot | None = None):
        self.name = name
        firmware = autopilot_for(vehicle.firmware if vehicle is not None else autopilot)
        self.autopilot = firmware
        self.system_id = vehicle.system_id if vehicle is not None else system_id
        self.telemetry = Telemetry()
        self.action = InProcessAction(self)
        self.mission = InProcessMission(self)
        self.param = InProcessParam(self)
        self.offboard = InProcessOffboard(self)
        self.manual_control = InProcessManualControl(self)
        self.steps_vehicle = vehicle is None
        if vehicle is None:
            env = Environment(wind_enu_m_s=np.asarray(wind_enu_m_s, float),
                              gust_std_m_s=gust_std_m_s, gps_noise_h_m=gps_noise_m,
                              gps_noise_v_m=gps_noise_m)
            vehicle = SimAutopilot(firmware, system_id, GeodeticOrigin(*home),
                                   np.random.default_rng(seed), environment=env,
                                   ready_after_s=ready_after_s)
        self.ap = vehicle
        self.origin = vehicle.vehicle.origin
        self.speedup = float(speedup)
        self.latency_s = latency_s
        self.telemetry_hz = telemetry_hz
        #: Vehicle time until which the link is silent (fault), s.
        self.silent_until_s = -math.inf

    # ---- the vehicle's side ------------------------------------------------------------

    def silence(self, duration_s: float) -> None:
        """Fault: the vehicle sends nothing and hears nothing for ``duration_s`` vehicle s."""
        self.silent_until_s = self.ap.vehicle.t_s + duration_s

    @property
    def silent(self) -> bool:
        return self.ap.vehicle.t_s < self.silent_until_s

    def true_enu(self, origin: GeodeticOrigin) -> np.ndarray:
        """The vehicle's true position in the ENU frame of ``origin``, m."""
        # frame to frame through ECEF: two rotations, no geodetic round trip per sample
        v = self.ap.vehicle
        e, n, u = origin.frame.from_ecef(*v.origin.frame.to_ecef(*v.body.pos_enu_m))
        return np.array([float(e), float(n), float(u)])

    async def run(self, heartbeat_timeout_s: float = 2.5) -> None:
        loop = asyncio.get_running_loop()
        clock = LoopClock(self.speedup)
        next_report_s = -math.inf
        period_s = STEP_S if self.steps_vehicle else 1.0 / self.telemetry_hz
        while True:
            await clock.sleep(period_s)
            if self.steps_vehicle:
                self.ap.step(STEP_S)
            now = loop.time()
            self._heartbeat(now, heartbeat_timeout_s)
            if self.ap.vehicle.t_s + 1e-9 >= next_report_s and not self.silent:
                next_report_s = self.ap.vehicle.t_s + 1.0 / self.telemetry_hz
                self._report(now)

    def _heartbeat(self, now: float, timeout_s: float) -> None:
        s = self.telemetry.state
        if not self.silent:
            if not s.link_alive:
                s.link_alive = True
                self.event("link up (heartbeat)")
            s.last_heartbeat = now
        elif s.link_alive and (now - s.last_heartbeat) * self.speedup > timeout_s:
            s.link_alive = False
            s.link_losses += 1
            self.event(f"link lost: no heartbeat for {timeout_s:.1f} s")

    def _report(self, now: float) -> None:
        ap, s = self.ap, self.telemetry.state
        reported = ap.vehicle.body.reported_enu_m()
        s.lat_deg, s.lon_deg, s.alt_amsl_m = ap.vehicle.geodetic(reported)
        s.rel_alt_m = float(reported[2] - ap.vehicle.home_enu_m[2])
        s.pos_accuracy_h_m = ap.vehicle.body.env.accuracy_h_m or math.nan
        s.pos_accuracy_v_m = ap.vehicle.body.env.accuracy_v_m or math.nan
        v = ap.vehicle.body.vel_enu_m_s
        s.vel_ned_m_s = (float(v[1]), float(v[0]), float(-v[2]))
        s.heading_deg = math.degrees(ap.vehicle.body.yaw_rad) % 360.0
        s.armed, s.in_air = ap.armed, ap.vehicle.in_air
        s.mode = ap.firmware.mode_name(ap.mode)
        s.home = ap.vehicle.geodetic(ap.vehicle.home_enu_m)
        s.battery_pct = 100.0 * ap.vehicle.body.battery_remaining
        s.health_ok = ap.ready
        s.health_note = "ready" if ap.ready else "waiting for position estimate"
        s.vehicle_time = (ap.vehicle.t_s, now)
        # As MAVSDK's mission progress reports it: current = count once finished.
        n = len(ap.executor.store.items)
        s.mission_total = n
        s.mission_current = n if ap.executor.store.finished else ap.executor.store.current
        s.last_position = now
        self.telemetry.notify_position()

    # ---- commands ----------------------------------------------------------------------

    async def do(self, what: str, fn: Callable[[], object], *, attempts: int = 3,
                 transient=None, delay_s: float = 0.5) -> None:
        """One command: latency, the autopilot's answer, retries as for MAVSDK."""
        require_alive(self.telemetry, self.name, what)

        async def once() -> None:
            await asyncio.sleep(self.latency_s / self.speedup)
            if self.silent:
                await asyncio.sleep(3600.0)  # no answer: the attempt's deadline ends it
            code = fn()
            if code is False:
                raise CommandRejected(self.name, f"{what} refused", "DENIED")
            if isinstance(code, int) and not isinstance(code, bool) and \
                    code != MAV_RESULT.ACCEPTED:
                raise CommandRejected(self.name, f"{what} refused", _result_name(code))

        kw = {} if transient is None else {"transient": transient}
        await retry(once, vehicle=self.name, what=what, attempts=attempts,
                    timeout_s=COMMAND_TIMEOUT_S / self.speedup, delay_s=delay_s / self.speedup,
                    **kw)


class InProcessAction(Action):
    """Commands to the simulated vehicle, as MAVSDK's Action plugin sends them."""

    def __init__(self, link: InProcessLink):
        self.link = link

    async def prepare_to_arm(self) -> None:
        return None  # the simulator never stays in a mode it cannot arm in

    async def arm(self) -> None:
        link, ap = self.link, self.link.ap
        fw = ap.firmware
        if fw.armable_modes is not None and fw.mode_name(ap.mode) not in fw.armable_modes:
            link.event(f"mode {fw.mode_name(ap.mode)} is not armable: switching to GUIDED")
            await link.do("set mode GUIDED", lambda: ap.set_mode(Mode.GUIDED))
        elif fw.takeoff_needs_guided and ap.mode is not Mode.GUIDED:
            await link.do("set mode GUIDED", lambda: ap.set_mode(Mode.GUIDED))
        await link.do("arm", ap.arm, attempts=8, transient=SETTLING_RESULTS, delay_s=1.0)

    async def takeoff(self, alt_m: float) -> None:
        link, ap = self.link, self.link.ap
        param7 = (link.origin.alt_m + float(ap.vehicle.home_enu_m[2]) + alt_m
                  if ap.firmware.takeoff_alt_is_amsl else alt_m)
        await link.do("takeoff", lambda: ap.takeoff(param7), attempts=5,
                      transient=SETTLING_RESULTS, delay_s=1.0)

    async def land(self) -> None:
        await self.link.do("land", self.link.ap.land)

    async def return_to_launch(self) -> None:
        await self.link.do("return to launch", self.link.ap.return_to_launch)

    async def hold(self) -> None:
        await self.link.do("hold", lambda: self.link.ap.set_mode(Mode.HOLD))

    async def goto(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None:
        await self.link.do("goto", lambda: self.link.ap.reposition(lat_deg, lon_deg, alt_amsl_m))

    async def set_speed(self, speed_m_s: float) -> None:
        await self.link.do("change speed", lambda: self.link.ap.change_speed(speed_m_s),
                           attempts=2)


class InProcessMission(Mission):
    """The simulated vehicle's mission, stored and handed back as its autopilot does."""

    def __init__(self, link: InProcessLink):
        self.link = link
        self.uploaded: list[MissionItem] = []

    async def upload(self, items: list[MissionItem]) -> None:
        # What goes on the wire, as the MAVSDK link sends it (the autopilot's to_wire).
        wire = [self.link.autopilot.to_wire(it) for it in items]

        def store() -> None:
            self.link.ap.set_mission(MAV_MISSION_TYPE.MISSION, [
                StoredItem(**{f: getattr(it, f) for f in _ITEM_FIELDS}) for it in wire])

        await self.link.do("mission upload", store, attempts=2)
        self.uploaded = list(items)

    async def download(self) -> list[MissionItem]:
        await self.link.do("mission download", lambda: None, attempts=2)
        got = self.link.ap.executor.store.for_download(MAV_MISSION_TYPE.MISSION)
        return [MissionItem(**{f: getattr(it, f) for f in _ITEM_FIELDS}) for it in got]

    async def set_current_item(self, seq: int) -> None:
        await self.link.do("set current item", lambda: self.link.ap.executor.jump_to(seq))

    async def start(self) -> None:
        await self.link.do("start mission", self.link.ap.start_mission, attempts=5, delay_s=1.0)

    async def pause(self) -> None:
        await self.link.do("pause mission", lambda: self.link.ap.set_mode(Mode.HOLD))


class InProcessParam(Param):
    """The simulated vehicle's parameters."""

    def __init__(self, link: InProcessLink):
        self.link = link

    async def read(self, name: str) -> float | None:
        got = self.link.ap.vehicle.params.get(name)
        return None if got is None else float(got[0])

    async def configure_setpoint_loss(self) -> None:
        """Set the parameters the flight wants for when setpoints stop (its autopilot's)."""
        for name, value in self.link.autopilot.setpoint_loss_params().items():
            ok = self.link.ap.vehicle.set_param(name, value)
            self.link.event(f"{name} = {value}" if ok else f"could not set {name} = {value}")

    async def restore(self) -> None:
        return None  # a simulated vehicle is not kept after the flight


class InProcessOffboard(Offboard):
    """Setpoints to PX4 OFFBOARD / ArduPilot GUIDED with the autopilot's own rules (stream
    before switching, loss failsafes)."""

    def __init__(self, link: InProcessLink):
        self.link = link

    async def start(self, geo: Geo, vel_ned_m_s: Ned, accel_ned_m_s2: Ned | None = None) -> None:
        """Stream a first setpoint, then switch to OFFBOARD (PX4) / GUIDED (ArduPilot)."""
        ap = self.link.ap
        await self.send(geo, vel_ned_m_s, accel_ned_m_s2)
        await self.link.do("start setpoints", lambda: ap.set_mode(ap.firmware.setpoint_mode))
        await self.send(geo, vel_ned_m_s, accel_ned_m_s2)

    async def send(self, geo: Geo, vel_ned_m_s: Ned, accel_ned_m_s2: Ned | None = None) -> None:
        """Position (lat, lon, alt AMSL) + velocity feed-forward (NED m/s) (+ accel NED m/s²)."""
        if self.link.silent:
            return
        ap = self.link.ap
        n, e, d = vel_ned_m_s
        acc = None
        if accel_ned_m_s2 is not None:
            an, ae, ad = accel_ned_m_s2
            acc = np.array([ae, an, -ad], float)
        ap.setpoints.set(position_enu_m=ap.vehicle.enu(*geo),
                         velocity_enu_m_s=np.array([e, n, -d], float), accel_enu_m_s2=acc)

    async def stop(self) -> None:
        await self.link.do("stop setpoints", lambda: self.link.ap.set_mode(Mode.HOLD))


class InProcessManualControl(ManualControl):
    """Pilot input straight into the simulated vehicle."""

    def __init__(self, link: InProcessLink):
        self.link = link

    async def start(self) -> None:
        # Position control needs a stream of inputs first (as on the real autopilots).
        for _ in range(5):
            await self.input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.05 / self.link.speedup)
        await self.link.do("start position control", lambda: self.link.ap.set_mode(Mode.POSCTL))

    async def input(self, x: float, y: float, z: float, r: float) -> None:
        if not self.link.silent:
            self.link.ap.sticks.set(x, y, z, r)


def in_process_links(homes: Sequence[tuple[float, float, float]],
                     autopilot: str | Sequence[str] = "px4", *,
                     names: Sequence[str] | None = None, seed: int = 0,
                     **kw) -> list[InProcessLink]:
    """One :class:`InProcessLink` per home (lat, lon, alt AMSL); names ``v1``.. unless given."""
    names = list(names) if names is not None else [f"v{k + 1}" for k in range(len(homes))]
    kinds = [autopilot] * len(homes) if isinstance(autopilot, str) else list(autopilot)
    return [InProcessLink(names[k], kinds[k], (float(h[0]), float(h[1]), float(h[2])),
                          system_id=k + 1, seed=seed + k, **kw) for k, h in enumerate(homes)]
