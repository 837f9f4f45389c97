"""The plan report: ``report.json`` (what was planned and why) and ``report.png`` (a picture).

``report_dict`` is pure; ``report_png`` renders with matplotlib's Agg backend to bytes.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from gcs.core.trajectory import Trajectory, enu_to_geodetic
from gcs.deconflict.detect import ConflictWindow, Detection, PairSeparation
from gcs.deconflict.result import PlanResult

if TYPE_CHECKING:  # matplotlib loads when a picture is drawn, not on import
    from matplotlib.axes import Axes
    from matplotlib.colors import Colormap

REPORT_FORMAT = "gcs-plan"
REPORT_VERSION = 1


def _f(v: float, nd: int = 3) -> float | None:
    v = float(v)
    return None if not math.isfinite(v) else round(v, nd)


def _ground(w: ConflictWindow, span_s: tuple[float, float]) -> str | None:
    """Where a window touches the plan's ends: vehicles still (or already) on their pads."""
    if w.start_s <= span_s[0] + 1e-9:
        return "before departure"
    if w.end_s >= span_s[1] - 1e-9:
        return "after the plan ends"
    return None


def pair_entry(p: PairSeparation, names: Sequence[str],
               span_s: tuple[float, float] = (math.nan, math.nan)) -> dict:
    """JSON form of one pair's exact separations and conflict windows."""
    return {
        "vehicles": [names[p.i], names[p.j]],
        "min_horizontal_m": _f(p.min_horizontal_m), "t_min_horizontal_s": _f(p.t_min_horizontal_s),
        "min_vertical_m": _f(p.min_vertical_m), "t_min_vertical_s": _f(p.t_min_vertical_s),
        "min_distance_m": _f(p.min_distance_m), "t_min_distance_s": _f(p.t_min_distance_s),
        "conflict_windows": [
            {"start_s": _f(w.start_s), "end_s": _f(w.end_s), "min_distance_m": _f(w.min_distance_m),
             "t_min_s": _f(w.t_min_s), "min_horizontal_m": _f(w.min_horizontal_m),
             "touches": _ground(w, span_s)}
            for w in p.windows
        ],
    }


def conflict_lines(det: Detection) -> list[str]:
    """One human line per remaining conflict window: pair, window, closest distance."""
    out = []
    for p in det.conflicts:
        for w in p.windows:
            where = _ground(w, det.span_s)
            note = {"before departure": " — pads closer than the protected volume",
                    "after the plan ends": " — still this close when the plan ends "
                    "(landing spots)"}.get(where or "", "")
            out.append(f"{det.names[p.i]} / {det.names[p.j]}: t = {w.start_s:.2f} .. "
                       f"{w.end_s:.2f} s, closest {w.min_distance_m:.2f} m "
                       f"(horizontal {w.min_horizontal_m:.2f} m) at t = {w.t_min_s:.2f} s{note}")
    return out


def report_dict(result: PlanResult, *, inputs: Sequence[dict], parameters: dict,
                missions: Sequence[dict], warnings: Sequence[str] = ()) -> dict:
    """The content of ``report.json``.

    Parameters
    ----------
    result : PlanResult
    inputs : sequence of dict
        Per vehicle: where it came from and what revision did (``path``, ``points_in``, ...).
    parameters : dict
        Everything the run was given (merged over the planner's own parameters).
    missions : sequence of dict
        Per vehicle: mission summary (items, start_seq, takeoff_alt_m, warnings).
    warnings : sequence of str
        Everything the user should look at, one line each (inputs, then missions).
    """
    names = [tr.name for tr in result.tracks]
    origin = result.tracks[0].origin
    vehicles = []
    for n, (orig, tr) in enumerate(zip(result.original, result.tracks, strict=True)):
        ins = [s for s in result.inserted if s.vehicle == n]
        lat, lon, alt = enu_to_geodetic(np.array([s.enu_m for s in ins]).reshape(-1, 3), origin)
        vehicles.append({
            "name": tr.name,
            "priority": result.rank[n],
            "input": dict(inputs[n]) if n < len(inputs) else {},
            "points_planned": len(tr),
            "start_s": _f(tr.start_s), "end_s": _f(tr.end_s),
            "files": {"trajectory": f"{tr.name}.trajectory.csv", "plan": f"{tr.name}.plan",
                      "waypoints": f"{tr.name}.waypoints"},
            "changes": {
                "inserted_points": [
                    {"t_s": _f(s.t_s), "lat_deg": _f(la, 9), "lon_deg": _f(lo, 9),
                     "alt_m": _f(al), "enu_m": [_f(x) for x in s.enu_m], "role": s.role,
                     "avoids": names[s.against] if s.against >= 0 else None}
                    for s, la, lo, al in zip(ins, lat, lon, alt, strict=True)
                ],
                "detours": [
                    {"avoids": names[m.against], "source": m.source, "t_m_s": _f(m.t_m_s),
                     "avoidance_point_enu_m": [_f(x) for x in tr.position_at(m.t_cpa_s)],
                     "t_cpa_s": _f(m.t_cpa_s), "predicted_miss_m": _f(m.miss_m),
                     "window_s": [_f(m.window_s[0]), _f(m.window_s[1])],
                     "displacement_m": [_f(x) for x in m.displacement_m],
                     "gave_way_for_higher_priority_failure": m.swapped}
                    for m in result.manoeuvres if m.vehicle == n and m.kind == "detour"
                ],
                "time_shifts": [
                    {"avoids": names[m.against], "source": m.source, "at_s": _f(m.window_s[0]),
                     "delay_s": _f(m.delay_s), "gave_way_for_higher_priority_failure": m.swapped}
                    for m in result.manoeuvres if m.vehicle == n and m.kind == "delay"
                ],
                "total_delay_s": _f(tr.end_s - orig.end_s),
            },
            "mission": dict(missions[n]) if n < len(missions) else {},
        })
    after = result.after
    return {
        "format": REPORT_FORMAT,
        "version": REPORT_VERSION,
        "origin": {"lat_deg": origin.lat_deg, "lon_deg": origin.lon_deg, "alt_m": origin.alt_m},
        "clock": "t_s is seconds on the fleet's shared clock; t = 0 is the common start",
        "vehicles": vehicles,
        "parameters": {**result.parameters, **parameters},
        "conflicts_before": [pair_entry(p, names, result.before.span_s)
                             for p in result.before.conflicts],
        "separations_after": [pair_entry(p, names, after.span_s) for p in after.pairs],
        "conflicts_after": [pair_entry(p, names, after.span_s) for p in after.conflicts],
        "sweeps": result.sweeps,
        "hit_iteration_cap": result.hit_cap,
        "conflict_free": result.conflict_free,
        "warnings": list(warnings),
        "verdict": "conflict-free" if result.conflict_free else "conflicts remain",
        **result.details(),
    }


# ---- picture -------------------------------------------------------------------------------


def closest_coaltitude_separation(tracks: Sequence[Trajectory], t_s: np.ndarray,
                                  separation_v_m: float, *,
                                  within_m: float = math.inf) -> np.ndarray:
    """Per time: smallest horizontal distance (m) among pairs closer than V vertically (NaN if
    no pair is): below H means a conflict at that instant.

    ``within_m``: only distances up to this count (NaN where no co-altitude pair is that
    close): each stretch of time then looks only at the pairs whose boxes over it come that
    close, so a large fleet costs its near pairs, not all N² of them.
    """
    pos = np.stack([tr.position_at(t_s) for tr in tracks], axis=1)  # (T, N, 3)
    n = pos.shape[1]
    out = np.full(t_s.size, np.inf)
    step = 64 if math.isfinite(within_m) else t_s.size
    for a in range(0, t_s.size, step):
        p = pos[a:a + step]
        i, j = _near_pairs(p, within_m, separation_v_m) if math.isfinite(within_m) \
            else np.triu_indices(n, 1)
        chunk = max(1, 2_000_000 // max(1, i.size))
        for b in range(0, p.shape[0], chunk):
            e = min(b + chunk, p.shape[0])
            d = p[b:e, j] - p[b:e, i]
            dh = np.hypot(d[..., 0], d[..., 1])
            dh = np.where((np.abs(d[..., 2]) < separation_v_m) & (dh <= within_m), dh, np.inf)
            out[a + b:a + e] = dh.min(axis=1, initial=np.inf)
    return np.where(np.isfinite(out), out, np.nan)


def _near_pairs(p: np.ndarray, within_m: float, separation_v_m: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (i < j) whose bounding boxes over the positions ``p`` (T, N, 3) come within
    ``within_m`` horizontally (each axis) and ``separation_v_m`` vertically."""
    lo, hi = p.min(axis=0), p.max(axis=0)
    gap = np.maximum(lo[:, None, :] - hi[None, :, :], lo[None, :, :] - hi[:, None, :])
    near = (gap[..., 0] <= within_m) & (gap[..., 1] <= within_m) & (gap[..., 2] < separation_v_m)
    i, j = np.nonzero(np.triu(near, 1))
    return i, j


def _plot_tracks(ax_xy: Axes, ax_z: Axes, result: PlanResult, colours: Colormap) -> None:
    """Original (dashed) and planned (solid) tracks, avoidance points and delays: one
    collection per kind of line, whatever the fleet's size."""
    from matplotlib.collections import LineCollection

    orig, plan = result.original, result.tracks
    col = [colours(n % 10) for n in range(len(plan))]
    for ax, xy in ((ax_xy, lambda tr: tr.enu_m[:, :2]),
                   (ax_z, lambda tr: np.column_stack([tr.t_s, tr.enu_m[:, 2]]))):
        ax.add_collection(LineCollection([xy(a) for a in orig], colors=col, linestyles="--",
                                         linewidths=1, alpha=0.6))
        ax.add_collection(LineCollection([xy(b) for b in plan], colors=col, linewidths=1.8))
        ax.autoscale_view()
    if len(plan) <= 10:
        for b, c in zip(plan, col, strict=True):  # legend entries
            ax_xy.plot([], [], "-", color=c, lw=1.8, label=b.name)
            ax_z.plot([], [], "-", color=c, lw=1.8, label=b.name)
    pads = np.array([b.enu_m[0, :2] for b in plan]).reshape(-1, 2)
    ax_xy.scatter(pads[:, 0], pads[:, 1], marker="^", c=col, s=64, zorder=3)
    det_m = [m for m in result.manoeuvres if m.kind == "detour"]
    if det_m:
        p = np.array([plan[m.vehicle].position_at(m.t_cpa_s) for m in det_m])
        ax_xy.plot(p[:, 0], p[:, 1], "o", mfc="none", mec="k", ms=10, mew=1.5,
                   label="avoidance point (t'_m + t'')")
        ax_z.plot([m.t_cpa_s for m in det_m], p[:, 2], "o", mfc="none", mec="k", ms=10, mew=1.5)
    bars = [[(m.window_s[0], z), (m.window_s[1], z)] for m in result.manoeuvres
            if m.kind == "delay" for z in [plan[m.vehicle].position_at(m.window_s[0])[2]]]
    if bars:
        ax_z.add_collection(LineCollection(bars, colors="k", linewidths=4, alpha=0.5,
                                           capstyle="butt"))


def _plot_conflicts(ax_xy: Axes, ax_z: Axes, result: PlanResult) -> None:
    """Closest points of the conflicts before planning (red) and remaining (black)."""
    from matplotlib.collections import PolyCollection

    for det, tracks, mark, lab in ((result.before, result.original, "X",
                                    "conflict before planning"),
                                   (result.after, result.tracks, "P", "conflict remaining")):
        colour = "red" if mark == "X" else "black"
        wins = [(pr, w) for pr in det.conflicts for w in pr.windows]
        if not wins:
            continue
        at = np.array([(w.t_min_s, *tracks[k].position_at(w.t_min_s)) for pr, w in wins
                       for k in (pr.i, pr.j)])
        ax_xy.plot(at[:, 1], at[:, 2], mark, color=colour, ms=11, ls="none", label=lab)
        ax_z.plot(at[:, 0], at[:, 3], mark, color=colour, ms=11, ls="none")
        spans = [[(w.start_s, 0), (w.end_s, 0), (w.end_s, 1), (w.start_s, 1)] for _, w in wins]
        ax_z.add_collection(PolyCollection(spans, facecolors=colour, alpha=0.12,
                                           edgecolors="none",
                                           transform=ax_z.get_xaxis_transform()))


def _plot_separation(ax_s: Axes, result: PlanResult, h_m: float, v_m: float) -> None:
    """Horizontal separation of the closest co-altitude pair over time, against H."""
    orig, plan = result.original, result.tracks
    t0 = min(tr.start_s for tr in orig + plan)
    t1 = max(tr.end_s for tr in orig + plan)
    ts = np.linspace(t0, t1, int(min(6000, max(200, (t1 - t0) * 20))))
    cap = max(8 * h_m, 50.0)  # the panel's height: farther pairs are off it
    if len(plan) >= 2:
        so = closest_coaltitude_separation(orig, ts, v_m, within_m=cap)
        sp = closest_coaltitude_separation(plan, ts, v_m, within_m=cap)
        ax_s.plot(ts, so, "--", color="grey", lw=1.2, label="original")
        ax_s.plot(ts, sp, "-", color="tab:blue", lw=1.8, label="planned")
        ax_s.fill_between(ts, 0, h_m, where=np.nan_to_num(sp, nan=np.inf) < h_m, color="black",
                          alpha=0.25, label="planned conflict")
        ax_s.fill_between(ts, 0, h_m, where=np.nan_to_num(so, nan=np.inf) < h_m, color="red",
                          alpha=0.12, label="original conflict")
        top = np.nanmax(np.concatenate([so, sp, [h_m * 3]]))
        ax_s.set_ylim(0, min(top * 1.05, cap))
    ax_s.axhline(h_m, color="red", lw=1.5, label=f"H = {h_m:g} m")
    ax_s.set_xlabel("time on the shared clock (s)")
    ax_s.set_ylabel("horizontal separation (m)")
    ax_s.set_title(f"Closest pair within V = {v_m:g} m vertically (gaps: none within "
                   f"{cap:g} m)")
    ax_s.grid(alpha=0.3)
    ax_s.legend(loc="best", fontsize=9, framealpha=0.9)


def report_png(result: PlanResult) -> bytes:
    """The report picture: plan view, altitude over time, closest co-altitude pair vs H.

    Drawn on a bare :class:`matplotlib.figure.Figure` with the Agg canvas (pyplot, its
    backends and its figure manager are not loaded), the tracks as line collections.
    """
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    h_m = result.parameters["separation_h_m"]
    v_m = result.parameters["separation_v_m"]
    few = len(result.tracks) <= 10
    fig = Figure(figsize=(15, 9.5), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, 2, width_ratios=[1.05, 1], height_ratios=[1, 1])
    ax_xy = fig.add_subplot(gs[:, 0])
    ax_z = fig.add_subplot(gs[0, 1])
    ax_s = fig.add_subplot(gs[1, 1])
    _plot_tracks(ax_xy, ax_z, result, colormaps["tab10"])
    _plot_conflicts(ax_xy, ax_z, result)
    ax_xy.set_xlabel("east (m)")
    ax_xy.set_ylabel("north (m)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.grid(alpha=0.3)
    ax_xy.set_title("Plan view: planned (solid), original (dashed), start ▲")
    if ax_xy.get_legend_handles_labels()[0]:
        ax_xy.legend(loc="best" if few else "upper right", fontsize=9)
    ax_z.set_xlabel("time on the shared clock (s)")
    ax_z.set_ylabel("altitude above origin (m)")
    ax_z.set_title("Altitude over time (shaded: conflict windows; bar: delay)")
    ax_z.grid(alpha=0.3)
    if few:
        ax_z.legend(loc="best", fontsize=9)
    _plot_separation(ax_s, result, h_m, v_m)
    verdict = "conflict-free (exact check)" if result.conflict_free else (
        f"{sum(len(p.windows) for p in result.after.conflicts)} conflict window(s) remain")
    fig.suptitle(f"gcs plan: {len(result.tracks)} vehicles, H = {h_m:g} m, V = {v_m:g} m — "
                 f"{verdict}", fontsize=14)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
