"""A fleet of simulated vehicles on loopback UDP (or in-process), run in the current loop.

``async with SimFleet(3) as fleet:`` opens one UDP socket per vehicle, and one task steps every
vehicle's physics to the simulated clock (``speedup`` x the loop clock), sends its due streams
and events, and writes ground truth. Vehicle i has system id i + 1 and streams to
``target_host:(base_port + i)``, as PX4 SITL instance i does, so a client listens with
``udpin://0.0.0.0:(base_port + i)`` (``fleet.endpoints``).

Everything runs on the running loop's clock (``loop.time()``, ``asyncio.sleep``), so with
``udp=False`` (no sockets; reach the vehicles with :meth:`SimFleet.links`) a fleet runs under
:class:`gcs.core.clock.VirtualTimeLoop` in virtual time. Fault durations and all timestamps are
in simulated seconds.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import os
import socket
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gcs.autopilot import ArduPilot, Autopilot, Px4, autopilot_for
from gcs.core.profile import VehicleProfile
from gcs.core.trajectory import GeodeticOrigin, enu_to_geodetic
from gcs.errors import SimError
from gcs.sim.autopilot import SimAutopilot
from gcs.sim.endpoint import UdpLink, VehicleEndpoint
from gcs.sim.events import TrueState
from gcs.sim.model import Environment

if TYPE_CHECKING:
    from gcs.sim.inprocess import InProcessLink

log = logging.getLogger(__name__)

#: PX4 SITL's default home (Zurich), lat/lon degrees and AMSL metres.
DEFAULT_HOME = (47.397742, 8.545594, 488.0)
#: Loop seconds between fleet ticks (UDP; an in-process fleet ticks every physics step).
TICK_S = 0.01
#: Largest physics step, simulated seconds.
MAX_STEP_S = 0.02
#: Ground truth is written at this simulated rate.
TRUTH_RATE_HZ = 10.0
#: Simulated seconds from boot until armable, per flavour (PX4 SITL ~5 s, ArduPilot ~40 s).
READY_AFTER_S: dict[type[Autopilot], float] = {Px4: 3.0, ArduPilot: 8.0}


class Faults:
    """Fault injection for one vehicle (durations in simulated seconds)."""

    def __init__(self, vehicle: SimVehicle):
        self._v = vehicle
        self._glitch_until_s = -math.inf

    def link_silence(self, duration_s: float) -> None:
        """Send nothing and ignore everything received for ``duration_s``."""
        until_s = self._v.autopilot.vehicle.t_s + float(duration_s)
        if self._v.endpoint is not None:
            self._v.endpoint.silent_until_s = until_s
        for link in self._v.links:
            link.silent_until_s = until_s

    def gps_glitch(self, offset_m: float | Sequence[float], duration_s: float) -> None:
        """Offset the *reported* position by ``offset_m`` (north metres, or an ENU vector)."""
        off = np.asarray(offset_m, dtype=float)
        vec = np.array([0.0, float(off), 0.0]) if off.ndim == 0 else off.reshape(3)
        self._v.autopilot.vehicle.body.gps_offset_m = vec
        self._glitch_until_s = self._v.autopilot.vehicle.t_s + float(duration_s)

    def reject_next_upload(self) -> None:
        """Answer the next MISSION_COUNT with MISSION_ACK MAV_MISSION_DENIED."""
        if self._v.endpoint is None:
            raise SimError("reject-upload needs the MAVLink endpoint (a fleet with udp=True)")
        self._v.endpoint.missions.reject_next_upload = True

    def deny_next_mission_start(self) -> None:
        """Refuse the next switch to mission mode with DENIED (a PX4 quirk after uploads)."""
        self._v.autopilot.deny_next_mission_start = True

    def low_battery(self) -> None:
        """Drop the battery below the low threshold: warning, and RTL when flying."""
        self._v.autopilot.vehicle.low_battery()

    def _expire(self) -> None:
        if self._v.autopilot.vehicle.t_s >= self._glitch_until_s:
            self._v.autopilot.vehicle.body.gps_offset_m = np.zeros(3)
            self._glitch_until_s = math.inf


class _TruthWriter:
    """Ground-truth CSV of one vehicle, one line per sample, flushed as written."""

    HEADER = (
        "t_s,lat_deg,lon_deg,alt_m,east_m,north_m,up_m,ve_m_s,vn_m_s,vu_m_s,mode,armed,in_air\n"
    )

    def __init__(self, path: Path):
        self.path = path
        self._f = open(path, "w", encoding="utf-8", newline="")
        self._f.write(self.HEADER)
        self._f.flush()

    def write(self, s: TrueState) -> None:
        e, n, u = s.enu_m
        ve, vn, vu = s.velocity_enu_m_s
        self._f.write(
            f"{s.t_s:.3f},{s.lat_deg:.8f},{s.lon_deg:.8f},{s.alt_m:.3f},{e:.3f},{n:.3f},{u:.3f},"
            f"{ve:.3f},{vn:.3f},{vu:.3f},{s.mode},{int(s.armed)},{int(s.in_air)}\n"
        )
        self._f.flush()

    def close(self) -> None:
        self._f.close()


class SimVehicle:
    """One simulated vehicle of a :class:`SimFleet`.

    Attributes
    ----------
    system_id : int
        MAVLink system id.
    port : int
        UDP port it streams to (the client listens there).
    home : GeodeticOrigin
        Boot position (lat/lon degrees, AMSL metres).
    autopilot : SimAutopilot
        The pure flight logic (for tests that need to look inside).
    faults : Faults
        Fault injection.
    """

    def __init__(self, autopilot: SimAutopilot, endpoint: VehicleEndpoint | None, port: int,
                 link: UdpLink | None, truth: _TruthWriter | None):
        self.autopilot = autopilot
        self.endpoint = endpoint
        self.system_id = autopilot.system_id
        self.port = port
        self.home = autopilot.vehicle.origin
        self.link = link
        self.truth = truth
        self.faults = Faults(self)
        #: In-process links made by :meth:`SimFleet.links` (faults reach them too).
        self.links: list[InProcessLink] = []
        self._next_truth_s = 0.0

    @property
    def local_port(self) -> int:
        """The vehicle's own UDP port (a client may also ``udpout`` to it)."""
        assert self.link is not None and self.link.transport is not None
        return self.link.transport.get_extra_info("sockname")[1]

    def true_state(self) -> TrueState:
        """Exact state now: time, ENU (home frame) and geodetic position, velocity, mode."""
        return self.autopilot.true_state()

    def advance(self, sim_t_s: float, wall_s: float) -> None:
        """Step physics to ``sim_t_s``, then send what is due."""
        ap = self.autopilot
        while ap.vehicle.t_s < sim_t_s - 1e-9:
            ap.step(min(MAX_STEP_S, sim_t_s - ap.vehicle.t_s))
            if self.truth is not None and ap.vehicle.t_s >= self._next_truth_s:
                self.truth.write(ap.true_state())
                self._next_truth_s = ap.vehicle.t_s + 1.0 / TRUTH_RATE_HZ
        self.faults._expire()
        if self.endpoint is not None:
            self.endpoint.tick(wall_s)


def _firmwares(autopilot: str | Sequence[str], count: int) -> list[Autopilot]:
    """Each vehicle's autopilot from one flavour name or one per vehicle."""
    names = [autopilot] * count if isinstance(autopilot, str) else list(autopilot)
    if len(names) != count:
        raise SimError(f"{len(names)} autopilot flavours given for {count} vehicles")
    try:
        return [autopilot_for(n) for n in names]
    except ValueError as e:
        raise SimError(str(e)) from None


def _profiles(profiles: VehicleProfile | Sequence[VehicleProfile] | None,
              firmwares: list[Autopilot], first_system_id: int) -> list[VehicleProfile | None]:
    """Each vehicle's profile (None: the autopilot's defaults), checked against its autopilot."""
    count = len(firmwares)
    if profiles is None or isinstance(profiles, VehicleProfile):
        out: list[VehicleProfile | None] = [profiles] * count
    else:
        out = list(profiles)
    if len(out) != count:
        raise SimError(f"{len(out)} vehicle profiles given for {count} vehicles")
    for k, (pr, fw) in enumerate(zip(out, firmwares, strict=True)):
        if pr is not None and pr.autopilot != fw.name:
            raise SimError(f"vehicle {first_system_id + k}: profile {pr.source!r} is for "
                           f"{pr.autopilot}, the vehicle is {fw.name}")
    return out


def _addresses(target_host: str, bind_host: str | None) -> tuple[str, str]:
    """The target's IP address and the local address to bind (default: loopback for a
    loopback target, else all interfaces)."""
    try:
        target_ip = socket.gethostbyname(target_host)
    except OSError as e:
        raise SimError(f"cannot resolve target host {target_host!r}: {e}") from None
    if bind_host is None:
        bind_host = "127.0.0.1" if target_ip.startswith("127.") else "0.0.0.0"
    return target_ip, bind_host


def _homes(homes: Sequence[tuple[float, float, float]], count: int) -> list[GeodeticOrigin]:
    """One given home (lat/lon degrees, AMSL m) per vehicle."""
    if len(homes) != count:
        raise SimError(f"{len(homes)} homes given for {count} vehicles")
    return [GeodeticOrigin(*map(float, h)) for h in homes]


def _home_grid(home: tuple[float, float, float], count: int, spacing_m: float):
    """Homes in a row eastwards from ``home``, ``spacing_m`` apart."""
    origin = GeodeticOrigin(*home)
    enu = np.zeros((count, 3))
    enu[:, 0] = np.arange(count) * spacing_m
    lat, lon, alt = enu_to_geodetic(enu, origin)
    return [
        GeodeticOrigin(float(a), float(b), float(c))
        for a, b, c in zip(np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt), strict=True)
    ]


class SimFleet:
    """Simulated multicopters speaking MAVLink 2 over UDP, like N PX4/ArduPilot SITL instances.

    Parameters
    ----------
    count : int
        Number of vehicles.
    autopilot : "px4" or "ardupilot", or a list with one per vehicle
        Flavour of each vehicle.
    base_port : int
        Vehicle i streams to ``target_host:(base_port + i)``.
    target_host : str
        Where streams go.
    home : (lat_deg, lon_deg, alt_m)
        Home of vehicle 0 (AMSL); the others stand ``spacing_m`` further east each.
    spacing_m : float
        Distance between neighbouring homes, m.
    homes : list of (lat_deg, lon_deg, alt_m), optional
        Explicit home per vehicle (overrides ``home``/``spacing_m``).
    speedup : float
        Simulated seconds per wall second.
    truth_dir : path, optional
        Write ``vehicle-<sysid>.truth.csv`` ground truth here.
    seed : int
        Seed of all noise (vehicle i uses a generator spawned from it).
    telemetry_rate_hz : float
        Position/attitude stream rate, simulated Hz.
    wind_enu_m_s, gust_std_m_s, gps_noise_m : optional
        Environment: steady wind (ENU m/s), gust strength (m/s), GPS noise std (m, horizontal).
    ready_after_s : float, optional
        Simulated seconds after boot until armable (default per flavour, PX4 3 s, ArduPilot 8 s).
    quiet_streams : bool
        ArduPilot vehicles stream only HEARTBEAT until asked (like a bare ArduPilot port).
    bind_host : str, optional
        Local address of the vehicles' sockets (default: 127.0.0.1 when the target is on
        loopback, else all interfaces).
    gcs_port : int, optional
        Also stream every vehicle to ``target_host:gcs_port`` (PX4 SITL's shared GCS link is
        14550, where QGroundControl listens by default).
    first_system_id : int
        System id of vehicle 0; the others count up (one vehicle per process or container
        each gets its own id this way).
    profiles : VehicleProfile or list of them, optional
        Fly each vehicle with a :class:`~gcs.core.profile.VehicleProfile`'s speeds,
        accelerations, jerk, acceptance radius and takeoff / landing speed (set as the
        autopilot's parameters; the profile's autopilot must match the vehicle's).
    udp : bool
        Open the MAVLink endpoints (default). Without, the vehicles are reached in-process only
        (:meth:`links`), and the fleet steps them every physics step of the loop clock.
    """

    def __init__(
        self,
        count: int,
        *,
        autopilot: str | Sequence[str] = "px4",
        base_port: int = 14540,
        target_host: str = "127.0.0.1",
        home: tuple[float, float, float] = DEFAULT_HOME,
        spacing_m: float = 10.0,
        homes: Sequence[tuple[float, float, float]] | None = None,
        speedup: float = 1.0,
        truth_dir: str | os.PathLike | None = None,
        seed: int = 0,
        telemetry_rate_hz: float = 10.0,
        wind_enu_m_s: Sequence[float] = (0.0, 0.0, 0.0),
        gust_std_m_s: float = 0.0,
        gps_noise_m: float = 0.3,
        ready_after_s: float | None = None,
        quiet_streams: bool = False,
        bind_host: str | None = None,
        gcs_port: int | None = None,
        first_system_id: int = 1,
        profiles: VehicleProfile | Sequence[VehicleProfile] | None = None,
        udp: bool = True,
    ):
        if count < 1:
            raise SimError(f"need at least one vehicle, not {count}")
        if not 1 <= first_system_id <= 256 - count:
            raise SimError(f"system ids {first_system_id}..{first_system_id + count - 1} are "
                           "not all within 1..255")
        self.first_system_id = first_system_id
        if not speedup > 0:
            raise SimError(f"speedup must be > 0, not {speedup}")
        self.firmwares = _firmwares(autopilot, count)
        self.homes = _homes(homes, count) if homes is not None else _home_grid(home, count,
                                                                               spacing_m)
        self.count = count
        self.base_port = base_port
        self.target_host = target_host
        self.speedup = float(speedup)
        self.truth_dir = None if truth_dir is None else Path(truth_dir)
        self.seed = seed
        self.telemetry_rate_hz = telemetry_rate_hz
        # Environment's fields, each vehicle gets its own Environment (and random state)
        self.environment: dict[str, Any] = dict(
            wind_enu_m_s=np.asarray(wind_enu_m_s, dtype=float), gust_std_m_s=gust_std_m_s,
            gps_noise_h_m=gps_noise_m, gps_noise_v_m=gps_noise_m * 0.5,  # (and the barometer)
        )
        self.ready_after_s = ready_after_s
        self.quiet_streams = quiet_streams
        self._target_ip, self.bind_host = _addresses(target_host, bind_host)
        self.gcs_port = gcs_port
        self.udp = udp
        self.profiles = _profiles(profiles, self.firmwares, first_system_id)
        self.vehicles: list[SimVehicle] = []
        self._task: asyncio.Task | None = None
        self._t0 = 0.0
        self.ticks = 0
        self.late_ticks = 0

    @property
    def endpoints(self) -> list[str]:
        """Connection URLs for a MAVSDK client, one per vehicle."""
        return [f"udpin://0.0.0.0:{self.base_port + i}" for i in range(self.count)]

    def sim_time_s(self) -> float:
        """Simulated seconds since the fleet started."""
        return (asyncio.get_running_loop().time() - self._t0) * self.speedup

    async def sleep_sim(self, duration_s: float) -> None:
        """Wait ``duration_s`` simulated seconds."""
        await asyncio.sleep(duration_s / self.speedup)

    async def __aenter__(self) -> SimFleet:
        loop = asyncio.get_running_loop()
        children = np.random.SeedSequence(self.seed).spawn(self.count)
        if self.truth_dir is not None:
            try:
                self.truth_dir.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise SimError(f"{self.truth_dir}: cannot create the truth folder: {e}") from e
        self._t0 = loop.time()
        epoch = time.time()
        try:
            for i in range(self.count):
                ap = self._autopilot(i, np.random.default_rng(children[i]))
                truth = self._truth(ap.system_id)
                ep, link = (await self._endpoint(loop, ap, i, truth, epoch) if self.udp
                            else (None, None))
                self.vehicles.append(SimVehicle(ap, ep, self.base_port + i, link, truth))
        except BaseException:
            self._close_all()
            raise
        self._task = asyncio.create_task(self._run(), name="gcs-sim-fleet")
        return self

    def _autopilot(self, i: int, rng: np.random.Generator) -> SimAutopilot:
        """Vehicle ``i``'s autopilot, with its profile's parameters set."""
        fw = self.firmwares[i]
        ap = SimAutopilot(
            fw, self.first_system_id + i, self.homes[i], rng,
            environment=Environment(**self.environment),
            ready_after_s=(
                READY_AFTER_S[type(fw)] if self.ready_after_s is None else self.ready_after_s
            ),
        )  # fmt: skip
        ap.vehicle.manual_timeout_s = max(1.0, self.speedup)
        profile = self.profiles[i]
        if profile is not None:
            ap.vehicle.apply_profile(profile)
        return ap

    def _truth(self, system_id: int) -> _TruthWriter | None:
        """The ground-truth writer of one vehicle (None: no truth folder)."""
        if self.truth_dir is None:
            return None
        path = self.truth_dir / f"vehicle-{system_id}.truth.csv"
        try:
            return _TruthWriter(path)
        except OSError as e:
            raise SimError(f"{path}: cannot write ground truth: {e}") from e

    async def _endpoint(self, loop: asyncio.AbstractEventLoop, ap: SimAutopilot, i: int,
                        truth: _TruthWriter | None,
                        epoch_s: float) -> tuple[VehicleEndpoint, UdpLink]:
        """Vehicle ``i``'s UDP socket and MAVLink endpoint (streaming to its port)."""
        try:
            _transport, link = await loop.create_datagram_endpoint(
                lambda: UdpLink(loop.time),
                local_addr=(self.bind_host, 0),
                family=socket.AF_INET,
            )
        except OSError as e:
            if truth is not None:
                truth.close()
            raise SimError(f"vehicle {ap.system_id}: cannot open a UDP socket: {e}") from e
        target = (self._target_ip, self.base_port + i)
        ep = VehicleEndpoint(
            ap, link.sendto, target,
            telemetry_rate_hz=self.telemetry_rate_hz,
            quiet=self.quiet_streams and self.firmwares[i].quiet_until_asked,
            speedup=self.speedup, unix_epoch_s=epoch_s,
        )  # fmt: skip
        if self.gcs_port is not None:
            ep.extra_targets.append((self._target_ip, self.gcs_port))
        link.endpoint = ep
        return ep, link

    async def __aexit__(self, *exc) -> None:
        task, self._task = self._task, None
        try:
            if task is not None:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        except Exception as e:
            raise SimError(f"the simulator stopped: {e!r}") from e
        finally:
            self._close_all()

    def _close_all(self) -> None:
        for v in self.vehicles:
            if v.link is not None and v.link.transport is not None:
                v.link.transport.close()
            if v.truth is not None:
                v.truth.close()

    async def _run(self) -> None:
        try:
            await self._loop()
        except Exception:
            log.exception("simulator stopped")  # at once, not only when the fleet is closed
            raise

    async def _loop(self) -> None:
        loop = asyncio.get_running_loop()
        tick_s = TICK_S if self.udp else MAX_STEP_S / self.speedup
        next_t = loop.time()
        while True:
            now = loop.time()
            sim_t = (now - self._t0) * self.speedup
            for v in self.vehicles:
                v.advance(sim_t, now)
            self.ticks += 1
            next_t += tick_s
            delay = next_t - loop.time()
            if delay < 0:
                self.late_ticks += 1
                next_t = loop.time()
                delay = 0
            await asyncio.sleep(delay)

    def links(self, names: Sequence[str] | None = None, **kw) -> list[InProcessLink]:
        """One :class:`~gcs.sim.inprocess.InProcessLink` per vehicle (names ``v1``.. unless
        given); ``kw`` goes to each (``latency_s``, ``telemetry_hz``)."""
        from gcs.sim.inprocess import InProcessLink

        names = list(names) if names is not None else [f"v{v.system_id}" for v in self.vehicles]
        out = []
        for name, v in zip(names, self.vehicles, strict=True):
            link = InProcessLink(name, vehicle=v.autopilot, speedup=self.speedup, **kw)
            v.links.append(link)
            out.append(link)
        return out

    def stream_stats(self) -> tuple[int, int]:
        """(stream messages sent, of them late by more than one interval) over all vehicles."""
        eps = [v.endpoint for v in self.vehicles if v.endpoint is not None]
        sent = sum(ep.stats.sent for ep in eps)
        late = sum(ep.stats.late for ep in eps)
        return sent, late
