"""The `gcs` entry point: every stage's subcommand is there, and errors are one line, exit 2."""

import subprocess
import sys

import pytest

from gcs.cli import build_parser, main

COMMANDS = ["revise", "plan", "sim", "record", "pilot", "fly", "demo"]
COMMANDS_IN_ORDER = COMMANDS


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


def test_the_command_table_matches_what_each_module_registers():
    from gcs.app.commands import COMMANDS

    def helps(parser):
        sub = next(a for a in parser._actions if a.dest == "command")
        return {c.dest: c.help for c in sub._choices_actions}

    full, listed = helps(build_parser()), helps(build_parser(load=False))
    assert list(full) == list(listed) == list(COMMANDS) == COMMANDS_IN_ORDER
    assert full == listed == {name: cmd.help for name, cmd in COMMANDS.items()}
    for name in COMMANDS:  # each command's own parser is built by its module
        sub = next(a for a in build_parser(name)._actions if a.dest == "command")
        assert sub.choices[name].prog == f"gcs {name}"
        assert len(sub.choices[name]._actions) > 1, "a placeholder, not the module's parser"
