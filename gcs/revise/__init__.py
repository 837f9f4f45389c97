"""Stage 2: turn a noisy recorded flight into a few timed waypoints.

``revise(track)`` removes single-sample spikes (:mod:`.outliers`), smooths without shifting time
(:mod:`.smoothing`), then simplifies with 3D Douglas-Peucker using the time-synchronised distance
(:mod:`.simplify`). Pure computation: no files, no asyncio. The ``gcs revise`` command is in
:mod:`.cli`.
"""

from gcs.revise.outliers import find_outliers
from gcs.revise.revision import Revision, revise
from gcs.revise.simplify import deviations_m, douglas_peucker
from gcs.revise.smoothing import smooth

__all__ = ["Revision", "deviations_m", "douglas_peucker", "find_outliers", "revise", "smooth"]
