"""``gcs revise`` through the real entry point."""

from __future__ import annotations

import re

import numpy as np
import pytest

from gcs.cli import main
from gcs.core.trackcsv import write_track_csv
from gcs.record import read_track
from gcs.record.synthetic import hover_track, noisy_recording, turning_track
from tests.record.logwriters import tlog_records, write_tlog


def test_revise_writes_one_csv_per_input_and_reports(tmp_path, capsys):
    a = noisy_recording(turning_track(duration_s=60), rng=1).replace(name="alpha")
    b = noisy_recording(hover_track(), rng=2).replace(name="bravo")
    pa = write_track_csv(tmp_path / "in" / "alpha.csv", a)
    pb = write_track_csv(tmp_path / "in" / "bravo.csv", b)
    out = tmp_path / "out"
    assert main(["revise", str(pa), str(pb), "-o", str(out)]) == 0
    printed = capsys.readouterr()
    lines = printed.out.strip().splitlines()
    assert len(lines) == 2
    # the synthetic flights are all in the air: warned about on stderr, one line each end
    warned = printed.err.strip().splitlines()
    assert warned and all(w.startswith("gcs: warning: ") and "in the air" in w for w in warned)
    for line, src in zip(lines, (a, b), strict=True):
        m = re.match(
            rf"{src.name}: (\d+) points in, (\d+) out, (\d+) outliers removed, "
            r"max deviation ([\d.]+) m",
            line,
        )
        assert m, line
        n_in, n_out, n_outliers, dev = int(m[1]), int(m[2]), int(m[3]), float(m[4])
        assert n_in == len(src) and n_outliers == 6 and dev <= 1.0
        back = read_track(out / f"{src.name}.csv")
        assert len(back) == n_out and n_out * 10 <= n_in
        # geodetic out, same place: the revised track follows the recording within metres
        gap = back.in_frame(src.origin).position_at(src.t_s) - src.position_at(src.t_s)
        assert np.median(np.linalg.norm(gap, axis=1)) < 1.5


def test_revise_options_mode_tolerances_and_system_id(tmp_path, capsys):
    t = np.arange(0, 60, 0.1)
    lat = 47.397742 + 5e-6 * t
    lon = 8.545594 + 3e-6 * np.sin(t / 5)
    alt = 500 + 2 * np.sin(t / 3)
    log = write_tlog(tmp_path / "two.tlog",
                     tlog_records(1, t, lat, lon, alt) + tlog_records(2, t, lat, lon, alt + 5))
    out = tmp_path / "out"
    assert main(["revise", str(log), "-o", str(out)]) == 2
    assert "system ids 1, 2" in capsys.readouterr().err
    counts = {}
    for args in (["--tolerance-m", "1.0"], ["--tolerance-m", "1.0", "--tolerance-v-m", "0.2"],
                 ["--tolerance-m", "1.0", "--mode", "spatial"], ["--tolerance-m", "5"]):
        assert main(["revise", str(log), "-o", str(out), "--system-id", "2", *args]) == 0
        counts[tuple(args)] = len(read_track(out / "two.csv"))
    assert read_track(out / "two.csv").geodetic()[2].min() > 503.0  # vehicle 2 it is
    one = counts[("--tolerance-m", "1.0")]
    assert counts[("--tolerance-m", "1.0", "--tolerance-v-m", "0.2")] > one
    assert counts[("--tolerance-m", "5")] < one
    assert counts[("--tolerance-m", "1.0", "--mode", "spatial")] <= one
    capsys.readouterr()
    assert main(["revise", str(log), "-o", str(out), "--tolerance-v-m", "-1"]) == 2
    assert "--tolerance-v-m must be a positive number of metres" in capsys.readouterr().err


def test_revise_help_shows_units_and_defaults(capsys):
    with pytest.raises(SystemExit) as e:
        main(["revise", "--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "tolerance in metres" in text and "(default: 1.0)" in text
    assert "(default: sed)" in text and "vertical tolerance in metres" in text


def test_revise_reads_a_cut_log_up_to_the_cut_unless_strict(tmp_path, capsys, caplog):
    truth = turning_track(duration_s=30)
    lat, lon, alt = truth.geodetic()
    good = write_tlog(tmp_path / "g.tlog", tlog_records(1, truth.t_s, lat, lon, alt)).read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(good[:-4])
    out = tmp_path / "out"
    assert main(["revise", str(cut), "-o", str(out), "--strict"]) == 2
    err = capsys.readouterr().err
    assert str(cut) in err and "truncated" in err and "--strict" in err
    assert not out.exists()
    with caplog.at_level("WARNING", logger="gcs.record"):
        assert main(["revise", str(cut), "-o", str(out)]) == 0
    assert [r for r in caplog.records if str(cut) in r.getMessage()]
    assert len(read_track(out / "cut.csv")) >= 2
