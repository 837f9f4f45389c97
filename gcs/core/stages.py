"""Named stages of a long computation: their wall and CPU time, and the items done in each.

A stage marks itself with ``with stage("retime", total=n):`` and counts ``advance()`` per item
(a vehicle); both cost nothing unless a caller watches with :func:`watching` and a
:class:`StageWatcher` (``gcs plan`` shows a progress line on stderr, and with ``--timings``
each stage's wall and CPU time). The watcher is held in a context variable, as a logger would be, so
the stages of the pipeline need no extra parameter to report.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import TypeVar

from gcs.errors import faults_in

T = TypeVar("T")


@dataclass
class StageTime:
    """One stage's total: wall and CPU seconds over all its entries."""

    name: str
    wall_s: float = 0.0
    cpu_s: float = 0.0


@dataclass
class StageWatcher:
    """Receives the stages as they start, advance and end; keeps their times in order.

    Subclass and override :meth:`started`, :meth:`advanced` and :meth:`ended` to show progress.
    """

    times: dict[str, StageTime] = field(default_factory=dict)
    _open: list[tuple[str, float, float]] = field(default_factory=list)

    def enter(self, name: str, total: int | None) -> None:
        self.times.setdefault(name, StageTime(name))
        self._open.append((name, time.perf_counter(), time.process_time()))
        self.started(name, total)

    def leave(self) -> None:
        name, w0, c0 = self._open.pop()
        st = self.times[name]
        st.wall_s += time.perf_counter() - w0
        st.cpu_s += time.process_time() - c0
        self.ended(name)

    def started(self, name: str, total: int | None) -> None:
        """A stage began; ``total``: how many items it will count (None: unknown)."""

    def advanced(self, name: str, done: int) -> None:
        """The innermost open stage counted ``done`` items so far."""

    def ended(self, name: str) -> None:
        """A stage ended."""

    @property
    def current(self) -> str | None:
        return self._open[-1][0] if self._open else None


_WATCHER: ContextVar[StageWatcher | None] = ContextVar("gcs_stage_watcher", default=None)
_DONE: ContextVar[int] = ContextVar("gcs_stage_done", default=0)


@contextmanager
def watching(watcher: StageWatcher) -> Iterator[StageWatcher]:
    """Send the stages run inside this block to ``watcher``."""
    token = _WATCHER.set(watcher)
    try:
        yield watcher
    finally:
        _WATCHER.reset(token)


@contextmanager
def stage(name: str, *, total: int | None = None, reads_input: bool = False) -> Iterator[None]:
    """Mark the block as stage ``name`` (items to count: ``total``). Nested stages time apart.

    A fault inside the block leaves as an :class:`~gcs.errors.InternalError` naming the stage
    (:func:`gcs.errors.faults_in`; ``reads_input``: the stage reads the user's files).
    """
    with faults_in(name, reads_input=reads_input):
        w = _WATCHER.get()
        if w is None:
            yield
            return
        done = _DONE.set(0)
        w.enter(name, total)
        try:
            yield
        finally:
            w.leave()
            _DONE.reset(done)


def advance(n: int = 1) -> None:
    """Count ``n`` items done in the innermost stage."""
    w = _WATCHER.get()
    if w is None or w.current is None:
        return
    done = _DONE.get() + n
    _DONE.set(done)
    w.advanced(w.current, done)


def counted(name: str, items: Iterable[T], *, total: int | None = None) -> Iterator[T]:
    """``items`` as stage ``name``, one :func:`advance` after each (the stage ends with them)."""
    with stage(name, total=total):
        for item in items:
            yield item
            advance()
