"""Random crossing scenes and an independent sampled checker for the deconfliction tests
(``ORIGIN`` and ``track`` are the shared ones of :mod:`tests.tracks`, re-exported here)."""

from __future__ import annotations

import numpy as np

from gcs.deconflict.index import FixedIndex
from gcs.deconflict.search import SAFETY_M, ShiftSearch
from gcs.deconflict.shift import pieces_of
from tests.tracks import ORIGIN, track

__all__ = ["ORIGIN", "random_crossing_tracks", "sampled", "track"]


def sampled(tracks, t_s, h_m=5.0, v_m=2.0):
    """Dense-sampled reference: per pair (i, j) the inside mask and distances at ``t_s``."""
    pos = np.stack([tr.position_at(t_s) for tr in tracks], axis=1)
    out = {}
    for i in range(len(tracks)):
        for j in range(i + 1, len(tracks)):
            d = pos[:, j] - pos[:, i]
            dh = np.hypot(d[:, 0], d[:, 1])
            dz = np.abs(d[:, 2])
            out[i, j] = ((dh < h_m) & (dz < v_m), dh, dz, np.linalg.norm(d, axis=1))
    return out


def random_crossing_tracks(rng, n, *, span_m=120.0, duration_s=40.0, points=4, alt_m=10.0):
    """``n`` tracks through a common area, each taking off, crossing it, landing."""
    out = []
    for k in range(n):
        ang = rng.uniform(0, 2 * np.pi)
        start = np.array([np.cos(ang), np.sin(ang)]) * span_m / 2 + rng.normal(0, 5, 2)
        end = -start + rng.normal(0, 10, 2)
        mids = [start + (end - start) * f + rng.normal(0, 8, 2)
                for f in np.sort(rng.uniform(0.15, 0.85, points - 2))]
        xy = np.vstack([start, *mids, end])
        alt = alt_m + rng.normal(0, 1.0, len(xy))
        t_air = np.linspace(4.0, duration_s - 4.0, len(xy)) + rng.uniform(-2, 2)
        t_air = np.maximum.accumulate(t_air + np.arange(len(xy)) * 1e-3)
        t = np.concatenate([[t_air[0] - 3.0], t_air, [t_air[-1] + 3.0]])
        pts = np.column_stack([
            t,
            np.concatenate([[xy[0, 0]], xy[:, 0], [xy[-1, 0]]]),
            np.concatenate([[xy[0, 1]], xy[:, 1], [xy[-1, 1]]]),
            np.concatenate([[0.0], alt, [0.0]]),
        ])
        out.append(track(pts - [[min(0.0, t[0]), 0, 0, 0]], name=f"v{k}"))
    return out


def shift_search(fixed, h_m=7.0, v_m=3.0, tol_s=1.0, ground=None):
    """A :class:`ShiftSearch` against the flights ``fixed`` (vehicle k = the k-th), indexed as
    the planner indexes them."""
    index = FixedIndex(h_m + SAFETY_M)
    flown = {}
    for k, tr in enumerate(fixed):
        index.add(k, pieces_of(tr))
        flown[k] = tr
    return ShiftSearch(index, flown, h_m, v_m, tol_s, ground=ground)
