"""Clocks that the simulator and the flight logic share, and virtual time for tests.

Everything in gcs that waits or stamps does it through the running event loop's clock
(``loop.time()``, ``asyncio.sleep``, ``asyncio.timeout``) or through a :class:`Clock`.
That single choice is what lets a whole flight — simulated vehicles, fleet, monitor — run in
*virtual time* in one process: :class:`VirtualTimeLoop` is an asyncio loop whose clock jumps
straight to the next timer whenever nothing is ready, so a 60 s flight takes milliseconds and
is the same every run.

Virtual time is only sound when every event comes from inside the loop (in-process links,
the simulator stepping on timers). Real sockets are still polled, but the clock does not wait
for them: use the ordinary loop for real-UDP or MAVSDK tests.

:class:`Clock` is the small interface for "plan time": seconds since some start, and a way to
wait for a number of those seconds. :class:`LoopClock` is the loop's clock, optionally scaled
(a simulator running ``speedup`` times faster than the wall clock).
"""

from __future__ import annotations

import asyncio
import selectors
from collections.abc import Callable, Coroutine
from typing import Any, Protocol, TypeVar

T = TypeVar("T")


class Clock(Protocol):
    """Seconds on some time line, and waiting on it."""

    def now_s(self) -> float:
        """Seconds since this clock's zero."""
        ...

    async def sleep(self, duration_s: float) -> None:
        """Wait ``duration_s`` seconds of this clock."""
        ...


class LoopClock:
    """The running loop's clock, scaled: ``now_s = (loop.time() - start) * scale``.

    Parameters
    ----------
    scale : float
        Clock seconds per loop second (a simulator's ``speedup``), > 0.
    """

    def __init__(self, scale: float = 1.0) -> None:
        if not scale > 0:
            raise ValueError(f"clock scale must be > 0, got {scale}")
        self.scale = float(scale)
        self._zero = asyncio.get_running_loop().time()

    def now_s(self) -> float:
        return (asyncio.get_running_loop().time() - self._zero) * self.scale

    def to_loop_s(self, duration_s: float) -> float:
        """Loop seconds that ``duration_s`` clock seconds take."""
        return duration_s / self.scale

    async def sleep(self, duration_s: float) -> None:
        await asyncio.sleep(max(0.0, duration_s) / self.scale)


class _JumpingSelector(selectors.DefaultSelector):
    """Polls for real I/O without blocking, and moves virtual time on instead of waiting."""

    def __init__(self) -> None:
        super().__init__()
        self.loop: VirtualTimeLoop | None = None

    def select(self, timeout: float | None = None):
        ready = super().select(0)
        if ready or timeout == 0 or self.loop is None:
            return ready
        if timeout is None:
            # Nothing scheduled at all: only another thread can wake the loop.
            return super().select(None)
        self.loop._now_s += timeout
        return []


class VirtualTimeLoop(asyncio.SelectorEventLoop):
    """An asyncio loop on virtual time: it never sleeps, it jumps to the next timer.

    ``loop.time()`` starts at ``start_s`` and advances only when every task waits on a timer;
    ``asyncio.sleep``, ``asyncio.timeout`` and ``call_later`` all follow it.
    """

    def __init__(self, start_s: float = 0.0) -> None:
        selector = _JumpingSelector()
        super().__init__(selector)
        selector.loop = self
        self._now_s = float(start_s)

    def time(self) -> float:
        return self._now_s


def run_virtual(main: Callable[[], Coroutine[Any, Any, T]] | Coroutine[Any, Any, T], *,
                start_s: float = 0.0) -> T:
    """Run a coroutine (or a coroutine function) to completion on a :class:`VirtualTimeLoop`."""
    with asyncio.Runner(loop_factory=lambda: VirtualTimeLoop(start_s)) as runner:
        coro = main() if callable(main) else main
        return runner.run(coro)
