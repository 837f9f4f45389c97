"""In-process vehicles for the flight tests: :class:`gcs.sim.inprocess.InProcessLink`.

``SimLink`` and ``sim_links`` are the simulator's in-process link (virtual time, no sockets);
see :mod:`gcs.sim.inprocess` for what it supports.
"""

from __future__ import annotations

import numpy as np

from gcs.core.trajectory import enu_to_geodetic
from gcs.sim.inprocess import InProcessLink as SimLink
from gcs.sim.inprocess import in_process_links as sim_links

__all__ = ["SimLink", "homes_of", "sim_links"]


def homes_of(bundle) -> list[tuple[float, float, float]]:
    """Each planned vehicle's first point (its home), geodetic."""
    out = []
    for pv in bundle.vehicles:
        lat, lon, alt = enu_to_geodetic(np.asarray(pv.track.enu_m[0], float), pv.track.origin)
        out.append((float(lat), float(lon), float(alt)))
    return out
