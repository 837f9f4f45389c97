"""Parameters of the simulated autopilots: real PX4 / ArduPilot names, mapped to SI settings.

Each flavour exposes a few of its real parameters (speed limits, takeoff and RTL altitude,
acceptance radius, auto-disarm, battery failsafe) with the real units (ArduPilot's are often cm
and cm/s). :func:`settings_from_params` converts them once into :class:`Settings` in SI units,
which is what the autopilot logic reads. PARAM_SET on any of them takes effect at once.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32


@dataclass
class Settings:
    """Behaviour settings in SI units (derived from the parameters)."""

    cruise_h_m_s: float
    speed_h_m_s: float
    speed_up_m_s: float
    speed_down_m_s: float
    accel_h_m_s2: float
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


def default_params(flavour_name: str, system_id: int) -> dict[str, tuple[float, int]]:
    """Name -> (value, MAV_PARAM_TYPE) of the flavour's parameters with their stock defaults."""
    if flavour_name == "px4":
        return {
            "MPC_XY_VEL_MAX": (12.0, REAL32),
            "MPC_XY_CRUISE": (5.0, REAL32),
            "MPC_Z_VEL_MAX_UP": (3.0, REAL32),
            "MPC_Z_VEL_MAX_DN": (1.5, REAL32),
            "MPC_ACC_HOR": (3.0, REAL32),
            "MPC_LAND_SPEED": (0.7, REAL32),
            "MPC_VEL_MANUAL": (10.0, REAL32),
            "MIS_TAKEOFF_ALT": (2.5, REAL32),
            "RTL_RETURN_ALT": (30.0, REAL32),
            "NAV_ACC_RAD": (2.0, REAL32),
            "NAV_MC_ALT_RAD": (0.8, REAL32),
            "COM_DISARM_LAND": (2.0, REAL32),
            "COM_DISARM_PRFLT": (10.0, REAL32),
            "BAT_LOW_THR": (0.15, REAL32),
            "COM_LOW_BAT_ACT": (3, INT32),
            "MAV_SYS_ID": (system_id, INT32),
            "MAV_TYPE": (2, INT32),
            "SYS_AUTOSTART": (10040, INT32),
        }
    return {
        "WPNAV_SPEED": (1000.0, REAL32),
        "WPNAV_SPEED_UP": (250.0, REAL32),
        "WPNAV_SPEED_DN": (150.0, REAL32),
        "WPNAV_ACCEL": (250.0, REAL32),
        "WPNAV_RADIUS": (200.0, REAL32),
        "LOIT_SPEED": (1250.0, REAL32),
        "LAND_SPEED": (50.0, REAL32),
        "PILOT_SPEED_UP": (250.0, REAL32),
        "PILOT_TKOFF_ALT": (0.0, REAL32),
        "RTL_ALT": (1500.0, REAL32),
        "DISARM_DELAY": (10.0, REAL32),
        "BATT_LOW_VOLT": (14.4, REAL32),
        "BATT_FS_LOW_ACT": (2, INT32),
        "SYSID_THISMAV": (system_id, INT32),
        "FRAME_CLASS": (1, INT32),
    }


def settings_from_params(flavour_name: str, p: dict[str, tuple[float, int]]) -> Settings:
    """Convert the parameter values (real units) into SI :class:`Settings`."""
    v = {k: float(val) for k, (val, _t) in p.items()}
    if flavour_name == "px4":
        return Settings(
            cruise_h_m_s=v["MPC_XY_CRUISE"],
            speed_h_m_s=v["MPC_XY_VEL_MAX"],
            speed_up_m_s=v["MPC_Z_VEL_MAX_UP"],
            speed_down_m_s=v["MPC_Z_VEL_MAX_DN"],
            accel_h_m_s2=v["MPC_ACC_HOR"],
            land_speed_m_s=v["MPC_LAND_SPEED"],
            manual_speed_h_m_s=v["MPC_VEL_MANUAL"],
            takeoff_alt_m=v["MIS_TAKEOFF_ALT"],
            rtl_alt_m=v["RTL_RETURN_ALT"],
            acceptance_radius_m=v["NAV_ACC_RAD"],
            alt_acceptance_m=v["NAV_MC_ALT_RAD"],
            disarm_after_land_s=v["COM_DISARM_LAND"],
            disarm_preflight_s=v["COM_DISARM_PRFLT"],
            low_battery_fraction=v["BAT_LOW_THR"],
            low_battery_rtl=int(v["COM_LOW_BAT_ACT"]) in (2, 3),
        )
    # ArduPilot: the low-voltage threshold becomes a remaining fraction through the same
    # linear voltage curve the model uses (4 cells, 3.5..4.2 V).
    low_fraction = (v["BATT_LOW_VOLT"] / 4.0 - 3.5) / 0.7
    return Settings(
        cruise_h_m_s=v["WPNAV_SPEED"] / 100.0,
        speed_h_m_s=max(v["WPNAV_SPEED"], v["LOIT_SPEED"]) / 100.0,
        speed_up_m_s=v["WPNAV_SPEED_UP"] / 100.0,
        speed_down_m_s=v["WPNAV_SPEED_DN"] / 100.0,
        accel_h_m_s2=v["WPNAV_ACCEL"] / 100.0,
        land_speed_m_s=v["LAND_SPEED"] / 100.0,
        manual_speed_h_m_s=v["LOIT_SPEED"] / 100.0,
        takeoff_alt_m=max(v["PILOT_TKOFF_ALT"] / 100.0, 1.0),
        rtl_alt_m=v["RTL_ALT"] / 100.0,
        acceptance_radius_m=max(v["WPNAV_RADIUS"] / 100.0, 0.05),
        alt_acceptance_m=0.8,
        disarm_after_land_s=v["DISARM_DELAY"] if v["DISARM_DELAY"] > 0 else float("inf"),
        disarm_preflight_s=v["DISARM_DELAY"] if v["DISARM_DELAY"] > 0 else float("inf"),
        low_battery_fraction=min(max(low_fraction, 0.0), 1.0),
        low_battery_rtl=int(v["BATT_FS_LOW_ACT"]) in (1, 2),
    )
