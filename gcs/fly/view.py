"""Live terminal view while flying, and progress lines for long waits.

On a terminal the view redraws a small table in place (per vehicle: link, mode, mission progress,
timing error, closest neighbour and distance, held or not; then the current alerts); when the
output is not a terminal (CI, a pipe) it prints one compact line per refresh instead.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from gcs.fly.separation import Level


class Progress:
    """``progress(text)`` callable printing phase/progress lines with elapsed wall time."""

    def __init__(self, stream=None, *, quiet: bool = False):
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.t0 = time.monotonic()

    def __call__(self, text: str) -> None:
        if not self.quiet:
            print(f"[{time.monotonic() - self.t0:6.1f} s] {text}", file=self.stream, flush=True)


class LiveView:
    """``on_tick(assessment, ctx)`` for :func:`gcs.fly.fly.fly_plan`."""

    def __init__(self, stream=None, *, refresh_s: float = 1.0, quiet: bool = False):
        self.stream = stream or sys.stderr
        self.refresh_s = refresh_s
        self.quiet = quiet
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = 0.0
        self._lines = 0

    def __call__(self, a, ctx) -> None:
        now = time.monotonic()
        if self.quiet or now - self._last < self.refresh_s:
            return
        self._last = now
        links, records, monitor = ctx["links"], ctx["records"], ctx["monitor"]
        nearest, dist = a.nearest()
        rows = []
        for k, link in enumerate(links):
            st = link.telemetry.state
            errs = records[k].timing_error_s
            err = f"{errs[-1][1]:+5.1f}s" if errs else "   -  "
            nb = links[nearest[k]].name if nearest[k] >= 0 else "-"
            d = f"{dist[k]:6.1f}m" if np.isfinite(dist[k]) else "     -"
            rows.append(
                f"{link.name:>10} {'up ' if st.link_alive else 'LOST'} {st.mode:<13} "
                f"item {st.mission_current:>3}/{len(ctx['missions'][k].items):<3} {err} "
                f"near {nb:>8} {d}{'  HELD' if k in monitor.held else ''}")
        alerts = a.alerts(Level.ADVISORY)[:5]
        alert_rows = [
            f"  {al.level.name:<8} {links[al.i].name}-{links[al.j].name} d={al.distance_m:.1f} m"
            f" ttlos={al.ttlos_s:.1f} s{' STALE' if al.stale else ''}" for al in alerts]
        head = f"t = {ctx['t_s']:7.1f} s   worst: {a.worst.name.lower()}"
        if self.tty:
            out = [head, *rows, *(alert_rows or ["  no alerts"])]
            if self._lines:
                self.stream.write(f"\x1b[{self._lines}F\x1b[J")
            self.stream.write("\n".join(out) + "\n")
            self.stream.flush()
            self._lines = len(out)
        else:
            summary = "; ".join(
                f"{link.name} {link.telemetry.state.mode} {records[k].timing_error_s[-1][1]:+.1f}s"
                if records[k].timing_error_s else f"{link.name} {link.telemetry.state.mode}"
                for k, link in enumerate(links))
            print(f"{head} | {summary}" + (f" | {alert_rows[0].strip()}" if alert_rows else ""),
                  file=self.stream, flush=True)
