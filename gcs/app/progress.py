"""Progress of a long ``gcs plan`` on stderr: the stage, vehicles done, the time left.

On a terminal one line redrawn in place (a bar); otherwise (a log, a pipe) plain lines, at most
one every few seconds per stage, so a CI log stays short. Hand-written: a few lines of
``\\r`` and a rate, where a progress library would be a dependency for one line.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from gcs.core.stages import StageWatcher

#: Least time between two plain progress lines of one stage (s).
PLAIN_EVERY_S = 5.0
#: Least time between two redraws of the terminal bar (s).
BAR_EVERY_S = 0.1
BAR_WIDTH = 24


def eta_s(elapsed_s: float, done: int, total: int) -> float | None:
    """Time left (s) at the rate so far, None before the first item."""
    if done <= 0 or total <= 0:
        return None
    return elapsed_s / done * max(total - done, 0)


def progress_line(name: str, done: int, total: int | None, elapsed_s: float, *,
                  bar: bool) -> str:
    """``plan  [#####.....]  12/50 vehicles  6 s, ~19 s left`` (without the bar: plain)."""
    if not total:
        return f"{name}: {elapsed_s:.0f} s"
    left = eta_s(elapsed_s, done, total)
    eta = "" if left is None else f", ~{left:.0f} s left"
    head = name
    if bar:
        full = round(BAR_WIDTH * min(done / total, 1.0))
        head = f"{name:<7} [{'#' * full}{'.' * (BAR_WIDTH - full)}]"
    return f"{head} {done}/{total} vehicles, {elapsed_s:.0f} s{eta}"


class Progress(StageWatcher):
    """Shows each stage with a count (``stage(..., total=n)``) as it advances.

    Parameters
    ----------
    stream : text stream
        Where to write (stderr).
    tty : bool, optional
        Redraw one line in place (default: whether ``stream`` is a terminal).
    """

    def __init__(self, stream: TextIO = sys.stderr, *, tty: bool | None = None) -> None:
        super().__init__()
        self.stream = stream
        self.tty = stream.isatty() if tty is None else tty
        self._t0: dict[str, float] = {}
        self._total: dict[str, int | None] = {}
        self._shown = 0.0
        self._drawn = False

    def started(self, name: str, total: int | None) -> None:
        now = time.perf_counter()
        self._t0[name], self._total[name] = now, total
        self._shown = now

    def advanced(self, name: str, done: int) -> None:
        total = self._total.get(name)
        now = time.perf_counter()
        every = BAR_EVERY_S if self.tty else PLAIN_EVERY_S
        if now - self._shown < every and done != total:
            return
        self._shown = now
        line = progress_line(name, done, total, now - self._t0[name], bar=self.tty)
        if self.tty:
            self.stream.write(f"\r{line}\x1b[K")
            self._drawn = True
        elif done != total:
            self.stream.write(line + "\n")
        self.stream.flush()

    def ended(self, name: str) -> None:
        if self._drawn:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._drawn = False



def timing_lines(watcher: StageWatcher) -> list[str]:
    """One line per stage, in the order they first ran: ``timing: NAME  WALL s wall  CPU s cpu``."""
    return [f"timing: {st.name:<8} {st.wall_s:8.3f} s wall {st.cpu_s:8.3f} s cpu"
            for st in watcher.times.values()]
