"""The track CSV that every stage writes: ``t_s,lat_deg,lon_deg,alt_m`` (altitude AMSL).

Reading it (with validation and line numbers) lives with the other readers in ``gcs.record``.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from gcs.core.atomic import write_atomic
from gcs.core.trajectory import Trajectory

HEADER = ("t_s", "lat_deg", "lon_deg", "alt_m")


def track_csv_text(track: Trajectory) -> str:
    """The CSV text of ``track``: 1e-9 degrees (~0.1 mm) and 1 mm / 0.1 ms resolution."""
    lat, lon, alt = track.geodetic()
    buf = io.StringIO()
    buf.write(",".join(HEADER) + "\n")
    table = np.column_stack([track.t_s, lat, lon, alt])
    # Points closer in time than the written 0.1 ms would read back with a repeated time,
    # which every reader refuses: keep the last of each such run (they are < 0.1 ms apart).
    t_written = np.round(np.asarray(track.t_s) * 1e4)
    keep = np.diff(t_written, append=np.inf) > 0
    table = table[keep]
    np.savetxt(buf, table, fmt=["%.4f", "%.9f", "%.9f", "%.3f"], delimiter=",")
    return buf.getvalue()


def write_track_csv(path: str | os.PathLike, track: Trajectory) -> Path:
    """Write ``track`` to ``path`` atomically."""
    return write_atomic(path, track_csv_text(track))
