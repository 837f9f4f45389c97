"""Vehicle profiles: built-in defaults, TOML files with per-vehicle sections, differences."""

import json

import pytest

from gcs.core.limits import Kinematics
from gcs.core.profile import (
    ARDUPILOT,
    PX4,
    VehicleProfile,
    load_profiles,
    profile_differences,
)
from gcs.errors import InputError


def test_builtins_are_kinematics_with_the_autopilot_defaults_in_si():
    assert isinstance(PX4, Kinematics)
    assert (PX4.speed_h_m_s, PX4.accel_h_m_s2, PX4.jerk_m_s3) == (12.0, 3.0, 4.0)
    assert (PX4.climb_m_s, PX4.descent_m_s, PX4.acceptance_radius_m) == (3.0, 1.5, 2.0)
    # ArduPilot's parameters are cm/s and cm: WPNAV_SPEED 1000 -> 10 m/s, WPNAV_RADIUS 200 -> 2 m
    assert (ARDUPILOT.speed_h_m_s, ARDUPILOT.acceptance_radius_m) == (10.0, 2.0)
    assert ARDUPILOT.to_dict()["parameters"]["WPNAV_SPEED"] == pytest.approx(1000)
    assert ARDUPILOT.to_dict()["parameters"]["WPNAV_JERK"] == pytest.approx(1.0)  # m/s³
    json.dumps(load_profiles("ardupilot").to_dict())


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
    got = profile_differences(ARDUPILOT, {"WPNAV_SPEED": 500, "WPNAV_ACCEL": 250,
                                          "WPNAV_RADIUS": 100, "OTHER": 1})
    assert got == [
        "WPNAV_SPEED = 500 (5 m/s) but the plan assumed 10 m/s (speed_h_m_s)",
        "WPNAV_RADIUS = 100 (1 m) but the plan assumed 2 m (acceptance_radius_m)",
    ]
    assert profile_differences(PX4, {"MPC_XY_VEL_MAX": 12.0, "MPC_JERK_AUTO": 4.0}) == []
    (line,) = profile_differences(PX4, {"MPC_JERK_AUTO": 8.0})
    assert line.startswith("MPC_JERK_AUTO = 8 (8 m/s³)")
