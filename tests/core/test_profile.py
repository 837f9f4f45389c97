"""Vehicle profiles: built-in defaults, TOML files with per-vehicle sections, differences."""

import json

import pytest

from gcs.autopilot import ARDUPILOT as ARDUPILOT_FW
from gcs.autopilot import PX4 as PX4_FW
from gcs.core.limits import Kinematics
from gcs.core.profile import (
    ACCEL_FIELDS,
    ARDUPILOT,
    NUMERIC_FIELDS,
    PX4,
    SPEED_FIELDS,
    VehicleProfile,
    load_profiles,
)
from gcs.errors import InputError


def test_builtins_are_kinematics_with_the_autopilot_defaults_in_si():
    assert isinstance(PX4, Kinematics)
    assert (PX4.speed_h_m_s, PX4.accel_h_m_s2, PX4.jerk_m_s3) == (12.0, 3.0, 4.0)
    assert (PX4.climb_m_s, PX4.descent_m_s, PX4.acceptance_radius_m) == (3.0, 1.5, 2.0)
    # ArduPilot's parameters are cm/s and cm: WPNAV_SPEED 1000 -> 10 m/s, WPNAV_RADIUS 200 -> 2 m
    assert (ARDUPILOT.speed_h_m_s, ARDUPILOT.acceptance_radius_m) == (10.0, 2.0)
    report = ARDUPILOT_FW.profile_report(ARDUPILOT)
    assert report["parameters"]["WPNAV_SPEED"] == pytest.approx(1000)
    assert report["parameters"]["WPNAV_JERK"] == pytest.approx(1.0)  # m/s³
    json.dumps(load_profiles("ardupilot").to_dict())
    assert VehicleProfile.from_dict(json.loads(json.dumps(report))) == ARDUPILOT


def test_headroom_scales_the_limits_planning_uses_and_nothing_else():
    assert (PX4.headroom, PX4.headroom_accel) == (0.8, 1.0)
    prof = PX4.replace(headroom_accel=0.7)
    plan = prof.planning()
    assert (plan.headroom, plan.headroom_accel) == (1.0, 1.0) and plan.planning() is plan
    for f in NUMERIC_FIELDS:
        k = 0.8 if f in SPEED_FIELDS else 0.7 if f in ACCEL_FIELDS else 1.0
        assert getattr(plan, f) == pytest.approx(k * getattr(PX4, f)), f
    assert PX4.planning().speed_h_m_s == pytest.approx(9.6)  # under the ~10 m/s PX4 SIH reached
    assert PX4.planning().accel_h_m_s2 == PX4.accel_h_m_s2
    assert PX4.to_dict()["planned_at"]["climb_m_s"] == pytest.approx(2.4)
    assert PX4.replace(headroom=1.0).planning() == PX4.replace(headroom=1.0)
    for bad in (0.0, 1.2, float("nan"), True):
        with pytest.raises(ValueError, match="headroom"):
            PX4.replace(headroom=bad)
        with pytest.raises(ValueError, match="headroom_accel"):
            PX4.replace(headroom_accel=bad)


def test_headroom_is_set_in_the_profile_file(tmp_path):
    f = tmp_path / "fleet.toml"
    f.write_text('headroom = 0.9\nheadroom_accel = 0.5\n'
                 '[vehicles.b]\nbase = "ardupilot"\nheadroom = 1.0\n')
    a, b = load_profiles(f).for_vehicles(["a", "b"])
    assert a.headroom == 0.9 and a.planning().speed_h_m_s == pytest.approx(10.8)
    assert a.planning().accel_h_m_s2 == pytest.approx(1.5)
    assert b.headroom == 1.0 and b.planning().speed_h_m_s == 10.0
    f.write_text("headroom = 1.5\n")
    with pytest.raises(InputError, match=r"key headroom: headroom must be a fraction in \(0, 1\]"):
        load_profiles(f)


def test_profile_validates_its_fields():
    with pytest.raises(ValueError, match="jerk_m_s3"):
        VehicleProfile(jerk_m_s3=0.0)
    with pytest.raises(ValueError, match="speed_h_m_s"):
        VehicleProfile(speed_h_m_s=float("nan"))
    with pytest.raises(ValueError, match="autopilot"):
        VehicleProfile(autopilot="inav")


def test_toml_file_with_base_and_per_vehicle_sections(tmp_path):
    f = tmp_path / "fleet.toml"
    f.write_text('base = "ardupilot"\nspeed_h_m_s = 8\n\n'
                 '[vehicles.uav2]\nbase = "px4"\nacceptance_radius_m = 1.0\n'
                 '[vehicles.uav3]\nclimb_m_s = 1.0\n')
    ps = load_profiles(f)
    a, b, c = ps.for_vehicles(["uav1", "uav2", "uav3"])
    assert a.autopilot == "ardupilot" and a.speed_h_m_s == 8.0 and a.jerk_m_s3 == 1.0
    assert b.autopilot == "px4" and b.acceptance_radius_m == 1.0 and b.speed_h_m_s == 12.0
    assert c.autopilot == "ardupilot" and c.speed_h_m_s == 8.0 and c.climb_m_s == 1.0
    assert a.source == str(f)
    with pytest.raises(InputError, match="uav3"):
        ps.for_vehicles(["uav1", "uav2"])


@pytest.mark.parametrize(("text", "match"), [
    ("speed_h_m_s = -1\n", r"fleet.toml: key speed_h_m_s: speed_h_m_s must be a number > 0"),
    ("speed = 3\n", r"key speed: unknown key 'speed'"),
    ('base = "inav"\n', r"key base: base = 'inav'"),
    ("[vehicles.a]\njerk_m_s3 = 'x'\n", r"key vehicles.a.jerk_m_s3"),
    ("speed_h_m_s = \n", r"fleet.toml: not valid TOML"),
    ("vehicles = 3\n", r"key vehicles: vehicles must be a table"),
])
def test_bad_files_give_one_line_naming_file_and_key(tmp_path, text, match):
    f = tmp_path / "fleet.toml"
    f.write_text(text)
    with pytest.raises(InputError, match=match) as e:
        load_profiles(f)
    assert "\n" not in str(e.value)


def test_unknown_name_or_missing_file():
    with pytest.raises(InputError, match="px4 or ardupilot or a TOML file"):
        load_profiles("betaflight")
    assert load_profiles(None).default is PX4


def test_profile_differences_names_each_parameter_in_its_units():
    got = ARDUPILOT_FW.profile_differences(ARDUPILOT, {"WPNAV_SPEED": 500, "WPNAV_ACCEL": 250,
                                                       "WPNAV_RADIUS": 100, "OTHER": 1})
    assert got == [
        "WPNAV_SPEED = 500 (5 m/s) but the plan assumed 10 m/s (speed_h_m_s)",
        "WPNAV_RADIUS = 100 (1 m) but the plan assumed 2 m (acceptance_radius_m)",
    ]
    assert PX4_FW.profile_differences(PX4, {"MPC_XY_VEL_MAX": 12.0, "MPC_JERK_AUTO": 4.0}) == []
    (line,) = PX4_FW.profile_differences(PX4, {"MPC_JERK_AUTO": 8.0})
    assert line.startswith("MPC_JERK_AUTO = 8 (8 m/s³)")


def test_profile_differences_read_arducopter_4_7_names_in_si_units():
    # ArduCopter 4.7 renamed WPNAV_SPEED (cm/s) -> WP_SPD (m/s), WPNAV_RADIUS (cm) ->
    # WP_RADIUS_M (m), LAND_SPEED (cm/s) -> LAND_SPD_MS (m/s)
    got = ARDUPILOT_FW.profile_differences(ARDUPILOT, {"WP_SPD": 10.0, "WP_RADIUS_M": 1.0,
                                                       "LAND_SPD_MS": 0.5, "WP_JERK": 1.0})
    assert got == ["WP_RADIUS_M = 1 (1 m) but the plan assumed 2 m (acceptance_radius_m)"]
    old, new = ARDUPILOT_FW.profile_name_sets()
    assert "WPNAV_SPEED" in old and "WP_SPD" not in old
    assert {"WP_SPD", "WP_ACC", "WP_ACC_Z", "WP_SPD_UP", "WP_SPD_DN", "WP_RADIUS_M",
            "WP_JERK", "LAND_SPD_MS"} == set(new)
    assert PX4_FW.profile_name_sets() == [[p.name for p in
                                           PX4_FW.params.for_profile().values()]]
