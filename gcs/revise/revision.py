"""Stage 2 as one call: spike removal, zero-phase smoothing, then 3D Douglas-Peucker."""

from __future__ import annotations

from dataclasses import dataclass

from gcs.core.trajectory import Trajectory
from gcs.errors import InputError
from gcs.revise.outliers import find_outliers
from gcs.revise.simplify import Mode, check_parameters, deviations_m, douglas_peucker
from gcs.revise.smoothing import smooth


@dataclass(frozen=True, eq=False)
class Revision:
    """The result of :func:`revise`.

    Attributes
    ----------
    track : Trajectory
        The revised track: a subset of the smoothed samples (same times, origin and name).
    points_in : int
        Samples in the recorded track.
    points_out : int
        Points in the revised track.
    outliers_removed : int
        Samples dropped as spikes before smoothing.
    max_deviation_m : float
        Largest 3D distance, m, between the revised and the smoothed track at the smoothed
        track's sample times (``"sed"``), or from a smoothed sample to the revised segment that
        replaced it (``"spatial"``). At most the tolerance when one 3D tolerance is used.
    smoothed : Trajectory
        The recorded track without its outliers, smoothed: what Douglas-Peucker simplified.
    """

    track: Trajectory
    points_in: int
    points_out: int
    outliers_removed: int
    max_deviation_m: float
    smoothed: Trajectory

    @property
    def reduction(self) -> float:
        """``points_in / points_out``."""
        return self.points_in / self.points_out


def revise(
    track: Trajectory,
    *,
    tolerance_m: float = 1.0,
    tolerance_v_m: float | None = None,
    mode: Mode = "sed",
    smooth_window_s: float = 3.0,
    min_spike_m: float = 5.0,
    max_accel_m_s2: float = 20.0,
) -> Revision:
    """Revise a recorded track: drop spikes, smooth without delay, simplify with Douglas-Peucker.

    Parameters
    ----------
    track : Trajectory
        The recorded track.
    tolerance_m : float
        Douglas-Peucker tolerance, m: 3D, or horizontal when ``tolerance_v_m`` is given.
    tolerance_v_m : float, optional
        Separate vertical tolerance, m.
    mode : {"sed", "spatial"}
        ``"sed"`` (default): time-synchronised distance, the result stays within the tolerance
        of the smoothed track at every sample time. ``"spatial"``: plain 3D point-to-segment.
    smooth_window_s : float
        Savitzky-Golay window, s (0: no smoothing).
    min_spike_m : float
        Smallest gap from the neighbours' line that counts as a spike, m.
    max_accel_m_s2 : float
        Largest real acceleration of the vehicle, m/s^2 (spikes need more).

    Returns
    -------
    Revision

    Raises
    ------
    InputError
        For a tolerance that is not a positive number of metres or an unknown mode.
    """
    try:
        check_parameters(tolerance_m, tolerance_v_m, mode)
    except ValueError as e:
        raise InputError(str(e)) from None
    n_in = len(track)
    out = find_outliers(
        track.t_s, track.enu_m, min_spike_m=min_spike_m, max_accel_m_s2=max_accel_m_s2
    )
    t = track.t_s[~out]
    p = smooth(track.t_s, track.enu_m, window_s=smooth_window_s, drop=out)
    kept = douglas_peucker(t, p, tolerance_m=tolerance_m, tolerance_v_m=tolerance_v_m, mode=mode)
    dev = deviations_m(t, p, kept, mode=mode)
    smoothed = track.replace(t_s=t, enu_m=p)
    revised = track.replace(t_s=t[kept], enu_m=p[kept])
    return Revision(
        track=revised,
        points_in=n_in,
        points_out=len(kept),
        outliers_removed=int(out.sum()),
        max_deviation_m=float(dev.max()) if dev.size else 0.0,
        smoothed=smoothed,
    )
