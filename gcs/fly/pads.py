"""Where the vehicles really stand before arming: two on one pad, or one on another's pad.

A plan's separation holds from the plan's pads; two vehicles that stand closer than the
horizontal separation H to each other lift off inside each other's protected cylinder, and a
vehicle standing on another vehicle's pad (the vehicles swapped, or a simulator started with every
vehicle on one spot) flies someone else's departure. Neither is something the monitor can fix in
the air (on real PX4 SIH two vehicles started on one spot held and escaped until the deadline), so
``gcs fly`` refuses them before arming (:func:`gcs.fly.preflight.check`).

Pure numpy: positions and pads in one local ENU frame, metres.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def ground_clash(names: Sequence[str], stand_enu_m: np.ndarray, pads_enu_m: np.ndarray,
                 on_ground: np.ndarray, separation_h_m: float, *,
                 own_pads: bool = True) -> tuple[tuple[str, str], str] | None:
    """The worst clash among the vehicles on the ground: both names and one line naming them
    with the distance; None if there is none.

    Parameters
    ----------
    names : sequence of str
        Vehicle names, N.
    stand_enu_m : (N, 2 or 3) array
        Where each vehicle stands (reported position), ENU metres; only east/north are used.
    pads_enu_m : (N, 2 or 3) array
        Each vehicle's plan's first point, ENU metres.
    on_ground : (N,) bool array
        Vehicles that count (one already in the air is not standing anywhere).
    separation_h_m : float
        The plan's horizontal separation H, metres.
    own_pads : bool
        Also refuse a vehicle that stands within H of another vehicle's pad and nearer to it
        than to its own (off when the vehicles will first be taken to their pads).

    Returns
    -------
    ((str, str), str) or None
        E.g. ``(("v1", "v2"), "v1 and v2 stand 0.3 m apart on the ground (closer than the
        plan's horizontal separation, 5 m)")``.
    """
    p = np.asarray(stand_enu_m, float)[:, :2]
    pads = np.asarray(pads_enu_m, float)[:, :2]
    ground = np.asarray(on_ground, bool)
    n = len(p)
    off_diag = ~np.eye(n, dtype=bool)
    both = ground[:, None] & ground[None, :] & off_diag
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    close = both & (d < separation_h_m)
    if close.any():
        i, j = sorted(int(x) for x in np.unravel_index(np.argmin(np.where(close, d, np.inf)),
                                                        d.shape))
        return (names[i], names[j]), (
            f"{names[i]} and {names[j]} stand {d[i, j]:.1f} m apart on the ground "
            f"(closer than the plan's horizontal separation, {separation_h_m:g} m)")
    if not own_pads:
        return None
    # to_pad[i, k]: vehicle i to plan k's first point
    to_pad = np.hypot(*(p[:, None, :] - pads[None, :, :]).transpose(2, 0, 1))
    own = np.diag(to_pad)
    wrong = ground[:, None] & off_diag & (to_pad < separation_h_m) & (to_pad < own[:, None])
    if not wrong.any():
        return None
    i, k = (int(x) for x in np.unravel_index(np.argmin(np.where(wrong, to_pad, np.inf)),
                                             to_pad.shape))
    return (names[i], names[k]), (
        f"{names[i]} stands {to_pad[i, k]:.1f} m from {names[k]}'s pad (the first point of "
        f"{names[k]}'s plan) and {own[i]:.1f} m from its own: vehicles swapped? (vehicle k "
        "flies plan vehicle k)")
