"""Vehicle profiles: what a vehicle can really fly, per autopilot, for planning and export.

A :class:`VehicleProfile` extends :class:`gcs.core.limits.Kinematics` (speeds and accelerations)
with the jerk limit, waypoint acceptance radius and takeoff/landing speeds an autopilot uses in a
mission, and the planning headroom. Values only, in SI units: which real parameter (and unit)
stands behind each field is autopilot knowledge, kept in one table,
:attr:`gcs.autopilot.Autopilot.params` (``Px4.params``, ``ArduPilot.params``), which also turns a
profile into parameter values for reports and compares it with a vehicle's real parameters
(``gcs fly``). The two built-in profiles hold the autopilots' parameter defaults:

=======================  ==============  ==================
field                    ``px4``         ``ardupilot``
=======================  ==============  ==================
``speed_h_m_s``          12 m/s          10 m/s
``climb_m_s``            3 m/s           2.5 m/s
``descent_m_s``          1.5 m/s         1.5 m/s
``accel_h_m_s2``         3 m/s²          2.5 m/s²
``accel_v_m_s2``         3 m/s²          1 m/s²
``jerk_m_s3``            4 m/s³          1 m/s³
``acceptance_radius_m``  2 m             2 m
``takeoff_speed_m_s``    1.5 m/s         2.5 m/s
``landing_speed_m_s``    0.7 m/s         0.5 m/s
``headroom``             0.8             0.8
``headroom_accel``       1.0             1.0
=======================  ==============  ==================

**Headroom**: the planner (retiming) plans legs at ``headroom`` times the speed limits
(horizontal, climb, descent) and ``headroom_accel`` times the acceleration limits, never at
the limit itself, so the autopilot's controller has authority left to catch up with the plan's
clock (PX4 SIH in offboard reaches ~10 of the 12 m/s MPC_XY_VEL_MAX; a plan at 12 m/s ran ~1 s
behind). Accelerations are planned at the full limit by default: a mission-mode vehicle
accelerates at its own limit whatever the plan assumed, and arrived early when planned at 0.8
(docs/planning.md has the numbers). :meth:`VehicleProfile.planning` gives the profile planning
uses; the limits themselves stay what the autopilot flies with (simulator, ``gcs fly``'s
comparison).

A profile is chosen by name (``px4``, ``ardupilot``) or read from a TOML file::

    base = "px4"                 # optional: start from a built-in profile (default px4)
    speed_h_m_s = 8.0            # any field, SI units
    headroom = 0.9               # plan at 90 % of the speed limits (0 < headroom <= 1)
    headroom_accel = 0.9         # and of the accelerations (default 1)

    [vehicles.uav2]              # optional: per-vehicle overrides
    base = "ardupilot"
    acceptance_radius_m = 1.0

Pure: reading the TOML file is the only I/O.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields

from gcs.core.limits import Kinematics
from gcs.errors import InputError


class MissionMotion(enum.Enum):
    """How an autopilot flies the legs of a mission (:mod:`gcs.core.motion` models each)."""

    #: PX4: one jerk-limited trajectory through the waypoints, looking one waypoint ahead and
    #: passing each no faster than it can stop on the leg after it.
    LOOKAHEAD = "lookahead"
    #: ArduCopter (AC_WPNav): every leg its own rest-to-rest S-curve, blended at pass-through
    #: waypoints.
    SCURVE_LEGS = "scurve_legs"


@dataclass(frozen=True)
class VehicleProfile(Kinematics):
    """Kinematic limits a vehicle flies a mission with, SI units.

    Inherits ``speed_h_m_s``, ``climb_m_s``, ``descent_m_s``, ``accel_h_m_s2`` and
    ``accel_v_m_s2`` from :class:`~gcs.core.limits.Kinematics`.

    Attributes
    ----------
    jerk_m_s3 : float
        Jerk limit of the trajectory generator, m/s³.
    acceptance_radius_m : float
        Waypoint acceptance radius, metres: a pass-through waypoint is turned inside it.
    takeoff_speed_m_s, landing_speed_m_s : float
        Vertical speed of the takeoff climb and of the final descent to the ground, m/s.
    headroom : float
        Fraction (0 < headroom <= 1) of the speed, climb and descent limits that planning uses
        (:meth:`planning`): the rest is the controller's authority to catch up.
    headroom_accel : float
        The same for the horizontal and vertical acceleration limits.
    autopilot : str
        ``"px4"`` or ``"ardupilot"``: whose parameters the values stand for
        (:attr:`gcs.autopilot.Autopilot.params` names them).
    source : str
        Where the values came from (``"px4 defaults"``, a file name), for reports.
    """

    jerk_m_s3: float = 4.0
    acceptance_radius_m: float = 2.0
    takeoff_speed_m_s: float = 1.5
    landing_speed_m_s: float = 0.7
    headroom: float = 0.8
    headroom_accel: float = 1.0
    autopilot: str = "px4"
    source: str = "px4 defaults"

    def __post_init__(self) -> None:
        Kinematics.__post_init__(self)
        for f in NUMERIC_FIELDS:
            value = getattr(self, f)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                math.isfinite(value) and value > 0
            ):
                raise ValueError(f"VehicleProfile.{f} must be a finite number > 0, got {value!r}")
        for f in ("headroom", "headroom_accel"):
            value = getattr(self, f)
            if isinstance(value, bool) or not 0.0 < value <= 1.0:
                raise ValueError(f"VehicleProfile.{f} must be in (0, 1], got {value!r}")
        if self.autopilot not in AUTOPILOTS:
            raise ValueError(f"VehicleProfile.autopilot must be one of {', '.join(AUTOPILOTS)}, "
                             f"got {self.autopilot!r}")

    @property
    def mission_motion(self) -> MissionMotion:
        """How this profile's autopilot flies a mission's legs."""
        return MISSION_MOTION[self.autopilot]

    def vertical_limit_m_s(self, up: bool) -> float:
        """Fastest vertical speed in flight (m/s): climb when ``up``, else descent."""
        return self.climb_m_s if up else self.descent_m_s

    def planning(self) -> VehicleProfile:
        """The limits planning uses: speeds at :attr:`headroom`, accelerations at
        :attr:`headroom_accel` of this profile's (jerk, acceptance radius and takeoff/landing
        speeds unchanged: the autopilot flies those itself). Its own headroom is 1, so
        planning it again gives itself."""
        h, ha = self.headroom, self.headroom_accel
        if h == 1.0 and ha == 1.0:
            return self
        scaled = {f: getattr(self, f) * h for f in SPEED_FIELDS}
        scaled.update({f: getattr(self, f) * ha for f in ACCEL_FIELDS})
        what = f"{h:g}" if h == ha else f"{h:g} of its speeds, {ha:g} of its accelerations"
        return dataclasses.replace(self, **scaled, headroom=1.0, headroom_accel=1.0,
                                   source=f"{self.source}, planned at {what}")

    def to_dict(self) -> dict:
        """Every field and the limits planning uses (``planned_at``), for ``report.json``."""
        out: dict = {f.name: getattr(self, f.name) for f in fields(self)}
        plan = self.planning()
        out["planned_at"] = {f: round(getattr(plan, f), 6) for f in HEADROOM_FIELDS}
        return out

    @classmethod
    def from_dict(cls, d: Mapping) -> VehicleProfile:
        """The profile :meth:`to_dict` wrote (``report.json``); other keys are ignored."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})

    def replace(self, **changes) -> VehicleProfile:
        """A new profile with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


AUTOPILOTS = ("px4", "ardupilot")
#: How each autopilot flies a mission's legs.
MISSION_MOTION: Mapping[str, MissionMotion] = {"px4": MissionMotion.LOOKAHEAD,
                                               "ardupilot": MissionMotion.SCURVE_LEGS}

#: The numeric fields that are limits, in declaration order (every one of them in SI units);
#: each has its parameter in :attr:`gcs.autopilot.Autopilot.params`.
NUMERIC_FIELDS = ("speed_h_m_s", "climb_m_s", "descent_m_s", "accel_h_m_s2", "accel_v_m_s2",
                  "jerk_m_s3", "acceptance_radius_m", "takeoff_speed_m_s", "landing_speed_m_s")
#: The limits planning uses only :attr:`VehicleProfile.headroom` of ...
SPEED_FIELDS = ("speed_h_m_s", "climb_m_s", "descent_m_s")
#: ... and :attr:`VehicleProfile.headroom_accel` of.
ACCEL_FIELDS = ("accel_h_m_s2", "accel_v_m_s2")
HEADROOM_FIELDS = (*SPEED_FIELDS, *ACCEL_FIELDS)
#: Keys a profile file may set.
FILE_KEYS = (*NUMERIC_FIELDS, "headroom", "headroom_accel")

PX4 = VehicleProfile()
ARDUPILOT = VehicleProfile(
    speed_h_m_s=10.0, climb_m_s=2.5, descent_m_s=1.5, accel_h_m_s2=2.5, accel_v_m_s2=1.0,
    jerk_m_s3=1.0, acceptance_radius_m=2.0, takeoff_speed_m_s=2.5, landing_speed_m_s=0.5,
    headroom=0.8, headroom_accel=1.0, autopilot="ardupilot", source="ardupilot defaults",
)
BUILTIN: Mapping[str, VehicleProfile] = {"px4": PX4, "ardupilot": ARDUPILOT}


@dataclass(frozen=True)
class ProfileSet:
    """The profile of every vehicle of a plan: a default and per-vehicle overrides.

    Attributes
    ----------
    default : VehicleProfile
    vehicles : mapping of str to VehicleProfile
        Vehicles (by name) with a profile of their own.
    spec : str
        What it was made from: a built-in name or the TOML file's path.
    """

    default: VehicleProfile = PX4
    vehicles: Mapping[str, VehicleProfile] = field(default_factory=dict)
    spec: str = "px4"

    def for_vehicle(self, name: str) -> VehicleProfile:
        return self.vehicles.get(name, self.default)

    def for_vehicles(self, names: Sequence[str]) -> list[VehicleProfile]:
        """One profile per name, in order; a file naming an unknown vehicle is an error."""
        unknown = sorted(set(self.vehicles) - set(names))
        if unknown:
            raise InputError(f"profile names vehicle {unknown[0]!r}, which is not in the plan "
                             f"(vehicles: {', '.join(names)})", path=self.spec)
        return [self.for_vehicle(n) for n in names]

    def to_dict(self) -> dict:
        return {"spec": self.spec, "default": self.default.to_dict(),
                "vehicles": {n: p.to_dict() for n, p in self.vehicles.items()}}


def _profile_from_table(table: Mapping, path: str, where: str,
                        inherited: VehicleProfile | None) -> VehicleProfile:
    base_name = table.get("base")
    if base_name is not None:
        if base_name not in BUILTIN:
            raise InputError(f"base = {base_name!r}: must be one of {', '.join(BUILTIN)}",
                             path=path, where=f"key {where}base")
        base = BUILTIN[base_name]
    else:
        base = inherited if inherited is not None else PX4
    changes: dict = {"source": path}
    for key, value in table.items():
        if key in ("base", "vehicles"):
            continue
        if key not in FILE_KEYS:
            raise InputError(f"unknown key {key!r} (profile fields: {', '.join(FILE_KEYS)})",
                             path=path, where=f"key {where}{key}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value > 0 and (not key.startswith("headroom") or value <= 1)
        ):
            what = ("a fraction in (0, 1]" if key.startswith("headroom")
                    else "a number > 0 (SI units)")
            raise InputError(f"{key} must be {what}, got {value!r}",
                             path=path, where=f"key {where}{key}")
        changes[key] = float(value)
    return base.replace(**changes)


def load_profiles(spec: str | os.PathLike | None) -> ProfileSet:
    """The profiles named by ``--vehicle-profile``: ``px4``, ``ardupilot`` or a TOML file.

    Raises
    ------
    InputError
        Unknown name, unreadable or malformed file, unknown key, bad value: one line naming the
        file and the key.
    """
    if spec is None:
        return ProfileSet()
    text = os.fspath(spec)
    if text in BUILTIN:
        return ProfileSet(BUILTIN[text], {}, text)
    if not os.path.isfile(text):
        raise InputError(f"vehicle profile must be {' or '.join(BUILTIN)} or a TOML file; "
                         "no such file", path=text)
    try:
        with open(text, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"not valid TOML: {e}", path=text) from None
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror}", path=text) from None
    default = _profile_from_table(data, text, "", None)
    per = data.get("vehicles", {})
    if not isinstance(per, dict):
        raise InputError("vehicles must be a table of [vehicles.NAME] sections", path=text,
                         where="key vehicles")
    vehicles = {}
    for name, table in per.items():
        if not isinstance(table, dict):
            raise InputError(f"vehicles.{name} must be a [vehicles.{name}] section", path=text,
                             where=f"key vehicles.{name}")
        vehicles[name] = _profile_from_table(table, text, f"vehicles.{name}.", default)
    return ProfileSet(default, vehicles, text)
