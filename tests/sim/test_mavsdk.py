"""An unmodified MAVSDK 4.x client against the simulator over real UDP, for both flavours.

A small set on purpose (MAVSDK runs on the wall clock): discovery, MissionRaw upload/download
and a flown mission per autopilot, several vehicles at once, MAVSDK's reading of refusals and
parameters, its stream-rate calls on a quiet ArduPilot, and its offboard plugin. The protocol
itself is tested with a raw client in virtual time (test_protocol.py), the flight logic through
the in-process link (test_inprocess.py)."""

from __future__ import annotations

import asyncio
import contextlib

import pymap3d
import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync, ActionError
from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.link.retry import retry
from gcs.sim import SimFleet

from .simtools import horizontal_distance_m, wait_until

SPEEDUP = 20.0
HOME = (47.397742, 8.545594, 488.0)


class Client:
    """One MAVSDK connection to one simulated vehicle, plugins created up front."""

    def __init__(self, mavsdk, system):
        self.mavsdk = mavsdk
        self.system = system
        self.telemetry = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.mission = MissionRawAsync(system)
        self.manual = ManualControlAsync(system)
        self.param = ParamAsync(system)
        self.progress = None
        self._tasks: list[asyncio.Task] = []

    def follow_progress(self) -> None:
        async def run():
            async for p in self.mission.subscribe_mission_progress():
                self.progress = (p.current, p.total)

        self._tasks.append(asyncio.create_task(run()))

    async def close(self) -> None:
        for t in self._tasks:
            t.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await t

    async def wait_armable(self) -> None:
        async def ok():
            return (await self.telemetry.health()).is_armable

        await wait_until(ok, timeout_s=5, what="is_armable")

    async def wait_alt(self, above_m: float, *, timeout_s: float = 5.0) -> None:
        async def ok():
            return (await self.telemetry.position()).relative_altitude_m > above_m

        await wait_until(ok, timeout_s=timeout_s, what=f"altitude above {above_m} m")

    async def wait_disarmed(self, *, timeout_s: float = 10.0) -> None:
        async def ok():
            return not await self.telemetry.armed()

        await wait_until(ok, timeout_s=timeout_s, what="landed and disarmed")


@contextlib.asynccontextmanager
async def connected(fleet: SimFleet):
    """One Mavsdk instance with a connection per vehicle; yields a Client per vehicle."""
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
        for url in fleet.endpoints:
            await m.add_any_connection(url.replace("0.0.0.0", "127.0.0.1"))
        async def all_seen():
            return len(await m.get_systems()) >= fleet.count

        await wait_until(all_seen, timeout_s=10, what="all systems discovered")
        systems = {await s.get_system_id(): s for s in await m.get_systems()}

        async def types_known():
            # A system appears with its first message; its autopilot type with its first
            # HEARTBEAT, which may come a moment later.
            for s in systems.values():
                if (await s.autopilot_type()).name in ("GENERIC", "UNKNOWN"):
                    return False
            return True

        await wait_until(types_known, timeout_s=10, what="autopilot types")
        clients = [Client(m, systems[i + 1]) for i in range(fleet.count)]
        try:
            yield clients
        finally:
            for c in clients:
                await c.close()


def offset(home, east_m: float, north_m: float) -> tuple[int, int]:
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, 0.0, home[0], home[1], home[2])
    return round(lat * 1e7), round(lon * 1e7)


def mission_items(home, *, ardupilot: bool) -> list[MissionItem]:
    """Takeoff, speed, waypoint with hold, speed, waypoint, land: like gcs.export encodes."""
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    mis = mavlink.MAV_FRAME_MISSION
    hx, hy = offset(home, 0, 0)
    ax, ay = offset(home, 0, 20)
    bx, by = offset(home, 15, 20)
    rows = [
        (rel, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, hx, hy, 5.0),
        (mis, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 6.0, 0, 0, 0.0),
        (rel, mavlink.MAV_CMD_NAV_WAYPOINT, 1.0, 1.0, ax, ay, 5.0),
        (mis, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 4.0, 0, 0, 0.0),
        (rel, mavlink.MAV_CMD_NAV_WAYPOINT, 0.0, 1.0, bx, by, 7.0),
        (rel, mavlink.MAV_CMD_NAV_LAND, 0, 0, bx, by, 0.0),
    ]
    if ardupilot:
        rows.insert(0, (mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, hx, hy,
                        home[2]))
    items = []
    for seq, (frame, cmd, p1, p2, x, y, z) in enumerate(rows):
        p3 = -1.0 if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED else 0.0
        items.append(MissionItem(seq, frame, cmd, 1 if seq == 0 else 0, 1, float(p1), float(p2),
                                 p3, float("nan") if cmd != mavlink.MAV_CMD_DO_CHANGE_SPEED
                                 else 0.0, x, y, z, 0))
    return items


async def command(call, what: str):
    """A command as gcs sends every one: through its retry helper. MAVSDK's own deadline is
    0.5 s x 3 of wall time, and at load 8 on 2 cores this process sat unscheduled for up to
    0.35 s at a time: three land() of one fleet all timed out once that way."""
    return await retry(call, vehicle="test", what=what, attempts=3, timeout_s=10.0)


async def take_off(c: Client, flavour: str, alt_m: float = 3.0) -> None:
    await c.wait_armable()
    await command(lambda: c.action.set_takeoff_altitude(alt_m), "set_takeoff_altitude")
    # for ArduPilot, MAVSDK itself switches to GUIDED before the takeoff
    await command(c.action.arm, "arm")
    await command(c.action.takeoff, "takeoff")
    await c.wait_alt(alt_m - 0.8)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
async def test_mission_raw_upload_download_fly_to_completion(flavour, base_port_for):
    port = base_port_for(1)
    async with SimFleet(1, autopilot=flavour, base_port=port, home=HOME, speedup=SPEEDUP,
                        seed=2) as fleet, connected(fleet) as (c,):
        items = mission_items(HOME, ardupilot=flavour == "ardupilot")
        c.follow_progress()
        await c.mission.upload_mission(items)
        back = await c.mission.download_mission()
        assert len(back) == len(items)
        first = 1 if flavour == "ardupilot" else 0
        for a, b in zip(items[first:], back[first:], strict=True):
            assert (a.command, a.x, a.y, a.z, a.param1) == (b.command, b.x, b.y, b.z, b.param1)
        await take_off(c, flavour, alt_m=5.0)
        start_seq = first + 1  # the item after the takeoff, as the fleet starts missions
        await c.mission.set_current_mission_item(start_seq)
        await c.mission.start_mission()

        async def done():
            return c.progress is not None and c.progress[0] == c.progress[1] == len(items)

        await wait_until(done, timeout_s=15, what="mission progress to completion")
        await c.wait_disarmed()
        truth = fleet.vehicles[0].true_state()
        bx, by = offset(HOME, 15, 20)
        assert horizontal_distance_m(truth.lat_deg, truth.lon_deg, bx / 1e7, by / 1e7) < 1.5
        await c.mission.clear_mission()
        left = await c.mission.download_mission()
        assert len(left) == (1 if flavour == "ardupilot" else 0)  # ArduPilot keeps home


@pytest.mark.parametrize("flavours", [["ardupilot", "px4", "ardupilot"]])
async def test_three_vehicles_discovered_and_fly_together(flavours, base_port_for):
    port = base_port_for(3)
    async with SimFleet(3, autopilot=flavours, base_port=port, home=HOME, spacing_m=10.0,
                        speedup=SPEEDUP, seed=5) as fleet, connected(fleet) as clients:
        assert [await c.system.get_system_id() for c in clients] == [1, 2, 3]
        kinds = [(await c.system.autopilot_type()).name for c in clients]
        assert kinds == [f.upper() for f in flavours]
        for c in clients:
            await c.wait_armable()

            async def has_position(c=c):
                return (await c.telemetry.position()).latitude_deg == (
                    await c.telemetry.position()).latitude_deg  # NaN until the first message

            await wait_until(has_position, timeout_s=5, what="position")
        positions = [await c.telemetry.position() for c in clients]
        for i, p in enumerate(positions):
            e, _n, _ = pymap3d.geodetic2enu(p.latitude_deg, p.longitude_deg, HOME[2], *HOME)
            assert e == pytest.approx(10.0 * i, abs=2.0)
        async with asyncio.TaskGroup() as tg:
            for c in clients:
                tg.create_task(take_off(c, "any", alt_m=3.0))
        assert all(v.true_state().in_air for v in fleet.vehicles)
        async with asyncio.TaskGroup() as tg:
            for c in clients:
                tg.create_task(command(c.action.land, "land"))
        for c in clients:
            await c.wait_disarmed()


async def test_arm_refused_until_ready(base_port_for):
    port = base_port_for(1)
    async with SimFleet(1, base_port=port, speedup=1.0, ready_after_s=30.0) as fleet, \
            connected(fleet) as (c,):
        assert not (await c.telemetry.health()).is_armable
        with pytest.raises(ActionError) as e:
            await c.action.arm()
        # TEMPORARILY_REJECTED on the wire; MAVSDK reports it as a refusal, not a timeout.
        assert e.value.result.name in ("COMMAND_DENIED", "BUSY"), e.value.result.name
        assert not fleet.vehicles[0].true_state().armed


async def test_params_read_and_set_change_speed_limit(base_port_for):
    port = base_port_for(1)
    async with SimFleet(1, base_port=port, speedup=SPEEDUP) as fleet, connected(fleet) as (c,):
        assert await c.param.get_param_float("MPC_XY_CRUISE") == pytest.approx(5.0)
        await c.param.set_param_float("MPC_XY_CRUISE", 7.5)
        assert fleet.vehicles[0].autopilot.vehicle.settings.cruise_h_m_s == pytest.approx(7.5)
        assert await c.param.get_param_int("MAV_SYS_ID") == 1


@pytest.mark.parametrize("flavour", ["ardupilot"])
async def test_set_rate_calls_are_accepted(flavour, base_port_for):
    port = base_port_for(1)
    async with SimFleet(1, autopilot=flavour, base_port=port, speedup=SPEEDUP,
                        quiet_streams=True) as fleet, connected(fleet) as (c,):
        t = c.telemetry
        for setter in (t.set_rate_position, t.set_rate_velocity_ned, t.set_rate_home,
                       t.set_rate_in_air, t.set_rate_battery, t.set_rate_gps_info,
                       t.set_rate_health, t.set_rate_attitude_quaternion,
                       t.set_rate_ground_truth):
            await setter(5.0)

        async def armable():
            return (await t.health()).is_armable

        await wait_until(armable, timeout_s=5, what="armable once streams are set")


async def test_offboard_velocity_px4(base_port_for):
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw

    port = base_port_for(1)
    async with SimFleet(1, base_port=port, home=HOME, speedup=SPEEDUP / 2) as fleet, \
            connected(fleet) as (c,):
        off = OffboardAsync(c.system)
        await take_off(c, "px4", alt_m=3.0)
        await off.set_velocity_ned(VelocityNedYaw(0.0, 3.0, 0.0, 90.0))
        await off.start()
        v = fleet.vehicles[0]
        assert v.true_state().mode == "OFFBOARD"
        for _ in range(10):
            await off.set_velocity_ned(VelocityNedYaw(0.0, 3.0, 0.0, 90.0))
            await asyncio.sleep(0.05)
        assert v.true_state().velocity_enu_m_s[0] == pytest.approx(3.0, abs=0.3)
        await off.stop()


