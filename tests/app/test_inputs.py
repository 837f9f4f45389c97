"""Flight arguments: PATH or NAME=PATH, names for logs whose stems repeat, warnings."""

from __future__ import annotations

import pytest

from gcs.app.inputs import FlightSpec, read_flights
from gcs.errors import InputError
from tests.record.logwriters import tlog_records, write_tlog
from tests.tracks import cruise, flight, write_csv


def _tlog(path, sysid, tr):
    lat, lon, alt = tr.geodetic()
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_tlog(path, tlog_records(sysid, tr.t_s, lat, lon, alt))


def test_name_equals_path_names_the_vehicle(tmp_path):
    p = write_csv(tmp_path, cruise("x"), "19_32_14")
    [f] = read_flights([f"alpha={p}"])
    assert f.track.name == "alpha" and f.path == p
    assert FlightSpec.parse(str(p)) == FlightSpec(p)


def test_a_path_with_an_equals_sign_that_exists_is_a_path(tmp_path):
    p = write_csv(tmp_path, cruise("x"), "a=b")
    [f] = read_flights([str(p)])
    assert f.track.name == "a=b"


def test_a_bad_name_is_refused(tmp_path):
    p = write_csv(tmp_path, cruise("x"))
    with pytest.raises(InputError, match="cannot name a vehicle"):
        read_flights([f".hidden={p}"])


def test_repeated_log_stems_are_named_by_their_system_ids(tmp_path):
    # PX4 names logs by start time: two vehicles' logs of one flight share the stem
    a = _tlog(tmp_path / "a" / "19_32_14.tlog", 2, cruise("a", rate_hz=5))
    b = _tlog(tmp_path / "b" / "19_32_14.tlog", 3, cruise("b", rate_hz=5, heading="north"))
    assert [f.track.name for f in read_flights([a, b])] == ["v2", "v3"]


def test_repeated_stems_without_distinct_ids_are_named_by_their_folders(tmp_path):
    a = _tlog(tmp_path / "uav1" / "19_32_14.tlog", 1, cruise("a", rate_hz=5))
    b = write_csv(tmp_path / "uav2", cruise("b", heading="north"), "19_32_14")
    named = read_flights([a, b, f"c={write_csv(tmp_path, cruise('c'), '19_32_14')}"])
    assert [f.track.name for f in named] == ["uav1", "uav2", "c"]


def test_names_that_still_collide_are_one_error_asking_for_names(tmp_path):
    a = write_csv(tmp_path / "x" / "day", cruise("a"), "log")
    b = write_csv(tmp_path / "y" / "day", cruise("b"), "log")
    with pytest.raises(InputError, match="NAME=PATH") as exc:
        read_flights([a, b])
    assert str(b) in str(exc.value) and str(a) in str(exc.value)


def test_a_flight_that_starts_in_the_air_is_named_in_a_warning(tmp_path):
    whole = flight([(0, 0, 20), (80, 0, 20)], "w", rate_hz=5)
    in_air = whole.replace(t_s=whole.t_s[40:] - whole.t_s[40], enu_m=whole.enu_m[40:])
    paths = [write_csv(tmp_path, whole), write_csv(tmp_path, in_air, "late")]
    ok, late = read_flights(paths)
    assert ok.warnings == ()
    [w] = late.warnings
    assert w.startswith("late: the recording starts in the air") and "no takeoff" in w
