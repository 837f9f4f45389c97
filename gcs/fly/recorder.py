"""Record live flights: each vehicle's position to ``DIR/NAME.csv`` and its raw MAVLink to a tlog.

Stage 1 of the pipeline, on the flying side (it needs live links; :mod:`gcs.record` reads the
files it writes). For every vehicle of a :class:`~gcs.fly.fleet.Fleet`, the recorder
opens ``NAME.csv`` when the vehicle arms and appends one ``t_s,lat_deg,lon_deg,alt_m`` row per
position update (the telemetry rate), ``t_s`` in vehicle seconds since arming, flushing every row
so a crash or Ctrl-C loses nothing already received. The recording of a vehicle stops when it is
back on the ground and disarmed (or its link is gone and the fleet closes). The ``.tlog`` holds
every MAVLink message the vehicle sent, each as an 8-byte big-endian microsecond UNIX timestamp
and the raw message bytes (what QGroundControl and pymavlink read), fed by MAVSDK forwarding.
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import struct
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TextIO

from gcs.errors import InputError
from gcs.link import VehicleState

log = logging.getLogger(__name__)

CSV_HEADER = "t_s,lat_deg,lon_deg,alt_m\n"


class TlogSplitter:
    """Split forwarded datagrams into per-system-id ``.tlog`` files."""

    def __init__(self, paths_by_sysid: dict[int, Path]):
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink.dialects.v20 import common as mavlink2

        self._parser = mavlink2.MAVLink(None)
        self._parser.robust_parsing = True
        self._files = {sid: open(p, "ab") for sid, p in paths_by_sysid.items()}
        self._last_flush = time.monotonic()
        self.messages = 0

    def feed(self, data: bytes) -> None:
        try:
            msgs = self._parser.parse_buffer(data) or []
        except Exception:  # a corrupt datagram: skip it, keep the log going
            return
        stamp = struct.pack(">Q", int(time.time() * 1e6))
        for m in msgs:
            f = self._files.get(m.get_srcSystem())
            if f is None or m.get_type() == "BAD_DATA":
                continue
            f.write(stamp + bytes(m.get_msgbuf()))
            self.messages += 1
        now = time.monotonic()
        if now - self._last_flush > 0.5:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        for f in self._files.values():
            f.flush()

    def close(self) -> None:
        for f in self._files.values():
            f.close()
        self._files.clear()


class TrackRecorder:
    """Writes one vehicle's CSV from its position updates (see module docstring)."""

    def __init__(self, link, path: Path, clock_s: Callable[[], float], *,
                 start_on: str = "arm"):
        self.link = link
        self.path = Path(path)
        self.clock_s = clock_s
        self.start_on = start_on
        self._f: TextIO | None = None
        self.t0_s = 0.0  # clock time the first row is written
        self.rows = 0
        self.done = False
        self._was_airborne = False
        self._last_t = -math.inf
        self._remove = link.telemetry.on_position(self._on_position)

    def _on_position(self, st: VehicleState) -> None:
        link = self.link
        if self.done:
            return
        started = st.armed if self.start_on == "arm" else st.in_air
        if self._f is None:
            if not started:
                return
            self._f = open(self.path, "w", encoding="utf-8")
            self._f.write(CSV_HEADER)
            self.t0_s = self.clock_s()
            link.event(f"recording to {self.path}")
        if not (math.isfinite(st.lat_deg) and math.isfinite(st.alt_amsl_m)):
            return
        t = self.clock_s() - self.t0_s
        # MAVSDK can deliver two position updates (GLOBAL_POSITION_INT and its GPS twin) in
        # one go; keep strictly increasing times with a resolution the CSV can hold.
        if t < self._last_t + 0.005:
            return
        self._last_t = t
        self._f.write(f"{t:.4f},{st.lat_deg:.9f},{st.lon_deg:.9f},{st.alt_amsl_m:.3f}\n")
        self._f.flush()  # a crash loses at most the row in flight
        self.rows += 1
        self._was_airborne = self._was_airborne or st.in_air
        if self._was_airborne and not st.in_air and not st.armed:
            self.stop()
            link.event(f"landed and disarmed: recording stopped ({self.rows} rows)")

    def stop(self) -> None:
        self.done = True
        self._remove()
        if self._f is not None:
            self._f.close()
            self._f = None


class Recording:
    """Recording of a whole fleet: CSV per vehicle plus tlog per vehicle.

    Use: ``rec = Recording(out_dir)``; open the fleet with ``raw_sink=rec.raw_sink``; then
    ``await rec.run(fleet)``. Everything is closed in ``run``'s ``finally``.
    """

    def __init__(self, out_dir: str | os.PathLike, *, tlog: bool = True):
        self.out_dir = Path(out_dir)
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise InputError(f"cannot create output folder: {e}", path=out_dir) from e
        self.tlog = tlog
        self._pending: list[tuple[int, bytes]] = []
        self._splitters: dict[int, TlogSplitter] = {}
        self.recorders: list[TrackRecorder] = []

    def raw_sink(self, endpoint_index: int, data: bytes) -> None:
        sp = self._splitters.get(endpoint_index)
        if sp is not None:
            sp.feed(data)
        elif len(self._pending) < 10000:
            self._pending.append((endpoint_index, data))  # before the vehicles are known

    def attach(self, fleet, *, names: Sequence[str] | None = None,
               start_on: str = "arm") -> None:
        for k, link in enumerate(fleet.links):
            if names is not None:
                link.name = names[k]
            self.recorders.append(
                TrackRecorder(link, self.out_dir / f"{link.name}.csv", fleet.now_s,
                              start_on=start_on))
        if self.tlog:
            for ep, links in fleet.links_by_endpoint().items():
                self._splitters[ep] = TlogSplitter(
                    {link.system_id: self.out_dir / f"{link.name}.tlog" for link in links})
            for ep, data in self._pending:
                if ep in self._splitters:
                    self._splitters[ep].feed(data)
            self._pending.clear()

    async def run(self, fleet, *, timeout_s: float | None = None,
                  until: Callable[[], bool] | None = None,
                  progress: Callable[[str], None] | None = None) -> list[Path]:
        """Record until every vehicle has flown and landed, ``until()`` is true, or timeout."""
        say = progress or (lambda text: None)
        if not self.recorders:
            self.attach(fleet)
        loop = asyncio.get_running_loop()
        try:
            async with asyncio.timeout(timeout_s):
                last = -math.inf
                while not all(r.done for r in self.recorders):
                    if until is not None and until():
                        break
                    await asyncio.sleep(0.1)
                    if loop.time() - last > 2.0:
                        last = loop.time()
                        say("recording: " + ", ".join(
                            f"{r.link.name} {'done' if r.done else 'rec' if r._f else 'wait'}"
                            f" {r.rows} rows" for r in self.recorders))
        except TimeoutError:
            log.info("recording: timeout after %s s", timeout_s)
        finally:
            self.close()
        return [r.path for r in self.recorders if r.rows > 0]

    def close(self) -> None:
        for r in self.recorders:
            r.stop()
        for sp in self._splitters.values():
            sp.close()
