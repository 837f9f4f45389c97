"""One vehicle seen from the ground: its live state and the commands gcs sends it.

:class:`VehicleLink` is the interface the rest of :mod:`gcs.fly` uses (so tests can put a
fault-injecting double, :class:`FaultyLink`, in between); :class:`MavsdkLink` implements it on
MAVSDK 4.x (``mavsdk.asyncio``). Autopilot differences live in :class:`Autopilot` and its
:class:`Px4` / :class:`ArduPilot` subclasses, never in ``if autopilot == ...`` branches elsewhere.

Every command goes through :func:`retry`: each attempt under ``asyncio.timeout``, a bounded
number of attempts for answers that mean "try again" (busy, denied while switching modes, no
answer), then :class:`~gcs.errors.VehicleTimeout` or :class:`~gcs.errors.CommandRejected`.

Telemetry streams are drained each by its own task (MAVSDK queues updates without limit, so a
slow reader would fall behind); the link keeps only the latest value in :class:`VehicleState`.
"""

from __future__ import annotations

import abc
import asyncio
import contextlib
import dataclasses
import json
import logging
import math
import time
from collections.abc import Awaitable, Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, ClassVar

from gcs.errors import CommandRejected, LinkLost, VehicleError, VehicleTimeout
from gcs.export.mission import MissionItem

log = logging.getLogger(__name__)

#: MAVSDK result names that mean "not now, ask again" rather than "no".
TRANSIENT_RESULTS = frozenset(
    {"BUSY", "TIMEOUT", "COMMAND_DENIED", "DENIED", "CONNECTION_ERROR", "NO_SYSTEM", "UNKNOWN"}
)


def _result_name(exc: BaseException) -> str | None:
    r = getattr(exc, "result", None)
    return None if r is None else getattr(r, "name", str(r))


async def retry(
    call: Callable[[], Awaitable[Any]],
    *,
    vehicle: str,
    what: str,
    attempts: int = 3,
    timeout_s: float = 5.0,
    delay_s: float = 0.5,
    transient: Iterable[str] = TRANSIENT_RESULTS,
) -> Any:
    """Run ``call()`` until it succeeds, at most ``attempts`` times — the one retry loop of gcs.

    Parameters
    ----------
    call : callable returning an awaitable
        One attempt, e.g. ``lambda: action.arm()``.
    vehicle, what : str
        Names for the error message ("vehicle a: arm ...").
    attempts : int
        Attempts in all (>= 1).
    timeout_s : float
        Deadline of each attempt, seconds.
    delay_s : float
        Pause between attempts, seconds.
    transient : iterable of str
        Result names (MAVSDK ``<Plugin>Result``) worth retrying; any other error result fails
        at once with :class:`CommandRejected`.

    Raises
    ------
    VehicleTimeout
        No attempt answered within ``timeout_s``.
    CommandRejected
        The vehicle refused (last result code attached).
    LinkLost
        Raised by ``call`` itself (not retried here: the fleet decides).
    """
    transient = frozenset(transient)
    last: BaseException | None = None
    for attempt in range(1, max(1, attempts) + 1):
        try:
            async with asyncio.timeout(timeout_s):
                return await call()
        except TimeoutError as e:
            last = e
            log.info("vehicle %s: %s: no answer in %.1f s (attempt %d)", vehicle, what,
                     timeout_s, attempt)
        except VehicleError:
            raise
        except Exception as e:  # a MAVSDK <Plugin>Error carrying .result
            name = _result_name(e)
            if name is None:
                raise
            last = e
            if name not in transient:
                raise CommandRejected(vehicle, f"{what} refused", name) from e
            log.info("vehicle %s: %s: %s (attempt %d)", vehicle, what, name, attempt)
        if attempt < attempts:
            await asyncio.sleep(delay_s)
    if isinstance(last, TimeoutError):
        raise VehicleTimeout(vehicle, f"{what}: no answer after {attempts} attempts") from last
    raise CommandRejected(
        vehicle, f"{what} still refused after {attempts} attempts", _result_name(last)  # type: ignore[arg-type]
    ) from last


def mission_item_from(item: Any) -> MissionItem:
    """A :class:`MissionItem` from anything with its fields (e.g. a MAVSDK MissionRaw item)."""
    return MissionItem(**{f.name: getattr(item, f.name) for f in dataclasses.fields(MissionItem)})


@dataclass
class VehicleState:
    """Latest known state of one vehicle. Times are ``time.monotonic()`` seconds (wall)."""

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
    mission_current: int = -1
    mission_total: int = 0
    link_losses: int = 0
    events: list[tuple[float, str]] = field(default_factory=list)


class Autopilot:
    """What differs between autopilots, behind one interface (PX4 behaviour by default)."""

    name = "generic"
    #: First mission seq compared after download (ArduPilot rewrites seq 0 with home).
    compare_from_seq = 0
    #: Result names of ``start_mission`` worth retrying.
    start_transient = TRANSIENT_RESULTS
    #: MAVSDK FlightMode name -> this autopilot's own mode name.
    mode_names: ClassVar[dict[str, str]] = {}
    #: Telemetry the client must ask for explicitly (topic -> Hz).
    stream_rates_hz: ClassVar[dict[str, float]] = {}

    #: Smallest altitude step the autopilot stores, metres (PX4: float32; ArduPilot: cm).
    z_resolution_m = 0.0

    def readback_ignores(self, command: int) -> frozenset[str]:
        """Item fields this autopilot does not keep for ``command`` (not compared)."""
        return frozenset()

    async def before_arm(self, link: MavsdkLink) -> None:
        """Bring the vehicle into a mode it can arm in (nothing to do on PX4)."""

    def mode_name(self, mavsdk_mode: str) -> str:
        return self.mode_names.get(mavsdk_mode, mavsdk_mode)

    def mission_finished(self, current: int, total: int, uploaded: int) -> bool:
        """Whether mission progress says the mission is done."""
        n = total if total > 0 else uploaded
        return n > 0 and current >= n

    def speed_note(self) -> str:
        return "DO_CHANGE_SPEED holds until the next speed item of the mission"


class Px4(Autopilot):
    """PX4: seq 0 is the first item; start right after upload is sometimes DENIED (retried)."""

    name = "px4"
    mode_names: ClassVar[dict[str, str]] = {
        "HOLD": "AUTO.LOITER", "MISSION": "AUTO.MISSION", "RETURN_TO_LAUNCH": "AUTO.RTL",
        "LAND": "AUTO.LAND", "TAKEOFF": "AUTO.TAKEOFF", "POSCTL": "POSCTL", "ALTCTL": "ALTCTL",
    }
    # PX4 streams everything on its onboard link; asking anyway is harmless and sets the rate.
    stream_rates_hz: ClassVar[dict[str, float]] = {"position": 10.0, "velocity_ned": 10.0}


class ArduPilot(Autopilot):
    """ArduPilot: seq 0 is home, nothing streamed until asked, progress via MISSION_CURRENT."""

    name = "ardupilot"
    compare_from_seq = 1
    mode_names: ClassVar[dict[str, str]] = {
        "HOLD": "BRAKE/LOITER", "MISSION": "AUTO", "RETURN_TO_LAUNCH": "RTL", "LAND": "LAND",
        "TAKEOFF": "GUIDED", "OFFBOARD": "GUIDED", "POSCTL": "POSHOLD", "ALTCTL": "ALT_HOLD",
    }
    stream_rates_hz: ClassVar[dict[str, float]] = {
        "position": 10.0, "velocity_ned": 10.0, "home": 1.0, "in_air": 2.0, "battery": 1.0,
        "gps_info": 1.0, "health": 1.0,
    }

    z_resolution_m = 0.01  # AP_Mission stores altitudes in centimetres
    #: Seen on ArduCopter 4.7 SITL: it drops NAV_WAYPOINT's acceptance/pass radius, answers
    #: frame 0 for commands without a location, and fills NAV_LAND's yaw/precision params.
    _IGNORED: ClassVar[dict[int, frozenset[str]]] = {
        16: frozenset({"param2", "param3"}),  # NAV_WAYPOINT
        21: frozenset({"param1", "param2", "param3", "param4"}),  # NAV_LAND
        20: frozenset({"frame"}),  # NAV_RETURN_TO_LAUNCH
        178: frozenset({"frame"}),  # DO_CHANGE_SPEED
    }

    def readback_ignores(self, command: int) -> frozenset[str]:
        return self._IGNORED.get(int(command), frozenset())

    #: Modes ArduCopter arms in (seen: it stays in LAND after a mission's NAV_LAND, and
    #: MAVSDK's hold puts it in BRAKE; neither is armable).
    _ARMABLE = frozenset({"GUIDED", "STABILIZED", "STABILIZE", "ALT_HOLD", "POSHOLD", "LOITER"})
    COPTER_GUIDED = 4

    async def before_arm(self, link: MavsdkLink) -> None:
        if link.state.mode in self._ARMABLE:
            return
        link.event(f"mode {link.state.mode} is not armable: switching to GUIDED")
        # MAVSDK has no "set GUIDED" call: send MAV_CMD_DO_SET_MODE (custom mode) directly.
        await link.command_long(176, 1.0, float(self.COPTER_GUIDED), what="set mode GUIDED")
        await asyncio.sleep(0.3)

    def mission_finished(self, current: int, total: int, uploaded: int) -> bool:
        # MAVSDK reports total = 0 on ArduPilot; done when current reaches the item count.
        return uploaded > 0 and current >= uploaded


def autopilot_for(kind: str) -> Autopilot:
    """The adapter for an autopilot name (``px4``, ``ardupilot``; anything else: PX4-like)."""
    return {"px4": Px4, "ardupilot": ArduPilot}.get(kind.lower(), Autopilot)()


class VehicleLink(abc.ABC):
    """One vehicle: state kept up to date by :meth:`run`, and commands.

    ``name`` identifies it in messages; ``autopilot`` is its :class:`Autopilot` adapter.
    Listeners added with :meth:`on_position` are called (synchronously, in the loop) after
    every position update.
    """

    name: str
    system_id: int
    autopilot: Autopilot
    state: VehicleState

    def __init__(self) -> None:
        self._position_listeners: list[Callable[[VehicleLink], None]] = []

    def on_position(self, fn: Callable[[VehicleLink], None]) -> Callable[[], None]:
        """Call ``fn(link)`` after each position update; returns a function that removes it."""
        self._position_listeners.append(fn)

        def remove() -> None:
            if fn in self._position_listeners:
                self._position_listeners.remove(fn)

        return remove

    def _notify_position(self) -> None:
        for fn in list(self._position_listeners):
            fn(self)

    @abc.abstractmethod
    async def run(self, heartbeat_timeout_s: float) -> None:
        """Keep :attr:`state` current until cancelled."""

    @abc.abstractmethod
    async def arm(self) -> None: ...
    @abc.abstractmethod
    async def takeoff(self, alt_m: float) -> None: ...
    @abc.abstractmethod
    async def land(self) -> None: ...
    @abc.abstractmethod
    async def return_to_launch(self) -> None: ...
    @abc.abstractmethod
    async def hold(self) -> None: ...
    @abc.abstractmethod
    async def goto(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None: ...
    @abc.abstractmethod
    async def set_speed(self, speed_m_s: float) -> None: ...
    @abc.abstractmethod
    async def upload_mission(self, items: list[MissionItem]) -> None: ...
    @abc.abstractmethod
    async def download_mission(self) -> list[MissionItem]: ...
    @abc.abstractmethod
    async def set_current_item(self, seq: int) -> None: ...
    @abc.abstractmethod
    async def start_mission(self) -> None: ...
    @abc.abstractmethod
    async def pause_mission(self) -> None: ...
    @abc.abstractmethod
    async def start_manual(self) -> None: ...
    @abc.abstractmethod
    async def manual_input(self, x: float, y: float, z: float, r: float) -> None: ...

    def event(self, text: str) -> None:
        self.state.events.append((time.monotonic(), text))
        log.info("vehicle %s: %s", self.name, text)

    def require_alive(self, what: str) -> None:
        if not self.state.link_alive:
            raise LinkLost(self.name, f"{what}: no heartbeat")


class MavsdkLink(VehicleLink):
    """A vehicle through MAVSDK 4.x plugins on one discovered ``System``.

    Parameters
    ----------
    system : mavsdk.asyncio.System
    name : str
    system_id : int
    autopilot : Autopilot
    command_timeout_s : float
        Deadline of one command attempt, wall seconds.
    time_scale : float
        Vehicle seconds per wall second (heartbeat timeouts are in vehicle seconds).
    """

    def __init__(self, system, name: str, system_id: int, autopilot: Autopilot, *,
                 command_timeout_s: float = 5.0, time_scale: float = 1.0):
        super().__init__()
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        self.system = system
        self.name = name
        self.system_id = system_id
        self.autopilot = autopilot
        self.state = VehicleState()
        self.command_timeout_s = command_timeout_s
        self.time_scale = time_scale
        # Created early: cached getters return NaN until a plugin has received a message.
        self.telemetry = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.mission = MissionRawAsync(system)
        self.manual = ManualControlAsync(system)
        self.direct = MavlinkDirectAsync(system)
        self.uploaded_count = 0

    async def _cmd(self, what: str, call, *, attempts: int = 3, transient=TRANSIENT_RESULTS,
                   timeout_s: float | None = None):
        self.require_alive(what)
        return await retry(call, vehicle=self.name, what=what, attempts=attempts,
                           timeout_s=timeout_s or self.command_timeout_s, transient=transient)

    # ---- telemetry ---------------------------------------------------------------------

    async def run(self, heartbeat_timeout_s: float = 2.5) -> None:
        async with asyncio.TaskGroup() as tg:
            tg.create_task(self._drain(self.telemetry.subscribe_position(), self._on_position))
            tg.create_task(self._drain(self.telemetry.subscribe_velocity_ned(), self._on_vel))
            tg.create_task(self._drain(self.telemetry.subscribe_armed(), self._on_armed))
            tg.create_task(self._drain(self.telemetry.subscribe_in_air(), self._on_in_air))
            tg.create_task(self._drain(self.telemetry.subscribe_flight_mode(), self._on_mode))
            tg.create_task(self._drain(self.telemetry.subscribe_battery(), self._on_battery))
            tg.create_task(self._drain(self.telemetry.subscribe_home(), self._on_home))
            tg.create_task(self._drain(self.telemetry.subscribe_heading(), self._on_heading))
            tg.create_task(
                self._drain(self.mission.subscribe_mission_progress(), self._on_progress))
            tg.create_task(
                self._drain(self.direct.subscribe_message("HEARTBEAT"), self._on_heartbeat))
            tg.create_task(self._watchdog(heartbeat_timeout_s))
            tg.create_task(self._request_streams())

    async def _drain(self, stream, handler) -> None:
        try:
            async for value in stream:
                handler(value)
        finally:
            await stream.aclose()

    async def _request_streams(self) -> None:
        """Ask for the telemetry this autopilot does not stream on its own (again on reconnect)."""
        for topic, hz in self.autopilot.stream_rates_hz.items():
            setter = getattr(self.telemetry, f"set_rate_{topic}")
            try:
                await retry(lambda s=setter, h=hz: s(h), vehicle=self.name,  # type: ignore[misc]
                            what=f"set_rate_{topic}", attempts=2, timeout_s=3.0)
            except VehicleError as e:
                log.info("%s", e)
        with contextlib.suppress(Exception):
            async with asyncio.timeout(3.0):
                h = await self.telemetry.home()
                self._on_home(h)

    async def _watchdog(self, timeout_s: float) -> None:
        period = min(0.2, timeout_s / 5 / self.time_scale)
        while True:
            t0 = time.monotonic()
            await asyncio.sleep(period)
            if time.monotonic() - t0 > 2 * period + 0.05:
                # The loop itself was stalled (busy CPU): heartbeats may be waiting in the
                # queue. Let them in before judging the link.
                for _ in range(3):
                    await asyncio.sleep(0)
                continue
            # Vehicle seconds: heartbeats come at 1 Hz of the vehicle's clock.
            alive = (time.monotonic() - self.state.last_heartbeat) * self.time_scale <= timeout_s
            if alive != self.state.link_alive:
                self.state.link_alive = alive
                if alive:
                    self.event("link up (heartbeat)")
                else:
                    self.state.link_losses += 1
                    self.event(f"link lost: no heartbeat for {timeout_s:.1f} s")

    def _on_heartbeat(self, msg) -> None:
        self.state.last_heartbeat = time.monotonic()
        if not self.state.link_alive:
            self.state.link_alive = True
            self.event("link up (heartbeat)")
            asyncio.get_running_loop().create_task(self._request_streams())
        with contextlib.suppress(Exception):
            f = json.loads(msg.fields_json)
            self.state.armed = bool(int(f.get("base_mode", 0)) & 128)

    def _on_position(self, p) -> None:
        s = self.state
        s.lat_deg, s.lon_deg = p.latitude_deg, p.longitude_deg
        s.alt_amsl_m, s.rel_alt_m = p.absolute_altitude_m, p.relative_altitude_m
        s.last_position = time.monotonic()
        self._notify_position()

    def _on_vel(self, v) -> None:
        self.state.vel_ned_m_s = (v.north_m_s, v.east_m_s, v.down_m_s)

    def _on_armed(self, a) -> None:
        self.state.armed = bool(a)

    def _on_in_air(self, a) -> None:
        self.state.in_air = bool(a)

    def _on_mode(self, m) -> None:
        self.state.mode = self.autopilot.mode_name(getattr(m, "name", str(m)))

    def _on_heading(self, h) -> None:
        self.state.heading_deg = h.heading_deg

    def _on_battery(self, b) -> None:
        self.state.battery_pct = b.remaining_percent

    def _on_home(self, h) -> None:
        if math.isfinite(h.latitude_deg):
            self.state.home = (h.latitude_deg, h.longitude_deg, h.absolute_altitude_m)

    def _on_progress(self, p) -> None:
        self.state.mission_current, self.state.mission_total = p.current, p.total

    # ---- commands ----------------------------------------------------------------------

    async def command_long(self, command: int, *params: float, what: str) -> None:
        """Send a COMMAND_LONG through MAVSDK's MavlinkDirect and require ACCEPTED."""
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        fields = {"target_system": self.system_id, "target_component": 1, "command": command,
                  "confirmation": 0}
        for k in range(7):
            fields[f"param{k + 1}"] = float(params[k]) if k < len(params) else 0.0  # type: ignore[assignment]
        msg = MavlinkMessage(message_name="COMMAND_LONG", system_id=0, component_id=0,
                             target_system_id=self.system_id, target_component_id=1,
                             fields_json=json.dumps(fields))

        async def once():
            ack = await self.direct.send_command(msg)
            result = int(json.loads(ack.fields_json or "{}").get("result", -1))
            if result != 0:  # MAV_RESULT_ACCEPTED
                raise CommandRejected(self.name, f"{what} refused", f"MAV_RESULT {result}")

        await self._cmd(what, once, attempts=2)

    async def arm(self) -> None:
        await self.autopilot.before_arm(self)
        # FAILED covers pre-arm checks that are still settling (EKF, GPS): worth a few tries.
        await self._cmd("arm", self.action.arm, attempts=5,
                        transient=TRANSIENT_RESULTS | {"FAILED"})

    async def takeoff(self, alt_m: float) -> None:
        await self._cmd("set takeoff altitude",
                        lambda: self.action.set_takeoff_altitude(float(alt_m)))
        await self._cmd("takeoff", self.action.takeoff)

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
        from mavsdk.plugins.mission_raw import MissionItem

        raw = [MissionItem(**vars(it)) for it in items]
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
        await retry(self.mission.start_mission, vehicle=self.name, what="start mission",
                    attempts=5, delay_s=1.0, timeout_s=self.command_timeout_s,
                    transient=self.autopilot.start_transient)

    async def pause_mission(self) -> None:
        await self._cmd("pause mission", self.mission.pause_mission)

    async def start_manual(self) -> None:
        # Position control needs a stream of inputs first (else the autopilot refuses).
        for _ in range(5):
            await self.manual_input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.05)
        await self._cmd("start position control", self.manual.start_position_control)

    async def manual_input(self, x: float, y: float, z: float, r: float) -> None:
        await self.manual.set_manual_control_input(float(x), float(y), float(z), float(r))


class FaultyLink(VehicleLink):
    """A test double wrapping a real link: fails chosen commands on purpose.

    ``fail[name] = exc`` raises ``exc`` the next time command ``name`` (a method name, e.g.
    ``"download_mission"``) is called; ``delay[name] = seconds`` delays it. Everything else is
    passed to the wrapped link.
    """

    def __init__(self, inner: VehicleLink):
        self.inner = inner
        self.fail: dict[str, BaseException] = {}
        self.delay: dict[str, float] = {}

    def __getattr__(self, name):
        return getattr(self.inner, name)

    @property
    def state(self):  # type: ignore[override]
        return self.inner.state

    def on_position(self, fn):
        return self.inner.on_position(fn)

    async def _call(self, method: str, *args):
        if method in self.delay:
            await asyncio.sleep(self.delay.pop(method))
        if method in self.fail:
            raise self.fail.pop(method)
        return await getattr(self.inner, method)(*args)

    async def run(self, heartbeat_timeout_s: float = 2.5) -> None:
        await self.inner.run(heartbeat_timeout_s)

    async def arm(self): return await self._call("arm")
    async def takeoff(self, alt_m): return await self._call("takeoff", alt_m)
    async def land(self): return await self._call("land")
    async def return_to_launch(self): return await self._call("return_to_launch")
    async def hold(self): return await self._call("hold")
    async def goto(self, *a): return await self._call("goto", *a)
    async def set_speed(self, s): return await self._call("set_speed", s)
    async def upload_mission(self, items): return await self._call("upload_mission", items)
    async def download_mission(self): return await self._call("download_mission")
    async def set_current_item(self, seq): return await self._call("set_current_item", seq)
    async def start_mission(self): return await self._call("start_mission")
    async def pause_mission(self): return await self._call("pause_mission")
    async def start_manual(self): return await self._call("start_manual")
    async def manual_input(self, *a): return await self._call("manual_input", *a)
