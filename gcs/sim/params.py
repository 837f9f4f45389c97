"""Parameters of the simulated autopilots: real PX4 / ArduPilot names, mapped to SI settings.

Each autopilot exposes a few of its real parameters (speed and acceleration limits, takeoff and
RTL altitude, acceptance radius, setpoint timeout, auto-disarm, battery failsafe) with the real
units (ArduPilot's are often cm and cm/s). :func:`settings_from_params` converts them once into
:class:`Settings` in SI units, which is what the autopilot logic reads; the parameters gcs
itself uses are named by :attr:`gcs.autopilot.Autopilot.params` (names and units in one place).
PARAM_SET on any of them takes effect at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gcs.autopilot import MAV_PARAM_TYPE, ArduPilot, Autopilot, Px4
from gcs.core.profile import BUILTIN

REAL32 = MAV_PARAM_TYPE.REAL32
INT32 = MAV_PARAM_TYPE.INT32

Params = dict[str, tuple[float, int]]


@dataclass
class Settings:
    """Behaviour settings in SI units (derived from the parameters)."""

    cruise_h_m_s: float
    speed_h_m_s: float
    speed_up_m_s: float
    speed_down_m_s: float
    accel_h_m_s2: float
    accel_v_m_s2: float
    jerk_m_s3: float
    takeoff_speed_m_s: float
    #: Tilt limit of the position controller, degrees (PX4 MPC_TILTMAX_AIR, ArduCopter
    #: ANGLE_MAX): bounds the acceleration while streamed setpoints are followed, where no
    #: trajectory generator limits it (PX4 OFFBOARD ignores MPC_ACC_HOR; ArduCopter GUIDED
    #: shapes only the correction towards a pos-vel-accel target with WPNAV_ACCEL, and its
    #: position controller limits the total acceleration by the lean angle); None: unused.
    tilt_max_deg: float | None
    land_speed_m_s: float
    manual_speed_h_m_s: float
    takeoff_alt_m: float
    rtl_alt_m: float
    acceptance_radius_m: float
    alt_acceptance_m: float
    disarm_after_land_s: float
    disarm_preflight_s: float
    low_battery_fraction: float
    low_battery_rtl: bool
    #: Setpoints older than this stop being followed (PX4 COM_OF_LOSS_T, ArduPilot
    #: GUID_TIMEOUT), simulated s.
    setpoint_timeout_s: float
    #: PX4 COM_OBL_RC_ACT (what to do then); ArduPilot always stops and holds (-1).
    setpoint_loss_action: int
    #: Horizontal velocity-loop P gain, (m/s²)/(m/s) = 1/s (PX4 MPC_XY_VEL_P_ACC, ArduCopter
    #: PSC_VELXY_P): how fast the controller removes a velocity error, e.g. from a gust.
    velocity_gain_1_s: float = 1.8
    #: ArduCopter ATC_INPUT_TC: the attitude controller's input time constant, s; its waypoint
    #: navigation ramps the jerk over twice that.
    input_tc_s: float = 0.15
    #: ArduCopter WPNAV_ACCEL_C: the acceleration allowed in a corner, m/s² (0: twice
    #: WPNAV_ACCEL).
    corner_accel_m_s2: float = 0.0


def _profile_defaults(firmware: Autopilot | type[Autopilot]) -> Params:
    """The parameters behind the built-in profile's limits, at the profile's values (the
    profile holds the autopilot's stock defaults; :attr:`Autopilot.params` names them)."""
    profile = BUILTIN[firmware.name]
    return {p.name: (p.from_si(getattr(profile, f)), REAL32)
            for f, p in firmware.params.for_profile().items()}


def _px4_defaults(system_id: int) -> Params:
    n = Px4.params
    return {
        **_profile_defaults(Px4),
        n.cruise_h_m_s.name: (5.0, REAL32),
        "MPC_TILTMAX_AIR": (45.0, REAL32),
        "MPC_VEL_MANUAL": (10.0, REAL32),
        "MIS_TAKEOFF_ALT": (2.5, REAL32),
        "RTL_RETURN_ALT": (30.0, REAL32),
        "NAV_MC_ALT_RAD": (0.8, REAL32),
        n.setpoint_timeout_s.name: (1.0, REAL32),
        "COM_OBL_RC_ACT": (0, INT32),
        "COM_DISARM_LAND": (2.0, REAL32),
        "COM_DISARM_PRFLT": (10.0, REAL32),
        "BAT_LOW_THR": (0.15, REAL32),
        "COM_LOW_BAT_ACT": (3, INT32),
        "MAV_SYS_ID": (system_id, INT32),
        "MAV_TYPE": (2, INT32),
        "SYS_AUTOSTART": (10040, INT32),
        "MPC_XY_VEL_P_ACC": (1.8, REAL32),
    }


def _ardupilot_defaults(system_id: int) -> Params:
    n = ArduPilot.params
    return {
        **_profile_defaults(ArduPilot),
        n.setpoint_timeout_s.name: (3.0, REAL32),
        "LOIT_SPEED": (1250.0, REAL32),
        "PILOT_SPEED_UP": (250.0, REAL32),
        "PILOT_TKOFF_ALT": (0.0, REAL32),
        "RTL_ALT": (1500.0, REAL32),
        "DISARM_DELAY": (10.0, REAL32),
        "BATT_LOW_VOLT": (14.4, REAL32),
        "BATT_FS_LOW_ACT": (2, INT32),
        "SYSID_THISMAV": (system_id, INT32),
        "SYSID_MYGCS": (255, INT32),  # the GCS whose manual input it takes (4.5 name)
        "FRAME_CLASS": (1, INT32),
        "ANGLE_MAX": (3000.0, REAL32),
        "PSC_VELXY_P": (2.0, REAL32),
        "ATC_INPUT_TC": (0.15, REAL32),
        "WPNAV_ACCEL_C": (0.0, REAL32),
    }


def _common(firmware: Autopilot, v: dict[str, float]) -> dict[str, float]:
    """The settings every autopilot names in :attr:`Autopilot.params`, in SI units."""
    n = firmware.params
    return {
        "cruise_h_m_s": n.cruise_h_m_s.to_si(v[n.cruise_h_m_s.name]),
        "speed_up_m_s": n.climb_m_s.to_si(v[n.climb_m_s.name]),
        "speed_down_m_s": n.descent_m_s.to_si(v[n.descent_m_s.name]),
        "accel_h_m_s2": n.accel_h_m_s2.to_si(v[n.accel_h_m_s2.name]),
        "jerk_m_s3": n.jerk_m_s3.to_si(v[n.jerk_m_s3.name]),
        "setpoint_timeout_s": n.setpoint_timeout_s.to_si(v[n.setpoint_timeout_s.name]),
    }


def _px4_settings(fw: Autopilot, v: dict[str, float]) -> Settings:
    n = fw.params
    return Settings(
        **_common(fw, v),
        speed_h_m_s=v[n.speed_h_m_s.name],
        accel_v_m_s2=v[n.accel_v_m_s2.name],
        takeoff_speed_m_s=v[n.takeoff_speed_m_s.name],
        tilt_max_deg=v["MPC_TILTMAX_AIR"],
        land_speed_m_s=v[n.landing_speed_m_s.name],
        manual_speed_h_m_s=v["MPC_VEL_MANUAL"],
        takeoff_alt_m=v["MIS_TAKEOFF_ALT"],
        rtl_alt_m=v["RTL_RETURN_ALT"],
        acceptance_radius_m=v[n.acceptance_radius_m.name],
        alt_acceptance_m=v["NAV_MC_ALT_RAD"],
        disarm_after_land_s=v["COM_DISARM_LAND"],
        disarm_preflight_s=v["COM_DISARM_PRFLT"],
        low_battery_fraction=v["BAT_LOW_THR"],
        low_battery_rtl=int(v["COM_LOW_BAT_ACT"]) in (2, 3),
        setpoint_loss_action=int(v["COM_OBL_RC_ACT"]),
        velocity_gain_1_s=v["MPC_XY_VEL_P_ACC"],
    )


def _ardupilot_settings(fw: Autopilot, v: dict[str, float]) -> Settings:
    n = fw.params
    # The low-voltage threshold becomes a remaining fraction through the same linear voltage
    # curve the model uses (4 cells, 3.5..4.2 V).
    low_fraction = (v["BATT_LOW_VOLT"] / 4.0 - 3.5) / 0.7
    disarm_s = v["DISARM_DELAY"] if v["DISARM_DELAY"] > 0 else float("inf")
    return Settings(
        **_common(fw, v),
        speed_h_m_s=max(n.speed_h_m_s.to_si(v[n.speed_h_m_s.name]), v["LOIT_SPEED"] / 100.0),
        accel_v_m_s2=n.accel_v_m_s2.to_si(v[n.accel_v_m_s2.name]),
        takeoff_speed_m_s=n.takeoff_speed_m_s.to_si(v[n.takeoff_speed_m_s.name]),
        tilt_max_deg=v["ANGLE_MAX"] / 100.0,
        land_speed_m_s=n.landing_speed_m_s.to_si(v[n.landing_speed_m_s.name]),
        manual_speed_h_m_s=v["LOIT_SPEED"] / 100.0,
        takeoff_alt_m=max(v["PILOT_TKOFF_ALT"] / 100.0, 1.0),
        rtl_alt_m=v["RTL_ALT"] / 100.0,
        acceptance_radius_m=max(n.acceptance_radius_m.to_si(v[n.acceptance_radius_m.name]),
                                0.05),
        alt_acceptance_m=0.8,
        disarm_after_land_s=disarm_s,
        disarm_preflight_s=disarm_s,
        low_battery_fraction=min(max(low_fraction, 0.0), 1.0),
        low_battery_rtl=int(v["BATT_FS_LOW_ACT"]) in (1, 2),
        setpoint_loss_action=-1,
        velocity_gain_1_s=v["PSC_VELXY_P"],
        input_tc_s=v["ATC_INPUT_TC"],
        corner_accel_m_s2=v["WPNAV_ACCEL_C"] / 100.0,
    )


_DEFAULTS: dict[type[Autopilot], Callable[[int], Params]] = {
    Px4: _px4_defaults, ArduPilot: _ardupilot_defaults,
}
_SETTINGS: dict[type[Autopilot], Callable[[Autopilot, dict[str, float]], Settings]] = {
    Px4: _px4_settings, ArduPilot: _ardupilot_settings,
}


def _of(table: dict[type[Autopilot], Any], firmware: Autopilot) -> Any:
    """The entry of ``table`` for ``firmware`` (the nearest class up its tree)."""
    for kind in type(firmware).__mro__:
        if kind in table:
            return table[kind]
    raise ValueError(f"the simulator has no parameters for {type(firmware).__name__}")


def default_params(firmware: Autopilot, system_id: int) -> Params:
    """Name -> (value, MAV_PARAM_TYPE) of the autopilot's parameters with their stock defaults."""
    return _of(_DEFAULTS, firmware)(system_id)


def settings_from_params(firmware: Autopilot, p: Params) -> Settings:
    """Convert the parameter values (real units) into SI :class:`Settings`."""
    return _of(_SETTINGS, firmware)(firmware, {k: float(val) for k, (val, _t) in p.items()})
