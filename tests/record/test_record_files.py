"""Reading recorded flights: CSV, .tlog, DataFlash .bin, .ulg -- good files and bad ones."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.cli import main
from gcs.core.trackcsv import write_track_csv
from gcs.errors import InputError
from gcs.record import read_track
from gcs.record.synthetic import noisy_recording, turning_track
from tests.record.logwriters import (
    dataflash_bytes,
    df_message,
    gcs_heartbeats,
    tlog_records,
    track_samples,
    ulog_bytes,
    write_tlog,
)

T, LAT, LON, ALT = track_samples()
H = "t_s,lat_deg,lon_deg,alt_m\n0,47,8,488\n"  # header and one good row


def _assert_track(track, t, lat, lon, alt, *, atol_deg=1e-7, atol_m=1e-3, from_zero=True):
    la, lo, al = track.geodetic()
    t = np.asarray(t, dtype=float)
    np.testing.assert_allclose(track.t_s, t - t[0] if from_zero else t, atol=1e-6)
    np.testing.assert_allclose(la, lat, atol=atol_deg)
    np.testing.assert_allclose(lo, lon, atol=atol_deg)
    np.testing.assert_allclose(al, alt, atol=atol_m)


def _error(path, **kw) -> InputError:
    with pytest.raises(InputError) as e:
        read_track(path, **kw)
    assert str(path) in str(e.value)
    return e.value


# --- CSV ------------------------------------------------------------------------------------


def test_csv_round_trip_through_the_writer(tmp_path):
    truth = noisy_recording(turning_track(duration_s=5), rng=3)
    path = write_track_csv(tmp_path / "kilo.csv", truth)
    back = read_track(path)
    assert back.name == "kilo"
    np.testing.assert_allclose(back.t_s, truth.t_s, atol=1e-4)
    np.testing.assert_allclose(back.in_frame(truth.origin).enu_m, truth.enu_m, atol=2e-3)


def test_csv_columns_in_any_order_extra_columns_ignored(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text(
        "# exported by hand\nspeed,alt_m,lon_deg,t_s,lat_deg\n"
        "3,488.5,8.5,10.0,47.1\n\n4,489.5,8.5001,10.5,47.1001\n"
    )
    tr = read_track(path, name="bravo")
    assert tr.name == "bravo"
    # CSV times are taken as written
    _assert_track(tr, [10.0, 10.5], [47.1, 47.1001], [8.5, 8.5001], [488.5, 489.5],
                  from_zero=False)


@pytest.mark.parametrize(
    ("body", "where", "problem"),
    [
        ("t_s,lat_deg,alt_m\n0,47,488\n", "line 1", "missing column(s) lon_deg"),
        (H + "0.1,nan,8,488\n", "line 3", "lat_deg is not a finite"),
        (H + "0.1,47,eight,488\n", "line 3", "'eight' is not a number"),
        (H + "0.1,91,8,488\n", "line 3", "lat_deg = 91 is outside"),
        ("t_s,lat_deg,lon_deg,alt_m\n0,473977420,8,488\n", "line 2", "degrees x 1e7"),
        ("t_s,lat_deg,lon_deg,alt_m\n0,47,8,488000\n", "line 2", "millimetres"),
        ("t_s,lat_deg,lon_deg,alt_m\n0,47,8,488\n1,47,8,488\n0.5,47,8,488\n", "line 4",
         "time goes backwards"),
        ("t_s,lat_deg,lon_deg,alt_m\n0,47,8,488\n0,47,8,488\n", "line 3", "time repeats"),
        ("t_s,lat_deg,lon_deg,alt_m\n0,47,8,488\n0.1,47.0", "line 3", "truncated line"),
        ("t_s,lat_deg,lon_deg,alt_m\n", "line 1", "no data rows"),
    ],
)
def test_bad_csv_names_file_line_and_problem(tmp_path, body, where, problem):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    err = _error(path)
    assert err.where == where
    assert problem in str(err)
    assert "\n" not in str(err)


def test_empty_and_unknown_files(tmp_path):
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    assert "empty" in str(_error(empty))
    junk = tmp_path / "junk.dat"
    junk.write_bytes(bytes(range(256)) * 4)
    assert "unknown format" in str(_error(junk))
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"t_s,lat_deg,lon_deg,alt_m\n0,47,8,488 \xe9\n")
    assert "not UTF-8" in str(_error(latin))
    assert "cannot read" in str(_error(tmp_path / "missing.csv"))


def test_content_wins_over_a_lying_extension(tmp_path):
    csv_as_bin = tmp_path / "csv.bin"
    csv_as_bin.write_text("t_s,lat_deg,lon_deg,alt_m\n0,47,8,488\n1,47,8,489\n")
    assert len(read_track(csv_as_bin)) == 2
    tlog_as_csv = write_tlog(tmp_path / "tlog.csv", tlog_records(1, T, LAT, LON, ALT))
    _assert_track(read_track(tlog_as_csv), T, LAT, LON, ALT)
    ulg_as_tlog = tmp_path / "u.tlog"
    ulg_as_tlog.write_bytes(ulog_bytes(T, LAT, LON, ALT))
    _assert_track(read_track(ulg_as_tlog), T, LAT, LON, ALT, atol_m=1e-4)


def test_cli_prints_one_line_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,lat_deg,lon_deg,alt_m\n0,47,8,488\n0,47,8,488\n")
    assert main(["revise", str(bad), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("gcs: error: ") and str(bad) in err and "line 3" in err
    assert not (tmp_path / "out").exists()


# --- tlog -----------------------------------------------------------------------------------


@pytest.mark.parametrize("version", [1, 2])
def test_tlog_single_vehicle(tmp_path, version):
    path = write_tlog(
        tmp_path / "v.tlog", tlog_records(7, T, LAT, LON, ALT, mavlink_version=version)
        + gcs_heartbeats()
    )
    tr = read_track(path)
    _assert_track(tr, T, LAT, LON, ALT)
    assert tr.t_s[0] == 0.0
    assert read_track(path, system_id=7).name == "v"


def test_tlog_time_zero_is_first_position_after_arming_and_ends_at_disarm(tmp_path):
    path = write_tlog(
        tmp_path / "armed.tlog", tlog_records(1, T, LAT, LON, ALT, arm_at_s=1.0, disarm_at_s=4.0)
    )
    tr = read_track(path)
    inside = (T >= 1.0) & (T <= 4.0)
    # the disarmed heartbeat at 4.0 s arrives just before the 4.0 s position: that one goes too
    inside &= T < 4.0
    _assert_track(tr, T[inside], LAT[inside], LON[inside], ALT[inside])


def test_tlog_zero_boot_time_falls_back_to_log_timestamps(tmp_path):
    path = write_tlog(tmp_path / "z.tlog", tlog_records(1, T, LAT, LON, ALT, zero_boot_time=True))
    _assert_track(read_track(path), T, LAT, LON, ALT)


def test_tlog_several_vehicles_chosen_by_system_id(tmp_path):
    other_lat = LAT + 0.001
    path = write_tlog(
        tmp_path / "fleet.tlog",
        tlog_records(1, T, LAT, LON, ALT) + tlog_records(3, T, other_lat, LON, ALT)
        + gcs_heartbeats(),
    )
    _assert_track(read_track(path, system_id=3), T, other_lat, LON, ALT)
    _assert_track(read_track(path, system_id=1), T, LAT, LON, ALT)
    err = _error(path)
    assert "system ids 1, 3" in str(err)
    err = _error(path, system_id=2)
    assert "system id 2" in str(err) and "1, 3" in str(err)


def test_tlog_without_positions(tmp_path):
    path = write_tlog(tmp_path / "hb.tlog", gcs_heartbeats(5))
    assert "no GLOBAL_POSITION_INT" in str(_error(path))


def test_tlog_truncated(tmp_path):
    good = write_tlog(tmp_path / "g.tlog", tlog_records(1, T, LAT, LON, ALT)).read_bytes()
    for cut in (3, 20):
        path = tmp_path / f"cut{cut}.tlog"
        path.write_bytes(good[:-cut])
        err = _error(path, strict=True)
        assert "truncated" in err.problem and err.where.startswith("record ")


def test_tlog_corrupt_position_and_corrupt_framing(tmp_path):
    records = tlog_records(1, T, LAT, LON, ALT)
    # flip a payload byte of the 10th position message: its checksum fails
    k = [i for i, (_, f) in enumerate(records) if f[7] == 33][9]
    ts, frame = records[k]
    records[k] = (ts, frame[:15] + bytes([frame[15] ^ 0xFF]) + frame[16:])
    err = _error(write_tlog(tmp_path / "crc.tlog", records))
    assert "corrupt GLOBAL_POSITION_INT" in err.problem and "record" in err.where
    data = bytearray(write_tlog(tmp_path / "ok.tlog", tlog_records(1, T, LAT, LON, ALT))
                     .read_bytes())
    data[len(data) // 2 : len(data) // 2 + 12] = b"\x00" * 12
    path = tmp_path / "garbage.tlog"
    path.write_bytes(bytes(data))
    assert "corrupt" in _error(path).problem


def test_tlog_repeated_position_is_time_repeating(tmp_path):
    records = tlog_records(1, T, LAT, LON, ALT)
    k = [i for i, (_, f) in enumerate(records) if f[7] == 33][4]
    records.insert(k + 1, (records[k][0] + 10, records[k][1]))
    err = _error(write_tlog(tmp_path / "dup.tlog", records))
    assert "time repeats" in err.problem and "GLOBAL_POSITION_INT" in err.where


# --- DataFlash .bin ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["POS", "GPS"])
def test_dataflash_positions(tmp_path, kind):
    path = tmp_path / "ap.bin"
    path.write_bytes(dataflash_bytes(T, LAT, LON, ALT, kind=kind))
    tr = read_track(path)
    _assert_track(tr, T, LAT, LON, ALT, atol_m=1e-4 if kind == "POS" else 0.006)
    assert tr.t_s[0] == 0.0


def test_dataflash_arming_and_system_id(tmp_path):
    path = tmp_path / "armed.bin"
    path.write_bytes(dataflash_bytes(T, LAT, LON, ALT, arm_at_s=2.0, sysid=4))
    tr = read_track(path, system_id=4)
    keep = T >= 2.0
    _assert_track(tr, T[keep], LAT[keep], LON[keep], ALT[keep], atol_m=1e-4)
    assert "system id 4" in str(_error(path, system_id=5))


@pytest.mark.parametrize("pad", [b"\x00" * 249, b"\xff" * 100])
def test_dataflash_page_padding_at_the_end_is_fine(tmp_path, pad):
    path = tmp_path / "padded.bin"
    path.write_bytes(dataflash_bytes(T, LAT, LON, ALT) + pad)
    _assert_track(read_track(path), T, LAT, LON, ALT, atol_m=1e-4)


def test_dataflash_broken_files(tmp_path):
    good = dataflash_bytes(T, LAT, LON, ALT)
    cut = tmp_path / "cut.bin"
    cut.write_bytes(good[:-7])
    err = _error(cut, strict=True)
    assert "truncated" in err.problem and err.where.startswith("record ")
    garbage = tmp_path / "garbage.bin"
    mid = len(good) // 2
    garbage.write_bytes(good[:mid] + b"\x00\x01\x02" + good[mid:])
    assert "corrupt" in _error(garbage).problem
    no_pos = tmp_path / "nopos.bin"
    no_pos.write_bytes(dataflash_bytes(T[:0], LAT[:0], LON[:0], ALT[:0])
                       + df_message("EV", 1000, 10))
    assert "no position messages" in _error(no_pos).problem


def test_dataflash_time_backwards_names_the_message(tmp_path):
    data = dataflash_bytes(T, LAT, LON, ALT) + df_message(
        "POS", 1_000_000, int(LAT[0] * 1e7), int(LON[0] * 1e7), 488.0, 0.0, 0.0
    )
    path = tmp_path / "back.bin"
    path.write_bytes(data)
    err = _error(path)
    assert "time goes backwards" in err.problem and err.where.startswith("POS message at byte")


# --- ULog -----------------------------------------------------------------------------------


def test_ulog_positions_arming_and_system_id(tmp_path):
    path = tmp_path / "px4.ulg"
    path.write_bytes(ulog_bytes(T, LAT, LON, ALT))
    _assert_track(read_track(path), T, LAT, LON, ALT, atol_m=1e-4)
    armed = tmp_path / "armed.ulg"
    armed.write_bytes(ulog_bytes(T, LAT, LON, ALT, arm_at_s=1.0, sysid=2))
    keep = T >= 1.0
    _assert_track(read_track(armed, system_id=2), T[keep], LAT[keep], LON[keep], ALT[keep],
                  atol_m=1e-4)
    assert "MAV_SYS_ID" in str(_error(armed, system_id=1))


def test_ulog_broken_files(tmp_path):
    good = ulog_bytes(T, LAT, LON, ALT)
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(good[:-5])
    err = _error(cut, strict=True)
    assert "truncated" in err.problem and err.where.startswith("record ")
    header_only = tmp_path / "hdr.ulg"
    header_only.write_bytes(good[:10])
    assert "ULog header" in _error(header_only).problem
    bad = bytearray(good)
    bad[16 + 2] = ord("X")  # the type byte of the first message after the header
    corrupt = tmp_path / "corrupt.ulg"
    corrupt.write_bytes(bytes(bad))
    assert "corrupt" in _error(corrupt).problem
    no_pos = tmp_path / "nopos.ulg"
    no_pos.write_bytes(ulog_bytes(T[:0], LAT[:0], LON[:0], ALT[:0]))
    assert "no position messages" in _error(no_pos).problem


@pytest.mark.parametrize("fmt", ["tlog", "bin", "ulg"])
def test_log_cut_at_the_end_is_read_up_to_the_cut_unless_strict(tmp_path, fmt, caplog):
    # A log cut by power-off or a crash ends inside its last message: read up to the cut with
    # one warning by default (as pymavlink and pyulog read it), refused with strict.
    if fmt == "tlog":
        good = write_tlog(tmp_path / "g.tlog", tlog_records(1, T, LAT, LON, ALT)).read_bytes()
    elif fmt == "bin":
        good = dataflash_bytes(T, LAT, LON, ALT)
    else:
        good = ulog_bytes(T, LAT, LON, ALT)
    path = tmp_path / f"cut.{fmt}"
    path.write_bytes(good[:-5])
    with pytest.raises(InputError) as exc:
        read_track(path, strict=True)
    assert "truncated" in exc.value.problem and exc.value.path == str(path)
    with caplog.at_level("WARNING", logger="gcs.record"):
        tr = read_track(path)
    warned = [r for r in caplog.records if r.levelname == "WARNING"]
    assert len(warned) == 1 and str(path) in warned[0].getMessage()
    assert "truncated" in warned[0].getMessage() and "\n" not in warned[0].getMessage()
    n = len(tr)
    assert len(T) - 1 <= n <= len(T)  # at most the cut message is lost
    _assert_track(tr, T[:n], LAT[:n], LON[:n], ALT[:n], atol_m=1e-4)


@pytest.mark.parametrize("fmt", ["csv", "tlog"])
def test_a_one_sample_recording_is_an_error_naming_the_file(tmp_path, fmt):
    path = tmp_path / f"one.{fmt}"
    if fmt == "csv":
        path.write_text("t_s,lat_deg,lon_deg,alt_m\n0,47.0,8.0,488\n")
    else:
        write_tlog(path, tlog_records(1, T[:1], LAT[:1], LON[:1], ALT[:1]))
    err = _error(path)
    assert err.path == str(path) and "only one position sample" in err.problem


def test_damage_before_the_end_is_an_error_even_when_not_strict(tmp_path):
    good = dataflash_bytes(T, LAT, LON, ALT)
    mid = len(good) // 2
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(good[:mid] + b"\x00\x01\x02" + good[mid:])
    with pytest.raises(InputError, match="corrupt"):
        read_track(garbage)

