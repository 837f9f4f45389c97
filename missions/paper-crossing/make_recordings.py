"""Make the recorded flights of the paper-crossing example (deterministic: same files each run).

Two quadcopters take off from pads 14 m apart and fly west for about ten seconds. ``uav1`` flies
straight along north = 50 m at 10 m/s; ``uav2`` weaves across that line, crossing it at east = 65 m
(t = 3.5 s) and east = 35 m (t = 6.5 s), as in the paper's experiment, at almost the same height.
The recordings are what a 10 Hz GPS log of those flights looks like (white noise, a slow bias and
the odd single-sample spike, from ``gcs.record.synthetic.noisy_recording``), written as
``t_s,lat_deg,lon_deg,alt_m`` with altitudes AMSL.

Usage: ``.venv/bin/python missions/paper-crossing/make_recordings.py``
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gcs.core.trackcsv import write_track_csv
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.record.synthetic import noisy_recording

HERE = Path(__file__).resolve().parent
#: A field near Daejeon; the ground is 60 m AMSL. East/north/up metres below are about it.
FIELD = GeodeticOrigin(36.3725, 127.3620, 60.0)
RATE_HZ = 10.0
SEED = 20190  # fixed: the committed recordings are reproducible

#: (t_s, east_m, north_m, up_m) of each true flight; straight lines between them.
TRUTH = {
    "uav1": [(0.0, 100, 50, 0.0), (2.0, 80, 50, 5.5), (10.0, 0, 50, 6.4), (12.5, 0, 50, 0.0)],
    "uav2": [(0.0, 100, 36, 0.0), (2.0, 80, 44, 5.5), (3.5, 65, 50, 6.8), (5.0, 50, 58, 6.8),
             (6.5, 35, 50, 6.8), (9.0, 10, 40, 6.8), (10.0, 0, 36, 6.0), (12.5, 0, 36, 0.0)],
}


def truth_track(name: str) -> Trajectory:
    """The noise-free flight, sampled at ``RATE_HZ``."""
    pts = np.array(TRUTH[name], dtype=float)
    t = np.arange(0.0, pts[-1, 0] + 1e-9, 1.0 / RATE_HZ)
    enu = np.stack([np.interp(t, pts[:, 0], pts[:, k]) for k in (1, 2, 3)], axis=1)
    return Trajectory(t, enu, FIELD, name)


def main() -> None:
    rng = np.random.default_rng(SEED)
    for name in TRUTH:
        rec = noisy_recording(truth_track(name), gps_noise_m=0.4, spike_fraction=0.01, rng=rng)
        path = write_track_csv(HERE / f"{name}.csv", rec)
        print(f"wrote {path} ({len(rec)} samples)")


if __name__ == "__main__":
    main()
