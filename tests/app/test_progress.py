"""Progress of gcs plan on stderr: a bar on a terminal, plain lines otherwise, nothing quiet."""

from __future__ import annotations

import io

import pytest

from gcs.app import progress as progress_mod
from gcs.app.progress import Progress, eta_s, progress_line, timing_lines
from gcs.core.stages import advance, stage, watching


def test_eta_is_the_rate_so_far_times_what_is_left():
    assert eta_s(10.0, 5, 20) == pytest.approx(30.0)
    assert eta_s(10.0, 0, 20) is None
    assert eta_s(10.0, 20, 20) == 0.0


def test_progress_line_with_and_without_bar():
    plain = progress_line("plan", 12, 48, 6.0, bar=False)
    assert plain == "plan 12/48 vehicles, 6 s, ~18 s left"
    bar = progress_line("plan", 12, 48, 6.0, bar=True)
    assert "[" + "#" * 6 + "." * 18 + "]" in bar and bar.endswith("12/48 vehicles, 6 s, ~18 s left")


def test_terminal_redraws_one_line_and_clears_it(monkeypatch):
    monkeypatch.setattr(progress_mod, "BAR_EVERY_S", 0.0)
    out = io.StringIO()
    with watching(Progress(out, tty=True)), stage("plan", total=2):
        advance()
        advance()
    text = out.getvalue()
    assert "\n" not in text
    assert "1/2 vehicles" in text and "2/2 vehicles" in text
    assert text.endswith("\r\x1b[K")


def test_a_log_gets_plain_lines_at_most_every_few_seconds(monkeypatch):
    out = io.StringIO()
    with watching(Progress(out, tty=False)), stage("plan", total=1000):
        for _ in range(999):
            advance()
    assert out.getvalue() == ""  # faster than PLAIN_EVERY_S: nothing to say
    monkeypatch.setattr(progress_mod, "PLAIN_EVERY_S", 0.0)
    out = io.StringIO()
    with watching(Progress(out, tty=False)), stage("plan", total=3):
        for _ in range(3):
            advance()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("plan 1/3 vehicles") and len(lines) == 2  # not the last one


def test_timing_lines_name_every_stage_once_in_order():
    p = Progress(io.StringIO(), tty=False)
    with watching(p):
        for name in ("read", "plan", "read"):
            with stage(name):
                pass
    lines = timing_lines(p)
    assert [ln.split()[1] for ln in lines] == ["read", "plan"]
    assert all(ln.startswith("timing: ") and ln.endswith(" s cpu") for ln in lines)
