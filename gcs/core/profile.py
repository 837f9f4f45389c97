"""Vehicle profiles: what a vehicle can really fly, per autopilot, for planning and export.

A :class:`VehicleProfile` extends :class:`gcs.core.limits.Kinematics` (speeds and accelerations)
with the jerk limit, waypoint acceptance radius and takeoff/landing speeds an autopilot uses in a
mission. Two built-in profiles hold the autopilots' parameter defaults, in SI units:

=====================  ==========================  =========================================
field                  PX4 multicopter             ArduCopter (parameter units: cm, cm/s)
=====================  ==========================  =========================================
``speed_h_m_s``        MPC_XY_VEL_MAX   12 m/s     WPNAV_SPEED     1000 cm/s = 10 m/s
``climb_m_s``          MPC_Z_VEL_MAX_UP  3 m/s     WPNAV_SPEED_UP   250 cm/s = 2.5 m/s
``descent_m_s``        MPC_Z_VEL_MAX_DN  1.5 m/s   WPNAV_SPEED_DN   150 cm/s = 1.5 m/s
``accel_h_m_s2``       MPC_ACC_HOR       3 m/s²    WPNAV_ACCEL      250 cm/s² = 2.5 m/s²
``accel_v_m_s2``       MPC_ACC_DOWN_MAX  3 m/s²    WPNAV_ACCEL_Z    100 cm/s² = 1 m/s²
``jerk_m_s3``          MPC_JERK_AUTO     4 m/s³    WPNAV_JERK         1 m/s³ (metres!)
``acceptance_radius_m`` NAV_ACC_RAD      2 m       WPNAV_RADIUS     200 cm = 2 m
``takeoff_speed_m_s``  MPC_TKO_SPEED     1.5 m/s   WPNAV_SPEED_UP   250 cm/s = 2.5 m/s
``landing_speed_m_s``  MPC_LAND_SPEED    0.7 m/s   LAND_SPEED        50 cm/s = 0.5 m/s
=====================  ==========================  =========================================

(PX4's NAV_ACC_RAD defaults to 10 m in the parameter file; the multicopter defaults script sets 2 m.
PX4 flies missions at MPC_Z_V_AUTO_UP/DN vertically, whose defaults equal MPC_Z_VEL_MAX_UP/DN.)

A profile is chosen by name (``px4``, ``ardupilot``) or read from a TOML file::

    base = "px4"                 # optional: start from a built-in profile (default px4)
    speed_h_m_s = 8.0            # any field, SI units

    [vehicles.uav2]              # optional: per-vehicle overrides
    base = "ardupilot"
    acceptance_radius_m = 1.0

:func:`profile_differences` compares a profile with the parameters read from a real vehicle
(``gcs fly``) and names each one that differs. Pure: reading the TOML file is the only I/O.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields

from gcs.core.limits import Kinematics
from gcs.errors import InputError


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
    autopilot : str
        ``"px4"`` or ``"ardupilot"``: which parameter names :func:`profile_differences` uses.
    source : str
        Where the values came from (``"px4 defaults"``, a file name), for reports.
    """

    jerk_m_s3: float = 4.0
    acceptance_radius_m: float = 2.0
    takeoff_speed_m_s: float = 1.5
    landing_speed_m_s: float = 0.7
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
        if self.autopilot not in AUTOPILOTS:
            raise ValueError(f"VehicleProfile.autopilot must be one of {', '.join(AUTOPILOTS)}, "
                             f"got {self.autopilot!r}")

    def vertical_limit_m_s(self, up: bool) -> float:
        """Fastest vertical speed in flight (m/s): climb when ``up``, else descent."""
        return self.climb_m_s if up else self.descent_m_s

    def to_dict(self) -> dict:
        """Every field, for ``report.json``; parameter names and values in the autopilot's units."""
        out: dict = {f.name: getattr(self, f.name) for f in fields(self)}
        out["parameters"] = {
            name: round(getattr(self, f) / scale, 6)
            for f, (name, scale) in PARAMETERS[self.autopilot].items()
        }
        return out

    def replace(self, **changes) -> VehicleProfile:
        """A new profile with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


AUTOPILOTS = ("px4", "ardupilot")

#: The numeric fields, in declaration order (every one of them is in SI units).
NUMERIC_FIELDS = ("speed_h_m_s", "climb_m_s", "descent_m_s", "accel_h_m_s2", "accel_v_m_s2",
                  "jerk_m_s3", "acceptance_radius_m", "takeoff_speed_m_s", "landing_speed_m_s")

#: Per autopilot: profile field -> (parameter name, SI units per parameter unit).
#: ArduPilot keeps speeds in cm/s, accelerations in cm/s² and the radius in cm, but WPNAV_JERK
#: in m/s³.
PARAMETERS: Mapping[str, Mapping[str, tuple[str, float]]] = {
    "px4": {
        "speed_h_m_s": ("MPC_XY_VEL_MAX", 1.0),
        "climb_m_s": ("MPC_Z_VEL_MAX_UP", 1.0),
        "descent_m_s": ("MPC_Z_VEL_MAX_DN", 1.0),
        "accel_h_m_s2": ("MPC_ACC_HOR", 1.0),
        "accel_v_m_s2": ("MPC_ACC_DOWN_MAX", 1.0),
        "jerk_m_s3": ("MPC_JERK_AUTO", 1.0),
        "acceptance_radius_m": ("NAV_ACC_RAD", 1.0),
        "takeoff_speed_m_s": ("MPC_TKO_SPEED", 1.0),
        "landing_speed_m_s": ("MPC_LAND_SPEED", 1.0),
    },
    "ardupilot": {
        "speed_h_m_s": ("WPNAV_SPEED", 0.01),
        "climb_m_s": ("WPNAV_SPEED_UP", 0.01),
        "descent_m_s": ("WPNAV_SPEED_DN", 0.01),
        "accel_h_m_s2": ("WPNAV_ACCEL", 0.01),
        "accel_v_m_s2": ("WPNAV_ACCEL_Z", 0.01),
        "jerk_m_s3": ("WPNAV_JERK", 1.0),
        "acceptance_radius_m": ("WPNAV_RADIUS", 0.01),
        "takeoff_speed_m_s": ("WPNAV_SPEED_UP", 0.01),
        "landing_speed_m_s": ("LAND_SPEED", 0.01),
    },
}

PX4 = VehicleProfile()
ARDUPILOT = VehicleProfile(
    speed_h_m_s=10.0, climb_m_s=2.5, descent_m_s=1.5, accel_h_m_s2=2.5, accel_v_m_s2=1.0,
    jerk_m_s3=1.0, acceptance_radius_m=2.0, takeoff_speed_m_s=2.5, landing_speed_m_s=0.5,
    autopilot="ardupilot", source="ardupilot defaults",
)
BUILTIN: Mapping[str, VehicleProfile] = {"px4": PX4, "ardupilot": ARDUPILOT}


_UNITS = {"": "m", "_s": "m/s", "_s2": "m/s²", "_s3": "m/s³"}


def profile_differences(profile: VehicleProfile, params: Mapping[str, float]) -> list[str]:
    """What a vehicle's real parameters change against the profile the plan assumed.

    Parameters
    ----------
    profile : VehicleProfile
        The profile the plan was made with (its ``autopilot`` picks the parameter names).
    params : mapping of str to float
        Parameter values read from the vehicle, in the autopilot's own units (ArduPilot: cm/s,
        cm/s², cm; PX4: SI). Parameters that are not in it are not compared.

    Returns
    -------
    list of str
        One line per parameter that differs by more than 1 %, e.g.
        ``"WPNAV_SPEED = 500 (5 m/s) but the plan assumed 10 m/s (speed_h_m_s)"``; empty when
        all agree. A lower speed, acceleration or jerk than planned makes the vehicle late.
    """
    out = []
    for f, (name, scale) in PARAMETERS[profile.autopilot].items():
        if name not in params:
            continue
        got = float(params[name]) * scale
        want = float(getattr(profile, f))
        if not math.isfinite(got) or abs(got - want) > 0.01 * abs(want):
            unit_txt = _UNITS[f.rsplit("_m", 1)[-1]]
            out.append(f"{name} = {float(params[name]):g} ({got:g} {unit_txt}) but the plan "
                       f"assumed {want:g} {unit_txt} ({f})")
    return out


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
        if key not in NUMERIC_FIELDS:
            raise InputError(f"unknown key {key!r} (profile fields: {', '.join(NUMERIC_FIELDS)})",
                             path=path, where=f"key {where}{key}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value > 0
        ):
            raise InputError(f"{key} must be a number > 0 (SI units), got {value!r}",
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
