"""Autopilot knowledge: enums from the dialect, mode encodings, stored precision, parameters."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as dialect

from gcs.autopilot import (
    ARDUPILOT,
    MAV_CMD,
    MAV_FRAME,
    PX4,
    ArduPilot,
    MissionItem,
    Mode,
    Px4,
    autopilot_for,
)

ROOT = Path(__file__).resolve().parents[2]


def wp(z: float, *, p1=0.0, p2=1.0, p4=0.0, command=MAV_CMD.NAV_WAYPOINT,
       frame=MAV_FRAME.GLOBAL_RELATIVE_ALT) -> MissionItem:
    return MissionItem(3, int(frame), int(command), 0, 1, p1, p2, 0.0, p4, 473977420, 85455940, z)


def test_enums_are_the_dialects_numbers():
    assert MAV_CMD.NAV_WAYPOINT == dialect.MAV_CMD_NAV_WAYPOINT
    assert MAV_CMD.DO_CHANGE_SPEED == dialect.MAV_CMD_DO_CHANGE_SPEED
    assert MAV_FRAME.GLOBAL_RELATIVE_ALT_INT == dialect.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert MAV_CMD(dialect.MAV_CMD_NAV_LAND) is MAV_CMD.NAV_LAND


def test_lookup_by_name_and_bad_name():
    assert autopilot_for("PX4") is PX4 and autopilot_for("ArduPilot") is ARDUPILOT
    assert autopilot_for(PX4) is PX4
    with pytest.raises(ValueError, match="ardupilot, px4"):
        autopilot_for("betaflight")


def test_ardupilot_keeps_truncated_centimetres():
    # The read-back seen on ArduCopter SITL: "z 3.0899999 != sent 3.0989999".
    got = ARDUPILOT.quantise(wp(3.099))
    assert got.z == float(np.float32(3.09))
    assert f"{got.z:.7f}" == "3.0899999"
    assert ARDUPILOT.quantise(wp(-1.234)).z == float(np.float32(-1.23))  # towards zero
    assert ARDUPILOT.quantise(wp(10.0)).z == float(np.float32(10.0))


def test_ardupilot_waypoint_keeps_whole_second_delay_only():
    got = ARDUPILOT.quantise(wp(5.0, p1=2.7, p2=1.5, p4=90.0))
    assert (got.param1, got.param2, got.param3, got.param4) == (2.0, 0.0, 0.0, 0.0)
    assert (got.x, got.y, got.frame) == (473977420, 85455940, MAV_FRAME.GLOBAL_RELATIVE_ALT)
    # an *_INT relative frame comes back as the plain relative frame
    assert ARDUPILOT.quantise(wp(5.0, frame=MAV_FRAME.GLOBAL_RELATIVE_ALT_INT)).frame == 3


def test_ardupilot_items_without_location_and_land():
    speed = MissionItem(4, MAV_FRAME.MISSION, MAV_CMD.DO_CHANGE_SPEED, 0, 1, 1.0, 4.3, -1.0, 0.0,
                        0, 0, 0.0)
    got = ARDUPILOT.quantise(speed)
    assert got.frame == MAV_FRAME.GLOBAL and (got.x, got.y, got.z) == (0, 0, 0.0)
    assert (got.param1, got.param2, got.param3) == (1.0, float(np.float32(4.3)), -1.0)
    land = ARDUPILOT.quantise(wp(0.0, p2=0.0, command=MAV_CMD.NAV_LAND))
    assert land.param4 == 1.0  # ArduPilot reports its yaw-direction flag as +-1
    rtl = ARDUPILOT.quantise(wp(7.0, command=MAV_CMD.NAV_RETURN_TO_LAUNCH))
    assert (rtl.frame, rtl.x, rtl.z, rtl.param2) == (MAV_FRAME.GLOBAL, 0, 0.0, 0.0)


def test_stored_items_sent_again_are_kept_as_they_are():
    # Sending a read-back item again must not lose another centimetre: to_wire says what to
    # send for it (ArduPilot truncates float32(k / 100) * 100 to k - 1 for some k).
    zs = np.round(np.arange(0.0, 120.0, 0.01), 2)
    for ap in (PX4, ARDUPILOT):
        for z in zs:
            stored = ap.quantise(wp(float(z)))
            assert ap.quantise(ap.to_wire(stored)) == stored, (ap.name, z)
    lossy = [z for z in zs if ARDUPILOT.quantise(ARDUPILOT.quantise(wp(float(z)))).z
             != ARDUPILOT.quantise(wp(float(z))).z]
    assert lossy  # the truncation is real: without to_wire a re-upload would drift


def test_px4_keeps_float32():
    got = PX4.quantise(wp(3.099, p1=2.7, p4=math.nan))
    assert got.z == float(np.float32(3.099)) and got.param1 == float(np.float32(2.7))
    assert got.param2 == 1.0 and math.isnan(got.param4)


def test_mission_layout_facts():
    assert ARDUPILOT.home_at_seq0 and not PX4.home_at_seq0
    assert (ARDUPILOT.compare_from_seq, PX4.compare_from_seq) == (1, 0)
    assert math.isnan(PX4.nav_yaw_deg) and ARDUPILOT.nav_yaw_deg == 0.0


@pytest.mark.parametrize("mode", [m for m in Mode if m is not Mode.GUIDED])
def test_px4_mode_encoding_round_trips(mode):
    cm = PX4.custom_mode(mode)
    main, sub = cm >> 16 & 0xFF, cm >> 24 & 0xFF
    assert cm & 0xFFFF == 0
    assert PX4.decode_set_mode(1, main, sub) is mode
    assert PX4.mode_from_custom(cm) is mode
    assert PX4.decode_set_mode(*PX4.set_mode_params(mode)) is mode


def test_px4_and_copter_numbers():
    assert PX4.custom_mode(Mode.MISSION) == (4 << 16) | (4 << 24)  # AUTO.MISSION
    assert PX4.custom_mode(Mode.POSCTL) == 3 << 16
    assert PX4.mode_name(Mode.RTL) == "AUTO.RTL"
    assert ARDUPILOT.custom_mode(Mode.MISSION) == 3  # AUTO
    assert ARDUPILOT.custom_mode(Mode.GUIDED) == 4
    assert ARDUPILOT.decode_set_mode(1, 16, 0) is Mode.POSCTL  # POSHOLD
    assert ARDUPILOT.decode_set_mode(0, 4, 0) is None  # custom-mode flag missing
    assert ARDUPILOT.set_mode_params(Mode.GUIDED) == (1.0, 4.0, 0.0)
    assert ARDUPILOT.mode_name(Mode.HOLD) == "LOITER"


def test_parameter_names_and_units():
    ap = ArduPilot.params
    assert ap.speed_h_m_s.name == "WPNAV_SPEED" and ap.speed_h_m_s.to_si(1000) == 10.0
    assert ap.accel_h_m_s2.from_si(2.5) == pytest.approx(250.0)
    assert ap.setpoint_timeout_s.name == "GUID_TIMEOUT" and ap.jerk_m_s3.to_si(1.0) == 1.0
    px = Px4.params
    assert {p.name for p in px.all()} >= {"MPC_XY_VEL_MAX", "MPC_ACC_HOR", "MPC_JERK_AUTO",
                                         "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN", "NAV_ACC_RAD",
                                         "COM_OF_LOSS_T", "COM_OBL_RC_ACT"}
    assert all(p.si_per_unit == 1.0 for p in px.all())


def test_autopilot_package_is_pure():
    for path in (ROOT / "gcs" / "autopilot").glob("*.py"):
        tree = ast.parse(path.read_text())
        names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
                 for a in n.names}
        names |= {(n.module or "").split(".")[0] for n in ast.walk(tree)
                  if isinstance(n, ast.ImportFrom)}
        assert not names & {"asyncio", "mavsdk", "socket"}, path.name


def test_every_enum_member_gcs_names_exists():
    # The enums are built at import time (a type checker cannot see their members): check
    # every ``MAV_X.MEMBER`` written anywhere in gcs/ against them.
    import re

    import gcs.autopilot.mavlink as m

    pattern = re.compile(r"\b(" + "|".join(m.__all__[:-1]) + r")\.([A-Z][A-Z0-9_]*)\b")
    seen = 0
    for path in (ROOT / "gcs").rglob("*.py"):
        for enum_name, member in pattern.findall(path.read_text()):
            assert hasattr(getattr(m, enum_name), member), f"{path.name}: {enum_name}.{member}"
            seen += 1
    assert seen > 20


def test_px4_mission_climb_to_its_first_waypoint_as_real_px4_sih_took_it():
    # a late departure starts its mission 1 m up, 4.5 m below the pad hold: PX4 SIH took 4.8 s
    # (its vertical slow-down envelope into NAV_MC_ALT_RAD, after its mission start latency);
    # the takeoff speed (1.5 m/s) said 3.0 s and had it leave its pad hold 2.2 s late
    from gcs.autopilot import ARDUPILOT as AP
    from gcs.autopilot import PX4 as P
    from gcs.core.profile import ARDUPILOT as AP_PROFILE
    from gcs.core.profile import PX4 as PX4_PROFILE

    assert P.mission_climb_s(4.5, PX4_PROFILE) == pytest.approx(4.8, abs=0.3)
    assert P.mission_climb_s(9.0, PX4_PROFILE) > P.mission_climb_s(4.5, PX4_PROFILE) + 1.0
    assert P.mission_climb_s(0.0, PX4_PROFILE) == pytest.approx(P.mission_start_latency_s)
    # ArduCopter flies it as a rest-to-rest S-curve leg (SITL: 3.8-4.1 s, climbing already)
    assert AP.mission_climb_s(4.5, AP_PROFILE) == pytest.approx(5.7, abs=0.2)
    assert AP.mission_climb_s(4.5, None) == pytest.approx(4.5 / 1.5)
