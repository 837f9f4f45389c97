"""The flight report: ``flight.json`` and ``flight.png`` from a :class:`~gcs.fly.fly.FlightResult`.

JSON: parameters (H, V), per-vehicle timing-error statistics and speed commands, per-pair flown
minimum separation from telemetry and (when the simulator gave it) from ground truth, the full
alert/action log, and the verdict (``separation_kept``: no pair entered the protected cylinder by
truth if available, else by telemetry). PNG: plan view of the flown tracks, timing error over
time, and the alert log as a timeline.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np

from gcs.core.atomic import write_atomic


def _percentiles(values) -> dict:
    """p50 / p95 / max of a list of numbers (None when empty)."""
    v = np.asarray(values, float)
    if not v.size:
        return {"p50": None, "p95": None, "max": None}
    return {"p50": round(float(np.percentile(v, 50)), 3),
            "p95": round(float(np.percentile(v, 95)), 3), "max": round(float(v.max()), 3)}


def report_dict(result) -> dict:
    """The JSON-ready report of a flight."""
    vehicles = []
    for r in result.vehicles:
        errs = np.array([e[1] for e in r.timing_error_s]) if r.timing_error_s else np.zeros(0)
        xt = np.array([e[2] for e in r.timing_error_s]) if r.timing_error_s else np.zeros(0)
        vehicles.append({
            "name": r.name, "system_id": r.system_id, "autopilot": r.autopilot,
            "finished": r.finished,
            "follow": getattr(r, "follow", "mission"),
            "fell_back_to_mission_at_s": getattr(r, "fell_back_at_s", None),
            "timing_error_s": {
                "mean": round(float(errs.mean()), 3) if errs.size else None,
                "max_abs": round(float(np.abs(errs).max()), 3) if errs.size else None,
                "final": round(float(errs[-1]), 3) if errs.size else None,
            },
            "cross_track_m": {
                "mean": round(float(xt.mean()), 3) if xt.size else None,
                "max": round(float(xt.max()), 3) if xt.size else None,
            },
            "error_4d_m": _percentiles(getattr(r, "error_4d_m", [])),
            "schedule_shift_s": round(r.schedule_shift_s, 3),
            "startup_s": dict(getattr(r, "startup", {})),
            "speed_commands": r.speed_commands,
            "hold_releases": getattr(r, "hold_releases", []),
        })
    basis = result.truth_pairs if result.truth_pairs else result.pairs
    norms = [p["min_normalised_separation"] for p in basis
             if p["min_normalised_separation"] is not None]
    return {
        "parameters": {"separation_h_m": result.separation.h_m,
                       "separation_v_m": result.separation.v_m},
        "completed": result.completed,
        "duration_s": round(result.duration_s, 2),
        "start_unix_s": None if result.start_unix_s is None else round(result.start_unix_s, 3),
        "monitor_ticks": result.monitor_ticks,
        "pace": getattr(result, "pace", None),
        "startup_s": dict(getattr(result, "startup", {})),
        "separation_kept": bool(all(n >= 1.0 for n in norms)),
        "notes_per_vehicle": [e for e in result.log if e["kind"] == "note"],
        "separation_basis": "truth" if result.truth_pairs else "telemetry",
        "pairs_telemetry": result.pairs,
        "pairs_truth": result.truth_pairs,
        "vehicles": vehicles,
        "alerts": [e for e in result.log if e["kind"] == "alert"],
        "actions": [e for e in result.log if e["kind"] in ("action", "error")],
        "notes": [e for e in result.log if e["kind"] == "intent"],
        "link_events": result.events,
    }


def write_report(result, out_dir: str | os.PathLike, *, stem: str = "flight") -> tuple[Path, Path]:
    """Write ``STEM.json`` and ``STEM.png`` into ``out_dir`` (atomically)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rep = report_dict(result)
    jpath = write_atomic(out / f"{stem}.json", json.dumps(rep, indent=2) + "\n")
    ppath = write_atomic(out / f"{stem}.png", _picture(result, rep))
    return Path(jpath), Path(ppath)


def _picture(result, rep) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    ax = axes[0]
    tracks = result.truth_tracks or {r.name: r.track for r in result.vehicles}
    for name, tr in tracks.items():
        if tr:
            a = np.array(tr)
            ax.plot(a[:, 1], a[:, 2], label=name)
            ax.plot(a[0, 1], a[0, 2], "o", color=ax.lines[-1].get_color())
    for e in rep["alerts"]:
        if e["level"] == "critical":
            ax.set_title("flown tracks (critical alerts occurred)")
    if not ax.get_title():
        ax.set_title("flown tracks" + (" (truth)" if result.truth_tracks else " (telemetry)"))
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.axis("equal")
    ax.legend(fontsize=8)

    ax = axes[1]
    for r in result.vehicles:
        if r.timing_error_s:
            a = np.array(r.timing_error_s)
            ax.plot(a[:, 0], a[:, 1], label=f"{r.name} timing")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("shared clock t (s)")
    ax.set_ylabel("timing error (s, + = behind)")
    ax.set_title("conformance")
    ax.legend(fontsize=8)

    ax = axes[2]
    colors = {"advisory": "gold", "warning": "orange", "critical": "red", "none": "green"}
    names = [r.name for r in result.vehicles]
    ypos = {}  # type: ignore[var-annotated]
    for e in result.log:
        if e["kind"] == "alert":
            key = "-".join(e["pair"])
            y = ypos.setdefault(key, len(ypos))
            ax.plot(e["t_s"], y, "s", color=colors.get(e["level"], "grey"))
        elif e["kind"] == "action":
            ax.axvline(e["t_s"], color="purple", lw=0.8, ls="--")
            ax.text(e["t_s"], -0.6, f"{e['action']} {e['vehicle']}", rotation=90, fontsize=7,
                    va="bottom")
    ax.set_yticks(list(ypos.values()), list(ypos.keys()))
    ax.set_ylim(-1, max(1, len(ypos)))
    ax.set_xlabel("shared clock t (s)")
    kept = "kept" if rep["separation_kept"] else "NOT kept"
    ax.set_title(f"alerts/actions; separation {kept} ({rep['separation_basis']})")
    del names
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()
