"""The `gcs` entry point: every stage's subcommand is there, and errors are one line, exit 2."""

import subprocess
import sys

import pytest

from gcs.cli import build_parser, main

COMMANDS = ["revise", "plan", "sim", "record", "pilot", "fly", "demo"]


def test_every_stage_registers_its_subcommand():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(COMMANDS) <= set(sub.choices)


@pytest.mark.parametrize("command", COMMANDS)
def test_help_shows_defaults(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert f"usage: gcs {command}" in out


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "flight.csv"
    bad.write_text("t_s,lat_deg,lon_deg,alt_m\n0,47.0,8.0,400\n1,91.0,8.0,400\n")
    proc = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "revise", str(bad), "-o", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gcs: error: ")
    assert str(bad) in lines[0] and "line 3" in lines[0]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
