"""What every autopilot has to say about itself; :mod:`.px4` and :mod:`.ardupilot` fill it in.

An :class:`Autopilot` holds the differences between PX4 and ArduPilot Copter that export, fly
and the simulator need, as data and small pure methods: how a mission is laid out (a home item
at seq 0 or not, the yaw of navigation items), what the vehicle keeps of each uploaded item
(:meth:`Autopilot.quantise`: exactly what a read-back returns), how flight modes go on the wire,
the names and units of the parameters gcs reads or sets, and the MAVSDK-facing names the fly
side shows. No I/O, no asyncio, no MAVSDK.

The parameter table (:class:`ParamNames`, filled in by each autopilot) is the one place that
knows which real parameter, in which unit, stands behind each number of a
:class:`~gcs.core.profile.VehicleProfile`: the profile holds SI values only, and
:meth:`Autopilot.profile_parameters` / :meth:`Autopilot.profile_differences` translate.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from typing import ClassVar, TypeVar

import numpy as np

from gcs.autopilot.items import MissionItem
from gcs.autopilot.mavlink import MAV_AUTOPILOT, MAV_MODE_FLAG, MAV_RESULT
from gcs.autopilot.modes import AUTO_MODES, MANUAL_MODES, Mode
from gcs.core.profile import NUMERIC_FIELDS, VehicleProfile


@dataclass(frozen=True)
class Param:
    """One autopilot parameter: its real name and the SI value of one unit of it.

    ``si_per_unit`` is 0.01 for ArduPilot's centimetre parameters (``WPNAV_SPEED`` in cm/s), 1
    for parameters already in SI units. ``renamed`` is the same setting under the name a later
    firmware release gives it (ArduCopter 4.7 renamed ``WPNAV_SPEED`` in cm/s to ``WP_SPD`` in
    m/s); a vehicle has one of the two.
    """

    name: str
    si_per_unit: float = 1.0
    renamed: Param | None = None

    def to_si(self, raw: float) -> float:
        """The parameter's raw value in SI units."""
        return float(raw) * self.si_per_unit

    def from_si(self, si: float) -> float:
        """The raw value for an SI value."""
        return float(si) / self.si_per_unit

    def generations(self) -> tuple[Param, ...]:
        """This parameter and every later name of it, oldest first."""
        out: list[Param] = []
        p: Param | None = self
        while p is not None:
            out.append(p)
            p = p.renamed
        return tuple(out)

    def find(self, params: Mapping[str, float]) -> Param | None:
        """The generation of this parameter that ``params`` (read from a vehicle) holds."""
        return next((p for p in self.generations() if p.name in params), None)


@dataclass(frozen=True)
class ParamNames:
    """The parameters behind the limits gcs plans and flies with (SI meaning in each name).

    Every numeric field of :class:`~gcs.core.profile.VehicleProfile` has its parameter here,
    under the same name (:meth:`for_profile`); the rest are what ``gcs fly`` sets.
    """

    speed_h_m_s: Param
    cruise_h_m_s: Param
    accel_h_m_s2: Param
    accel_v_m_s2: Param
    jerk_m_s3: Param
    climb_m_s: Param
    descent_m_s: Param
    acceptance_radius_m: Param
    takeoff_speed_m_s: Param
    landing_speed_m_s: Param
    #: Seconds without setpoints after which the autopilot stops following them.
    setpoint_timeout_s: Param
    #: What the autopilot does then (PX4 only: COM_OBL_RC_ACT); None where it is fixed.
    setpoint_loss_action: Param | None = None

    def all(self) -> tuple[Param, ...]:
        """Every parameter named here."""
        return tuple(p for p in vars(self).values() if isinstance(p, Param))

    def for_profile(self) -> dict[str, Param]:
        """Profile field -> the parameter behind it, for every numeric profile field."""
        return {f: getattr(self, f) for f in NUMERIC_FIELDS}


ItemT = TypeVar("ItemT", bound=MissionItem)

#: SI unit of a profile field, by the end of its name.
_UNITS = {"": "m", "_s": "m/s", "_s2": "m/s²", "_s3": "m/s³"}


def f32(v: float) -> float:
    """``v`` as a float32 holds it (NaN stays NaN)."""
    return float(np.float32(v))


class Autopilot:
    """One autopilot family's conventions. Use :func:`gcs.autopilot.autopilot_for` to get one."""

    #: ``"px4"`` or ``"ardupilot"``.
    name: ClassVar[str] = "generic"
    #: HEARTBEAT ``autopilot`` field.
    heartbeat_autopilot: ClassVar[int] = MAV_AUTOPILOT.GENERIC
    #: The vehicle keeps home in mission item 0 (overwriting what was uploaded there).
    home_at_seq0: ClassVar[bool] = False
    #: param4 (yaw, degrees) of navigation items gcs writes: NaN keeps the heading on PX4.
    nav_yaw_deg: ClassVar[float] = math.nan
    #: Smallest altitude step the autopilot stores, metres (0: float32).
    z_resolution_m: ClassVar[float] = 0.0
    #: Smallest step of a waypoint's hold time (param1) the autopilot keeps, s (0: float32).
    hold_resolution_s: ClassVar[float] = 0.0
    #: The parameters behind speed, acceleration, acceptance radius and setpoint timeout.
    params: ClassVar[ParamNames]
    #: The mode that follows streamed position/velocity setpoints.
    setpoint_mode: ClassVar[Mode] = Mode.OFFBOARD
    #: The mode a goto / reposition flies in and holds in afterwards.
    goto_mode: ClassVar[Mode] = Mode.HOLD
    #: The mode the vehicle boots in.
    boot_mode: ClassVar[Mode] = Mode.HOLD
    #: COMMAND_ACK result of a command refused in the current state.
    refused: ClassVar[int] = MAV_RESULT.DENIED
    #: NAV_TAKEOFF param7 is AMSL (PX4) rather than metres above home (ArduPilot).
    takeoff_alt_is_amsl: ClassVar[bool] = True
    #: NAV_TAKEOFF is only taken armed, on the ground and in the setpoint (GUIDED) mode.
    takeoff_needs_guided: ClassVar[bool] = False
    #: After a commanded takeoff the vehicle switches to :attr:`Mode.HOLD`.
    holds_after_takeoff: ClassVar[bool] = True
    #: A mission waypoint the vehicle stops at counts as reached once it has come to rest
    #: inside the acceptance radius (ArduCopter: its S-curve has ended there), not as soon as
    #: it enters the radius (PX4: its hold time starts counting then).
    reaches_waypoint_at_rest: ClassVar[bool] = False
    #: Share of the horizontal acceleration limit the autopilot turns a pass-through waypoint
    #: with: its corner speed is sqrt(share * a * r * tan(opening / 2)) for acceptance radius r.
    corner_accel_fraction: ClassVar[float] = 1.0
    #: Setting the current mission item current again starts it afresh (a hold's time counts
    #: from then); PX4 ignores it.
    restarts_current_item: ClassVar[bool] = False
    #: Modes the vehicle refuses to arm in.
    unarmable_modes: ClassVar[frozenset[Mode]] = frozenset()
    #: Integer parameters travel bytewise in PARAM_VALUE's float (else as a C cast).
    params_bytewise: ClassVar[bool] = True
    #: HOME_POSITION is streamed (else sent only when home changes or is asked for).
    streams_home_position: ClassVar[bool] = True
    #: A bare port streams only HEARTBEAT until the client asks for streams.
    quiet_until_asked: ClassVar[bool] = False
    #: Firmware release the simulator imitates (major, minor, patch).
    firmware_version: ClassVar[tuple[int, int, int]] = (0, 0, 0)
    #: What the autopilot does when streamed setpoints stop, with the parameters gcs sets
    #: (:meth:`setpoint_loss_params`), for messages and docs.
    setpoint_loss: ClassVar[str] = "unknown"
    #: The autopilot holds a streamed position setpoint as sent until the next one (PX4
    #: offboard: its trajectory setpoint is used as is); False: it moves the target on along
    #: the setpoint's velocity and acceleration in between (ArduCopter GUIDED's pos-vel-accel
    #: target). A held setpoint is half a send period old on average, so gcs sends it that
    #: much ahead.
    holds_setpoint: ClassVar[bool] = True
    #: Vehicle seconds from the TAKEOFF command to in the air 1 m over the pad, armed a
    #: couple of seconds ahead, when no late departure of the flight measured it (a late
    #: departure takes off this much early: :func:`gcs.fly.departure.takeoff_lead_s`).
    takeoff_latency_s: ClassVar[float] = 3.0
    #: Vehicle seconds from the mission start command to moving along the first leg beyond
    #: what the mission model has (mode switch, trajectory start): in mission mode the fleet
    #: starts such missions this much before t = 0.
    mission_start_latency_s: ClassVar[float] = 0.0
    #: MAVSDK ``FlightMode`` name -> this autopilot's own name for it.
    mavsdk_mode_names: ClassVar[dict[str, str]] = {}
    #: Telemetry a client must ask for (MAVSDK telemetry topic -> Hz).
    stream_rates_hz: ClassVar[dict[str, float]] = {}
    #: Native mode names the vehicle arms in (None: any); a link switches to GUIDED (by
    #: MAV_CMD_DO_SET_MODE, :meth:`set_mode_params`) before arming from any other.
    armable_modes: ClassVar[frozenset[str] | None] = None
    #: Native mode names the vehicle, disarmed, stays in and never becomes armable in; a link
    #: switches to Hold before waiting for its health.
    unready_modes: ClassVar[frozenset[str]] = frozenset()
    #: Parameters naming the one ground-station system id whose MANUAL_CONTROL the vehicle
    #: accepts, newest name first (a vehicle has one of them); empty: it accepts any.
    gcs_sysid_params: ClassVar[tuple[str, ...]] = ()
    #: Item fields the autopilot does not keep, per MAV_CMD (not compared after read-back).
    _readback_ignored: ClassVar[dict[int, frozenset[str]]] = {}

    def __repr__(self) -> str:
        return f"<autopilot {self.name}>"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Autopilot) and other.name == self.name

    def __hash__(self) -> int:
        return hash(self.name)

    # --- missions ----------------------------------------------------------------------------
    @property
    def compare_from_seq(self) -> int:
        """First mission seq worth comparing after a read-back (ArduPilot rewrites seq 0)."""
        return 1 if self.home_at_seq0 else 0

    @property
    def first_mission_seq(self) -> int:
        """Seq of the first item the vehicle flies."""
        return 1 if self.home_at_seq0 else 0

    def readback_ignores(self, command: int) -> frozenset[str]:
        """Item fields this autopilot does not keep for ``command``."""
        return self._readback_ignored.get(int(command), frozenset())

    def quantise(self, item: ItemT) -> ItemT:
        """``item`` exactly as the autopilot will hand it back on a read-back."""
        return replace(item, param1=f32(item.param1), param2=f32(item.param2),
                       param3=f32(item.param3), param4=f32(item.param4), z=f32(item.z))

    def to_wire(self, item: ItemT) -> ItemT:
        """What to send so that the vehicle stores ``item`` as it is (``item`` already
        quantised): quantising is not idempotent where the vehicle truncates."""
        return item

    def quantise_mission(self, items: Iterable[MissionItem]) -> list[MissionItem]:
        """:meth:`quantise` of every item."""
        return [self.quantise(it) for it in items]

    def mission_finished(self, current: int, total: int, uploaded: int) -> bool:
        """Whether mission progress (MAVSDK ``current``/``total``) says the mission is done."""
        n = total if total > 0 else uploaded
        return n > 0 and current >= n

    def takeoff_climb_s(self, height_m: float, profile: VehicleProfile | None) -> float:
        """Seconds a climb of ``height_m`` (m) takes at the profile's takeoff speed (1.5 m/s
        without one): the climb off the pad as plans have it."""
        speed = profile.takeoff_speed_m_s if profile is not None else 1.5
        return max(height_m, 0.0) / speed

    def mission_climb_s(self, height_m: float, profile: VehicleProfile | None) -> float:
        """Vehicle seconds a mission started ``height_m`` (m) below its first waypoint (a late
        departure, 1 m up) takes until gcs can release its hold there
        (:meth:`takeoff_climb_s` unless the autopilot climbs otherwise)."""
        return self.takeoff_climb_s(height_m, profile)

    def setpoint_loss_params(self) -> dict[str, float | int]:
        """Parameters gcs sets before following setpoints, so that the vehicle stops safely when
        they stop (name -> raw value; int for integer parameters); none by default."""
        return {}

    def speed_note(self) -> str:
        """How a DO_CHANGE_SPEED acts, for messages."""
        return "DO_CHANGE_SPEED holds until the next speed item of the mission"

    # --- parameters --------------------------------------------------------------------------
    def profile_parameters(self, profile: VehicleProfile) -> dict[str, float]:
        """The parameter values (this autopilot's names and units) behind ``profile``'s
        numbers, for ``report.json``: what to set on a vehicle to fly it."""
        return {p.name: round(p.from_si(getattr(profile, f)), 6)
                for f, p in self.params.for_profile().items()}

    def profile_report(self, profile: VehicleProfile) -> dict:
        """``profile.to_dict()`` plus its ``parameters`` (:meth:`profile_parameters`)."""
        return {**profile.to_dict(), "parameters": self.profile_parameters(profile)}

    def profile_name_sets(self) -> list[list[str]]:
        """The parameter names to read from a vehicle to compare it with a profile, one list
        per firmware generation (the names gcs first knew, then each renaming): a vehicle has
        the names of one of them."""
        gens = [p.generations() for p in self.params.for_profile().values()]
        depth = max(len(g) for g in gens)
        return [list(dict.fromkeys(g[min(k, len(g) - 1)].name for g in gens))
                for k in range(depth)]

    def profile_differences(self, profile: VehicleProfile,
                            params: Mapping[str, float]) -> list[str]:
        """What a vehicle's real parameters change against the profile the plan assumed.

        Parameters
        ----------
        profile : VehicleProfile
            The profile the plan was made with.
        params : mapping of str to float
            Parameter values read from the vehicle, in the autopilot's own units (ArduPilot
            before 4.7: cm/s, cm/s², cm; PX4 and ArduPilot 4.7's renamed ones: SI). Whichever
            generation of each name is present is used; absent ones are not compared.

        Returns
        -------
        list of str
            One line per parameter that differs by more than 1 %, e.g.
            ``"WPNAV_SPEED = 500 (5 m/s) but the plan assumed 10 m/s (speed_h_m_s)"``; empty
            when all agree. A lower speed, acceleration or jerk than planned makes the vehicle
            late.
        """
        out = []
        for f, param in self.params.for_profile().items():
            p = param.find(params)
            if p is None:
                continue
            raw = float(params[p.name])
            got = p.to_si(raw)
            want = float(getattr(profile, f))
            if not math.isfinite(got) or abs(got - want) > 0.01 * abs(want):
                unit = _UNITS[f.rsplit("_m", 1)[-1]]
                out.append(f"{p.name} = {raw:g} ({got:g} {unit}) but the plan assumed "
                           f"{want:g} {unit} ({f})")
        return out

    # --- modes -------------------------------------------------------------------------------
    def custom_mode(self, mode: Mode) -> int:
        """HEARTBEAT ``custom_mode`` for ``mode``."""
        raise NotImplementedError

    def mode_from_custom(self, custom_mode: int) -> Mode | None:
        """The mode a HEARTBEAT ``custom_mode`` says; None if not one gcs knows."""
        raise NotImplementedError

    def set_mode_params(self, mode: Mode) -> tuple[float, float, float]:
        """MAV_CMD_DO_SET_MODE params 1..3 that switch to ``mode``."""
        raise NotImplementedError

    def decode_set_mode(self, base_mode: float, custom_main: float,
                        custom_sub: float) -> Mode | None:
        """The mode asked for by MAV_CMD_DO_SET_MODE (params 1..3); None if not one gcs flies."""
        raise NotImplementedError

    def mode_name(self, mode: Mode) -> str:
        """The name the autopilot's own ground station shows for ``mode``."""
        raise NotImplementedError

    def mavsdk_mode_name(self, mavsdk_mode: str) -> str:
        """This autopilot's name for a MAVSDK ``FlightMode`` name."""
        return self.mavsdk_mode_names.get(mavsdk_mode, mavsdk_mode)

    def base_mode(self, mode: Mode, armed: bool) -> int:
        """HEARTBEAT ``base_mode`` flags for ``mode``."""
        flags = MAV_MODE_FLAG.CUSTOM_MODE_ENABLED | MAV_MODE_FLAG.STABILIZE_ENABLED
        if armed:
            flags |= MAV_MODE_FLAG.SAFETY_ARMED
        if mode in MANUAL_MODES:
            flags |= MAV_MODE_FLAG.MANUAL_INPUT_ENABLED
        if mode not in (Mode.MANUAL, Mode.STABILIZED, Mode.ALTCTL):
            flags |= MAV_MODE_FLAG.GUIDED_ENABLED
        if mode in AUTO_MODES:
            flags |= MAV_MODE_FLAG.AUTO_ENABLED
        return int(flags)
