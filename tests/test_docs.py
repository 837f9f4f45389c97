"""Every command in the docs runs: the shell blocks of README.md, docs/*.md, benchmarks/README.md
and missions/*/README.md, extracted from their code fences.

How a page's fences are read:

- ```` ```sh ```` (or ``bash``, ``shell``): **run**, block after block in one temporary folder per
  page (holding links to the repository's ``missions/`` and ``.venv/``), with the venv's ``bin``
  first on ``PATH``, as a user would paste them. One line (with ``\\`` continuations) is one
  command, run by bash under a timeout; it must exit 0, or N when its comment says ``# exit N``.
  ``CMD &`` starts a background job (it must print something and stay up); ``kill %N`` stops job N
  with SIGTERM, numbered as an interactive bash numbers them, and the job must exit 0; jobs still
  running at the end of the page are stopped the same way. Commands that talk to vehicles run on
  free UDP ports: ``gcs sim/pilot/record/fly/demo`` without ``--base-port`` get one, and
  ports 14540-14599 in URLs and ``--base-port`` move with it, so the suite can run beside other
  work.
- ```` ```sh sitl ````, ``docker``, ``manual`` (needs a person or hardware), ``long`` (minutes):
  **checked only**: every ``gcs`` command's subcommand and flags exist per its ``--help``, a
  ``./scripts/X`` exists and is executable, a ``benchmarks/X.py`` exists and defines its flags.
  Any other word after ``sh`` fails the test (a typo must not turn a block off).
- ```` ```text output ````: what the shell block before it prints; each of its lines (but
  ``...``) must be a line of that block's output, spaces aside, ``...`` inside a line standing
  for any text (figures that planner changes move).
- A block of another language whose first line is ``# NAME.ext`` (e.g. a TOML profile) is
  written to the page's folder as NAME.ext, in page order, for the commands after it.
- Inline code spans that start with ``gcs`` are checked like check-only commands, and every
  command named anywhere has a working ``gcs CMD --help``.
"""

from __future__ import annotations

import functools
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from gcs.sim.ports import free_udp_base

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted(
    [ROOT / "README.md", ROOT / "benchmarks" / "README.md",
     *(ROOT / "docs").glob("*.md"), *(ROOT / "missions").glob("*/README.md")]
)
CHECK_ONLY = {"sitl", "docker", "manual", "long"}
SHELLS = {"sh", "bash", "shell"}
VEHICLE_COMMANDS = {"sim", "pilot", "record", "fly", "demo"}
COMMAND_TIMEOUT_S = 120.0
JOB_START_TIMEOUT_S = 30.0
JOB_STOP_TIMEOUT_S = 20.0
BIN = Path(sys.executable).parent

FENCE = re.compile(r"^(\s*)```(\S*)[ \t]*(.*?)\s*$")
EXPECT_EXIT = re.compile(r"#\s*exit\s+(\d+)\b")
KILL_JOB = re.compile(r"^kill\s+%(\d+)$")
GCS_SPAN = re.compile(r"`(gcs [^`]+)`")
FILE_LINE = re.compile(r"^#\s*([\w.-]+\.\w+)\s*$")


def shown(page: Path) -> str:
    """A page's path as the messages name it: from the repository's root when inside it."""
    return str(page.relative_to(ROOT)) if page.is_relative_to(ROOT) else str(page)


@dataclass
class Command:
    """One shell command of a page: its text and where it stands."""

    text: str
    page: Path
    line: int

    @property
    def where(self) -> str:
        return f"{shown(self.page)}:{self.line}"


@dataclass
class Block:
    """One fenced block: language, the words after it, and its lines with their numbers."""

    page: Path
    line: int
    lang: str
    markers: list[str]
    lines: list[tuple[int, str]] = field(default_factory=list)

    @property
    def is_shell(self) -> bool:
        return self.lang in SHELLS

    @property
    def runs(self) -> bool:
        return self.is_shell and not self.markers

    def commands(self) -> list[Command]:
        out: list[Command] = []
        pending = ""
        start = 0
        for n, raw in self.lines:
            text = raw.strip()
            if not pending and (not text or text.startswith("#")):
                continue
            if not pending:
                start = n
            if text.endswith("\\"):
                pending += text[:-1] + " "
                continue
            out.append(Command(pending + text, self.page, start))
            pending = ""
        assert not pending, f"{self.page}:{start}: a command ends in a line continuation"
        return out

    def file(self) -> tuple[str, str] | None:
        """``(name, text)`` when this is a file block (first line ``# NAME.ext``)."""
        if self.is_shell or not self.lines:
            return None
        m = FILE_LINE.match(self.lines[0][1].strip())
        return (m.group(1), "\n".join(t for _, t in self.lines) + "\n") if m else None


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of a markdown page, indentation of list items taken off."""
    out: list[Block] = []
    current: Block | None = None
    indent = 0
    for n, line in enumerate(page.read_text(encoding="utf-8").splitlines(), start=1):
        m = FENCE.match(line)
        if current is None:
            if m:
                indent = len(m.group(1))
                current = Block(page, n, m.group(2).lower(), m.group(3).split())
        elif m and not m.group(2) and not m.group(3):
            out.append(current)
            current = None
        else:
            current.lines.append((n, line[indent:] if line[:indent].isspace() else line))
    assert current is None, f"{page}:{current and current.line}: fence never closed"
    return out


def prose_of(page: Path) -> str:
    """The page's text with its fenced blocks blanked out (line numbers kept)."""
    lines = page.read_text(encoding="utf-8").splitlines()
    for b in ALL_BLOCKS[page]:
        for n in range(b.line, b.line + len(b.lines) + 2):
            if n <= len(lines):
                lines[n - 1] = ""
    return "\n".join(lines)


def printed_as(shown_line: str) -> re.Pattern[str]:
    """A shown output line as a pattern: spaces normalised, ``...`` for any text."""
    parts = " ".join(shown_line.split()).split("...")
    return re.compile(".*".join(re.escape(p) for p in parts))


def strip_comment(text: str) -> str:
    """The command without its trailing ``# ...`` comment (a ``#`` outside quotes)."""
    quote = ""
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or text[i - 1].isspace()):
            return text[:i].rstrip()
    return text.rstrip()


def gcs_calls(text: str) -> list[tuple[str, list[str]]]:
    """Each ``gcs SUB ARGS...`` in a shell command (also after ``;``, ``&&``, env settings)."""
    try:
        tokens = shlex.split(strip_comment(text), comments=False)
    except ValueError:
        tokens = strip_comment(text).split()
    calls = []
    for i, tok in enumerate(tokens):
        if (tok == "gcs" or tok.endswith("/bin/gcs")) and i + 1 < len(tokens):
            args = []
            for a in tokens[i + 2:]:
                if a in {";", "&&", "||", "|", "&"} or a.endswith(";"):
                    break
                args.append(a)
            calls.append((tokens[i + 1], args))
    return calls


def _help_command(sub: str | None) -> list[str]:
    return [str(BIN / "gcs"), *([sub] if sub else []), "--help"]


@functools.cache
def commands_listed() -> frozenset[str]:
    """The subcommands ``gcs --help`` lists (it must exit 0)."""
    r = subprocess.run(_help_command(None), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, f"gcs --help exited {r.returncode}: {r.stderr}"
    return frozenset(re.findall(r"^ {4}([a-z]+)\s", r.stdout, flags=re.M))


@functools.cache
def all_helps() -> dict[str, str]:
    """``gcs SUB --help`` of every listed subcommand, started side by side; each must exit 0."""
    procs = {sub: subprocess.Popen(_help_command(sub), stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
             for sub in sorted(commands_listed())}
    out = {}
    for sub, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=60)
        assert proc.returncode == 0, f"gcs {sub} --help exited {proc.returncode}: {stderr}"
        out[sub] = stdout
    return out


def gcs_help(sub: str) -> str:
    return all_helps()[sub]


@functools.cache
def flags_of(sub: str) -> frozenset[str]:
    """Every option string of ``gcs SUB``, from its usage line and its option list."""
    text = gcs_help(sub)
    usage = text.split("\n\n", 1)[0]
    found = set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", usage))
    for line in text.splitlines():
        if re.match(r"^ {2}-", line):
            for part in line.strip().split("  ", 1)[0].split(", "):
                found.add(part.split()[0])
    return frozenset(found)


def check_command(text: str, where: str) -> list[str]:
    """What is wrong with a command that is not run: unknown subcommands, flags, scripts."""
    problems = []
    for sub, args in gcs_calls(text):
        if not re.fullmatch(r"[a-z]+", sub):
            continue  # `gcs --help`, `gcs COMMAND ...`: a placeholder, not a command
        if sub not in commands_listed():
            problems.append(f"{where}: `gcs {sub}` is not a gcs command")
            continue
        for a in args:
            flag = a.split("=", 1)[0]
            if flag.startswith("-") and len(flag) > 1 and not re.fullmatch(r"-\d.*", flag) \
                    and flag not in flags_of(sub):
                problems.append(f"{where}: `gcs {sub}` has no option {flag}")
    tokens = strip_comment(text).split()
    for i, tok in enumerate(tokens):
        if tok.startswith("./scripts/"):
            path = ROOT / tok
            if not (path.is_file() and os.access(path, os.X_OK)):
                problems.append(f"{where}: {tok} is not an executable script")
        if re.fullmatch(r"benchmarks/\w+\.py", tok):
            path = ROOT / tok
            if not path.is_file():
                problems.append(f"{where}: {tok} does not exist")
                continue
            source = path.read_text(encoding="utf-8")
            for a in tokens[i + 1:]:
                if a.startswith("--") and f'"{a.split("=", 1)[0]}"' not in source:
                    problems.append(f"{where}: {tok} has no option {a}")
    return problems


class Page:
    """Runs one page's shell blocks in order in a folder of its own, with bash-like jobs."""

    def __init__(self, page: Path, folder: Path) -> None:
        self.page = page
        self.folder = folder
        self.jobs: dict[int, tuple[subprocess.Popen[bytes], Command, Path]] = {}
        self.started = 0
        self.output: list[str] = []
        self.base_port = free_udp_base(60)
        self.env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
                        MPLBACKEND="Agg")
        for name in ("missions",):
            (folder / name).symlink_to(ROOT / name)
        (folder / ".venv").symlink_to(BIN.parent)

    def on_free_ports(self, text: str) -> str:
        """The command with its vehicle ports moved to this page's free range."""
        body = strip_comment(text)
        body = re.sub(r"(:|--base-port )(145[4-9]\d)\b",
                      lambda m: f"{m.group(1)}{self.base_port + int(m.group(2)) - 14540}", body)
        background = body.endswith("&")
        if background:
            body = body[:-1].rstrip()
        calls = gcs_calls(body)
        if calls and calls[0][0] in VEHICLE_COMMANDS and "--base-port" not in calls[0][1]:
            body += f" --base-port {self.base_port}"
        return body

    def run(self, cmd: Command) -> None:
        text = strip_comment(cmd.text)
        kill = KILL_JOB.match(text)
        if kill:
            self.stop(int(kill.group(1)), cmd)
            return
        if text.endswith("&"):
            self.start(cmd)
            return
        m = EXPECT_EXIT.search(cmd.text)
        want = int(m.group(1)) if m else 0
        t0 = time.monotonic()
        try:
            r = subprocess.run(["bash", "-c", self.on_free_ports(cmd.text)], cwd=self.folder,
                               env=self.env, capture_output=True, text=True,
                               timeout=COMMAND_TIMEOUT_S)
        except subprocess.TimeoutExpired as e:
            pytest.fail(f"{cmd.where}: `{cmd.text}` still running after {e.timeout} s\n"
                        f"{self.job_logs()}")
        self.output += (r.stdout + r.stderr).splitlines()
        assert r.returncode == want, (
            f"{cmd.where}: `{cmd.text}` exited {r.returncode}, the docs say {want} "
            f"({time.monotonic() - t0:.1f} s)\n--- stdout\n{r.stdout[-3000:]}\n"
            f"--- stderr\n{r.stderr[-3000:]}\n{self.job_logs()}")

    def start(self, cmd: Command) -> None:
        number = max(self.jobs, default=0) + 1
        self.started += 1
        log = self.folder / f".job-{self.started}.log"
        with log.open("wb") as out:
            proc = subprocess.Popen(["bash", "-c", "exec " + self.on_free_ports(cmd.text)],
                                    cwd=self.folder, env=self.env, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        self.jobs[number] = (proc, cmd, log)
        deadline = time.monotonic() + JOB_START_TIMEOUT_S
        while time.monotonic() < deadline and proc.poll() is None and not log.stat().st_size:
            time.sleep(0.05)
        assert proc.poll() is None, (
            f"{cmd.where}: background `{cmd.text}` exited {proc.returncode} at once:\n"
            f"{log.read_text(errors='replace')[-3000:]}")
        assert log.stat().st_size, f"{cmd.where}: background `{cmd.text}` printed nothing"

    def stop(self, number: int, cmd: Command | None = None) -> None:
        where = cmd.where if cmd else shown(self.page)
        assert number in self.jobs, f"{where}: there is no job %{number}"
        proc, started, log = self.jobs.pop(number)
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            rc = proc.wait(timeout=JOB_STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            pytest.fail(f"{started.where}: `{started.text}` did not stop on SIGTERM")
        assert rc == 0, (f"{started.where}: `{started.text}` exited {rc} when stopped\n"
                         f"{log.read_text(errors='replace')[-3000:]}")

    def close(self) -> None:
        for number in sorted(self.jobs):
            self.stop(number)

    def kill_all(self) -> None:
        for proc, _, _ in self.jobs.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()

    def job_logs(self) -> str:
        return "\n".join(f"--- job %{n} `{c.text}`\n{log.read_text(errors='replace')[-2000:]}"
                         for n, (_, c, log) in self.jobs.items())


ALL_BLOCKS = {page: blocks(page) for page in PAGES}
RUN_PAGES = [p for p, bs in ALL_BLOCKS.items() if any(b.runs for b in bs)]


@pytest.mark.parametrize("page", RUN_PAGES, ids=shown)
def test_the_page_s_commands_run(page: Path, tmp_path: Path) -> None:
    runner = Page(page, tmp_path)
    try:
        for block in ALL_BLOCKS[page]:
            named = block.file()
            if named:
                (tmp_path / named[0]).write_text(named[1], encoding="utf-8")
            if block.runs:
                runner.output = []
                for cmd in block.commands():
                    runner.run(cmd)
            if block.markers == ["output"]:
                printed = [" ".join(line.split()) for line in runner.output]
                missing = [f"{shown(page)}:{n}: {text.strip()}" for n, text in block.lines
                           if text.strip() != "..." and not any(
                               printed_as(text).fullmatch(line) for line in printed)]
                assert not missing, "not printed by the block before:\n" + "\n".join(missing)
        runner.close()
    finally:
        runner.kill_all()


def test_every_shell_block_is_run_or_says_why_not() -> None:
    wrong = [f"{shown(b.page)}:{b.line}: ```{b.lang} {' '.join(b.markers)}"
             for bs in ALL_BLOCKS.values() for b in bs
             if (b.is_shell and not set(b.markers) <= CHECK_ONLY)
             or (not b.is_shell and b.markers not in ([], ["output"]))]
    assert not wrong, f"unknown markers (known: {sorted(CHECK_ONLY)}):\n" + "\n".join(wrong)
    assert sum(b.runs for bs in ALL_BLOCKS.values() for b in bs) >= 8, "too few blocks run"


def test_commands_not_run_exist_with_their_flags() -> None:
    problems: list[str] = []
    for bs in ALL_BLOCKS.values():
        for b in bs:
            if b.is_shell:
                for cmd in b.commands():
                    problems += check_command(cmd.text, cmd.where)
    for page in PAGES:
        prose = prose_of(page)
        for m in GCS_SPAN.finditer(prose):
            n = prose.count("\n", 0, m.start()) + 1
            problems += check_command(" ".join(m.group(1).split()),
                                      f"{shown(page)}:{n}")
    assert not problems, "\n".join(problems)


def test_every_command_named_has_its_help() -> None:
    named = set()
    for page in PAGES:
        named |= set(re.findall(r"`gcs ([a-z]+)", prose_of(page)))
        for b in ALL_BLOCKS[page]:
            if b.is_shell:
                named |= {sub for c in b.commands() for sub, _ in gcs_calls(c.text)}
    assert named - {"--help"} <= commands_listed(), sorted(named - commands_listed())
    for sub in sorted(named):
        assert gcs_help(sub).startswith(f"usage: gcs {sub}"), sub
    assert {"record", "pilot", "revise", "plan", "fly", "sim", "demo"} <= named


def test_the_runner_fails_on_a_wrong_exit_status_and_a_missing_job(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text("```sh\nsh -c 'exit 3'   # exit 3\nsh -c 'exit 3'\n```\n\n"
                    "```sh\nkill %1\n```\n", encoding="utf-8")
    first, second = blocks(page)
    ok, wrong = first.commands()
    (tmp_path / "run").mkdir()
    runner = Page(ROOT / "README.md", tmp_path / "run")
    runner.run(ok)
    with pytest.raises(AssertionError, match="exited 3, the docs say 0"):
        runner.run(wrong)
    with pytest.raises(AssertionError, match="no job %1"):
        runner.run(second.commands()[0])
