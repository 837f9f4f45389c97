"""A vehicle through MAVSDK 4.x (``mavsdk.asyncio``): :class:`MavsdkLink`.

Telemetry streams are drained each by its own task in the link's ``TaskGroup`` (MAVSDK queues
updates without limit, so a slow reader would fall behind); the link keeps only the latest value
in :class:`~gcs.link.state.VehicleState`. Besides MAVSDK's telemetry it reads
SYSTEM_TIME through MavlinkDirect for the vehicle's own clock (``time_boot_ms``, about 1 Hz: light
to parse), which the fleet's plan clock follows.
Every command goes through :func:`~gcs.link.retry.retry`.

Setpoint following uses MAVSDK Offboard on both autopilots: MAVSDK maps its Offboard mode to
ArduCopter's GUIDED and sends SET_POSITION_TARGET_LOCAL_NED (position + velocity
feed-forward), which both PX4 offboard and ArduCopter GUIDED follow.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math

import numpy as np

from gcs.autopilot import MAV_CMD, MAV_MODE_FLAG, MAV_RESULT, Autopilot, Mode
from gcs.core.trajectory import GeodeticOrigin, enu_to_geodetic, geodetic_to_enu
from gcs.errors import CommandRejected, VehicleError
from gcs.export.mission import MissionItem
from gcs.link.interface import VehicleLink, mission_item_from
from gcs.link.retry import SETTLING_RESULTS, TRANSIENT_RESULTS, retry
from gcs.link.state import VehicleState

log = logging.getLogger(__name__)


def _now() -> float:
    return asyncio.get_running_loop().time()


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


class MavsdkLink(VehicleLink):
    """A vehicle through MAVSDK 4.x plugins on one discovered ``System``.

    Parameters
    ----------
    system : mavsdk.asyncio.System
    name : str
    system_id : int
    autopilot : Autopilot
    endpoint : int
        Index of the fleet endpoint the vehicle was found on (for per-endpoint tlogs).
    command_timeout_s : float
        Deadline of one command attempt, wall seconds.
    time_scale : float
        Vehicle seconds per wall second (heartbeat timeouts are in vehicle seconds).
    """

    supports_setpoints = True
    #: MAVSDK's own system id as a ground station (its default).
    gcs_system_id = 245

    def __init__(self, system, name: str, system_id: int, autopilot: Autopilot, *,
                 endpoint: int = 0, command_timeout_s: float = 5.0, time_scale: float = 1.0):
        super().__init__()
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.param import ParamAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        self.system = system
        self.name = name
        self.system_id = system_id
        self.autopilot = autopilot
        self.endpoint = endpoint
        self.state = VehicleState()
        self.command_timeout_s = command_timeout_s
        self.time_scale = time_scale
        # Created early: cached getters return NaN until a plugin has received a message.
        self.telemetry = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.mission = MissionRawAsync(system)
        self.manual = ManualControlAsync(system)
        self.direct = MavlinkDirectAsync(system)
        self.offboard = OffboardAsync(system)
        self.param = ParamAsync(system)
        self.uploaded_count = 0
        #: What each parameter gcs changed was before its first change (restore_params).
        self._param_originals: dict[str, float | int] = {}
        self._link_up = asyncio.Event()
        #: The vehicle's local NED frame: latest local position (loop stamp, ENU m) and the
        #: geodetic origin estimates it gives with the global position (median used).
        self._local: tuple[float, np.ndarray] | None = None
        self._origins: list[np.ndarray] = []

    async def _cmd(self, what: str, call, *, attempts: int = 3, transient=TRANSIENT_RESULTS,
                   timeout_s: float | None = None, delay_s: float = 0.5):
        self.require_alive(what)
        t0 = _now()
        out = await retry(call, vehicle=self.name, what=what, attempts=attempts,
                          timeout_s=timeout_s or self.command_timeout_s, transient=transient,
                          delay_s=delay_s)
        # Half the quickest answered command is the link's one-way latency, at most (retries and
        # the autopilot's own handling only make a round trip longer).
        half_rtt_s = (_now() - t0) / 2.0
        if self.state.latency_s <= 0.0 or half_rtt_s < self.state.latency_s:
            self.state.latency_s = half_rtt_s
        return out

    # ---- telemetry ---------------------------------------------------------------------

    async def run(self, heartbeat_timeout_s: float = 2.5) -> None:
        t, d = self.telemetry, self._drain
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
                setter = getattr(self.telemetry, f"set_rate_{topic}")
                try:
                    await retry(lambda s=setter, h=hz: s(h), vehicle=self.name,  # type: ignore[misc]
                                what=f"set_rate_{topic}", attempts=2, timeout_s=3.0)
                except VehicleError as e:
                    log.info("%s", e)
            with contextlib.suppress(Exception):
                async with asyncio.timeout(3.0):
                    self._on_home(await self.telemetry.home())

    async def _watchdog(self, timeout_s: float) -> None:
        """Link lost when no heartbeat came for ``timeout_s`` vehicle seconds, plus what this
        machine's own scheduling delays a heartbeat by (:class:`LagAllowance`): at load 8 on
        2 cores this process sat up to 0.35 s unscheduled, and heartbeats of a simulator at
        6x (2.5 vehicle s = 0.42 wall s) arrived up to 0.44 s apart with the link alive."""
        period = min(0.2, timeout_s / 5 / self.time_scale)
        lag = LagAllowance()
        while True:
            t0 = _now()
            await asyncio.sleep(period)
            late_s = _now() - t0 - period
            lag.observe(late_s, _now())
            if late_s > period + 0.05:
                # The loop itself was stalled (busy CPU): heartbeats may be waiting in the
                # queue. Let them in before judging the link.
                for _ in range(3):
                    await asyncio.sleep(0)
                continue
            gap_s = _now() - self.state.last_heartbeat
            alive = gap_s <= timeout_s / self.time_scale + lag.allowance_s(_now())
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
        self.state.last_heartbeat = _now()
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
            self.state.vehicle_time = (boot_ms / 1000.0, _now())

    def _on_position(self, p) -> None:
        s = self.state
        s.lat_deg, s.lon_deg = p.latitude_deg, p.longitude_deg
        s.alt_amsl_m, s.rel_alt_m = p.absolute_altitude_m, p.relative_altitude_m
        s.last_position = _now()
        self._estimate_origin()
        self._notify_position()

    def _on_raw_gps(self, g) -> None:
        # GPS_RAW_INT h_acc / v_acc; 0 or NaN: the receiver does not say
        h, v = float(g.horizontal_uncertainty_m), float(g.vertical_uncertainty_m)
        self.state.pos_accuracy_h_m = h if h > 0 else math.nan
        self.state.pos_accuracy_v_m = v if v > 0 else math.nan

    def _on_local(self, pv) -> None:
        p = pv.position
        enu = np.array([p.east_m, p.north_m, -p.down_m], float)
        if np.isfinite(enu).all():
            self._local = (_now(), enu)

    def _estimate_origin(self) -> None:
        """Where the local NED frame's origin is, from a global and a local position taken
        within 0.2 s of each other (kept: the median of the last 50 estimates)."""
        s = self.state
        if self._local is None or not s.has_position or _now() - self._local[0] > 0.2:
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

    # ---- commands ----------------------------------------------------------------------

    async def command_long(self, command: int, *params: float, what: str) -> None:
        """Send a COMMAND_LONG through MAVSDK's MavlinkDirect and require ACCEPTED."""
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        fields: dict[str, float] = {"target_system": self.system_id, "target_component": 1,
                                    "command": command, "confirmation": 0}
        for k in range(7):
            fields[f"param{k + 1}"] = float(params[k]) if k < len(params) else 0.0
        msg = MavlinkMessage(message_name="COMMAND_LONG", system_id=0, component_id=0,
                             target_system_id=self.system_id, target_component_id=1,
                             fields_json=json.dumps(fields))

        async def once():
            ack = await self.direct.send_command(msg)
            result = int(json.loads(ack.fields_json or "{}").get("result", -1))
            if result != MAV_RESULT.ACCEPTED:
                try:
                    name = MAV_RESULT(result).name
                except ValueError:
                    name = str(result)
                raise CommandRejected(self.name, f"{what} refused", name)

        await self._cmd(what, once, attempts=2)

    async def prepare_to_arm(self) -> None:
        if self.state.mode in self.autopilot.unready_modes and not self.state.armed:
            self.event(f"in {self.state.mode} on the ground: switching to Hold so it can arm")
            await self.hold()

    async def arm(self) -> None:
        armable = self.autopilot.armable_modes
        if armable is not None and self.state.mode not in armable:
            self.event(f"mode {self.state.mode} is not armable: switching to GUIDED")
            # MAVSDK has no "set GUIDED" call: send MAV_CMD_DO_SET_MODE (custom mode) directly.
            await self.command_long(MAV_CMD.DO_SET_MODE,
                                    *self.autopilot.set_mode_params(Mode.GUIDED),
                                    what="set mode GUIDED")
            await asyncio.sleep(0.3)
        # FAILED / TEMPORARILY_REJECTED: pre-arm checks still settling (EKF, GPS).
        await self._cmd("arm", self.action.arm, attempts=8, transient=SETTLING_RESULTS,
                        delay_s=1.0)

    async def takeoff(self, alt_m: float) -> None:
        await self._cmd("set takeoff altitude",
                        lambda: self.action.set_takeoff_altitude(float(alt_m)))
        await self._cmd("takeoff", self.action.takeoff, attempts=5, transient=SETTLING_RESULTS,
                        delay_s=1.0)

    async def land(self) -> None:
        await self._cmd("land", self.action.land)

    async def return_to_launch(self) -> None:
        await self._cmd("return to launch", self.action.return_to_launch)

    async def hold(self) -> None:
        await self._cmd("hold", self.action.hold)

    async def goto(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None:
        await self._cmd("goto", lambda: self.action.goto_location(
            float(lat_deg), float(lon_deg), float(alt_amsl_m), float("nan")))

    async def set_speed(self, speed_m_s: float) -> None:
        await self._cmd("change speed", lambda: self.action.set_current_speed(float(speed_m_s)),
                        attempts=2)

    async def upload_mission(self, items: list[MissionItem]) -> None:
        from mavsdk.plugins.mission_raw import MissionItem as RawItem

        raw = [RawItem(**vars(self.autopilot.to_wire(it))) for it in items]
        await self._cmd("mission upload", lambda: self.mission.upload_mission(raw),
                        attempts=2, timeout_s=max(10.0, 0.2 * len(raw)),
                        transient={"BUSY", "TIMEOUT"})
        self.uploaded_count = len(items)

    async def download_mission(self) -> list[MissionItem]:
        got = await self._cmd("mission download", self.mission.download_mission, attempts=2,
                              timeout_s=max(10.0, 0.2 * self.uploaded_count),
                              transient={"BUSY", "TIMEOUT"})
        return [mission_item_from(it) for it in got]

    async def set_current_item(self, seq: int) -> None:
        await self._cmd("set current item", lambda: self.mission.set_current_mission_item(seq))

    async def start_mission(self) -> None:
        # PX4 sometimes answers DENIED straight after an upload; a retry a second later works.
        await self._cmd("start mission", self.mission.start_mission, attempts=5, delay_s=1.0)

    async def pause_mission(self) -> None:
        await self._cmd("pause mission", self.mission.pause_mission)

    async def _remember(self, name: str, get) -> None:
        """Read a parameter's value before gcs first changes it, so it can be put back."""
        if name in self._param_originals:
            return
        try:
            self._param_originals[name] = await self._cmd(
                f"read {name}", lambda: get(name), attempts=2, timeout_s=3.0)
        except VehicleError as e:
            self.event(f"could not read {name} before changing it ({e.problem}): "
                       "it stays changed after the flight")

    async def read_param(self, name: str) -> float | None:
        try:
            return float(await self._cmd(f"read {name}", lambda: self.param.get_param_float(name),
                                         attempts=1, timeout_s=2.0))
        except VehicleError:
            return None

    async def set_param_float(self, name: str, value: float) -> None:
        await self._remember(name, self.param.get_param_float)
        await self._cmd(f"set {name}", lambda: self.param.set_param_float(name, float(value)),
                        attempts=2, timeout_s=3.0)

    async def configure_setpoint_loss(self) -> None:
        for name, value in self.autopilot.setpoint_loss_params().items():
            try:
                if isinstance(value, int):
                    await self.set_param_int(name, value)
                else:
                    await self.set_param_float(name, value)
                self.event(f"{name} = {value}")
            except VehicleError as e:
                self.event(f"could not set {name} = {value}: {e.problem}")

    async def set_param_int(self, name: str, value: int) -> None:
        await self._remember(name, self.param.get_param_int)
        await self._cmd(f"set {name}", lambda: self.param.set_param_int(name, int(value)),
                        attempts=2, timeout_s=3.0)

    async def restore_params(self) -> None:
        """Put back every parameter gcs changed (setpoint-loss behaviour, manual-input GCS id),
        so the vehicle is left as the user had it; best effort, each failure an event."""
        originals, self._param_originals = self._param_originals, {}
        for name, value in originals.items():
            setter = (self.param.set_param_int if isinstance(value, int)
                      else self.param.set_param_float)
            try:
                await self._cmd(f"restore {name}", lambda s=setter, n=name, v=value: s(n, v),
                                attempts=2, timeout_s=3.0)
                self.event(f"{name} restored to {value}")
            except VehicleError as e:
                self.event(f"could not restore {name} to {value}: {e.problem}")

    async def _accept_manual_input(self) -> None:
        """Make the vehicle accept this ground station's MANUAL_CONTROL (set the parameter
        naming the one GCS it listens to, where the autopilot has one)."""
        names = self.autopilot.gcs_sysid_params
        for name in names:
            try:
                await self.set_param_int(name, self.gcs_system_id)
            except VehicleError:
                continue
            self.event(f"{name} = {self.gcs_system_id}: manual input from gcs accepted")
            return
        if names:
            self.event(f"could not set the GCS system id parameter: the vehicle may ignore "
                       f"manual input from gcs (set {names[0]} to {self.gcs_system_id})")

    async def start_manual(self) -> None:
        await self._accept_manual_input()
        # Position control needs a stream of inputs first (else the autopilot refuses).
        for _ in range(5):
            await self.manual_input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.05)
        await self._cmd("start position control", self.manual.start_position_control)

    async def manual_input(self, x: float, y: float, z: float, r: float) -> None:
        await self.manual.set_manual_control_input(float(x), float(y), float(z), float(r))

    # ---- setpoints ---------------------------------------------------------------------

    def _setpoint(self, geo, vel_ned_m_s, origin: GeodeticOrigin):
        from mavsdk.plugins.offboard import PositionNedYaw, VelocityNedYaw

        lat, lon, alt = geo
        e, n, u = (float(x) for x in geodetic_to_enu(lat, lon, alt, origin))
        yaw = self.state.heading_deg if math.isfinite(self.state.heading_deg) else 0.0
        return (PositionNedYaw(n, e, -u, yaw), VelocityNedYaw(*map(float, vel_ned_m_s), yaw))

    async def start_setpoints(self, geo, vel_ned_m_s, accel_ned_m_s2=None) -> None:
        # Setpoints go in the vehicle's local NED frame: its origin must be known first.
        try:
            async with asyncio.timeout(5.0):
                while self.local_origin() is None:  # noqa: ASYNC110 - filled by telemetry
                    await asyncio.sleep(0.1)
        except TimeoutError:
            raise VehicleError(self.name, "no local position: cannot follow setpoints "
                                          "(use --follow mission)") from None
        # Offboard needs a setpoint stream before it is started.
        for _ in range(3):
            await self.send_setpoint(geo, vel_ned_m_s, accel_ned_m_s2)
            await asyncio.sleep(0.05)
        await self._cmd("start offboard", self.offboard.start, attempts=3, delay_s=0.3)

    async def send_setpoint(self, geo, vel_ned_m_s, accel_ned_m_s2=None) -> None:
        origin = self.local_origin()
        if origin is None:
            raise VehicleError(self.name, "setpoint: local frame origin not known")
        pos, vel = self._setpoint(geo, vel_ned_m_s, origin)
        if accel_ned_m_s2 is None:
            await self.offboard.set_position_velocity_ned(pos, vel)
            return
        from mavsdk.plugins.offboard import AccelerationNed

        # SET_POSITION_TARGET_LOCAL_NED with position, velocity and acceleration: PX4 offboard
        # and ArduCopter GUIDED (pos-vel-accel target) both take the acceleration feed-forward.
        await self.offboard.set_position_velocity_acceleration_ned(
            pos, vel, AccelerationNed(*map(float, accel_ned_m_s2)))

    async def stop_setpoints(self) -> None:
        await self._cmd("stop offboard", self.offboard.stop, attempts=2)
