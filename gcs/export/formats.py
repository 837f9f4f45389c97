"""Mission file texts: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` (``.waypoints``).

Pure text encoding of :class:`gcs.export.mission.Mission`; writing is the caller's business.
"""

from __future__ import annotations

import json
import math

from gcs.export.mission import MAV_FRAME_MISSION, Mission, MissionItem, deg7

#: QGC's MAV_AUTOPILOT code for the firmware a ``.plan`` is written for.
_FIRMWARE = {"px4": 12, "ardupilot": 3}
_MAV_TYPE_QUADROTOR = 2


def _num(v: float) -> float | None:
    """JSON has no NaN: QGC writes ``null`` for an unset param."""
    return None if isinstance(v, float) and math.isnan(v) else v


def plan_json(mission: Mission, home: tuple[float, float, float], *, autopilot: str = "px4",
              cruise_speed_m_s: float = 5.0) -> str:
    """The QGroundControl plan (fileType Plan, version 1, mission version 2) of ``mission``.

    Parameters
    ----------
    mission : Mission
        Without an ArduPilot home placeholder (QGC adds home from ``plannedHomePosition``).
    home : (lat_deg, lon_deg, alt_m)
        The plan's home: the track's first point, altitude AMSL (m).
    autopilot : str
        Firmware the plan is marked for.
    cruise_speed_m_s : float
        QGC's default speed for the plan, m/s (the items set each leg's speed anyway).
    """
    items = []
    for it in mission.items:
        nav = it.frame != MAV_FRAME_MISSION
        lat = it.x / 1e7 if nav else 0
        lon = it.y / 1e7 if nav else 0
        entry = {
            "type": "SimpleItem",
            "autoContinue": bool(it.autocontinue),
            "command": it.command,
            "doJumpId": it.seq + 1,
            "frame": it.frame,
            "params": [_num(it.param1), _num(it.param2), _num(it.param3), _num(it.param4),
                       lat, lon, it.z if nav else 0],
        }
        if nav:
            entry.update({"Altitude": it.z, "AltitudeMode": 1, "AMSLAltAboveTerrain": None})
        items.append(entry)
    doc = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "gcs",
        "mission": {
            "version": 2,
            "firmwareType": _FIRMWARE[autopilot],
            "vehicleType": _MAV_TYPE_QUADROTOR,
            "cruiseSpeed": cruise_speed_m_s,
            "hoverSpeed": cruise_speed_m_s,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [round(home[0], 9), round(home[1], 9), round(home[2], 3)],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
    return json.dumps(doc, indent=2) + "\n"


def _g(v: float) -> str:
    return "0" if isinstance(v, float) and math.isnan(v) else f"{v:.8g}"


def wpl_text(mission: Mission) -> str:
    """``QGC WPL 110`` text: one tab-separated line per item (seq 0 = home for ArduPilot).

    Columns: seq, current, frame, command, param1..4, latitude (deg), longitude (deg),
    altitude (m), autocontinue.
    """
    lines = ["QGC WPL 110"]
    for it in mission.items:
        lines.append("\t".join([
            str(it.seq), str(it.current), str(it.frame), str(it.command),
            _g(it.param1), _g(it.param2), _g(it.param3), _g(it.param4),
            f"{it.x / 1e7:.7f}", f"{it.y / 1e7:.7f}", f"{round(it.z, 3) + 0.0:.3f}",
            str(it.autocontinue),
        ]))
    return "\n".join(lines) + "\n"


def items_from_plan_json(text: str) -> list[MissionItem]:
    """The mission items of a QGroundControl ``.plan`` text, as :func:`plan_json` writes them.

    Raises
    ------
    ValueError
        Naming what is wrong (not JSON, no mission items, a malformed item).
    """
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"not JSON: {e}") from None
    raw = doc.get("mission", {}).get("items") if isinstance(doc, dict) else None
    if not isinstance(raw, list) or not raw:
        raise ValueError("no mission items")
    items = []
    for seq, entry in enumerate(raw):
        try:
            params = [math.nan if p is None else float(p) for p in entry["params"]]
            if len(params) != 7:
                raise ValueError
            frame = int(entry["frame"])
            items.append(MissionItem(
                seq, frame, int(entry["command"]), 1 if seq == 0 else 0,
                int(bool(entry.get("autoContinue", True))), params[0], params[1], params[2],
                params[3], deg7(params[4]), deg7(params[5]), params[6]))
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"mission item {seq} is malformed") from None
    return items


def items_from_wpl(text: str) -> list[MissionItem]:
    """The mission items of a ``QGC WPL 110`` text, as :func:`wpl_text` writes them.

    Raises
    ------
    ValueError
        Naming the line that is wrong.
    """
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or lines[0].strip() != "QGC WPL 110":
        raise ValueError("line 1 must be 'QGC WPL 110'")
    items = []
    for n, line in enumerate(lines[1:], start=2):
        parts = line.split("\t")
        try:
            if len(parts) != 12:
                raise ValueError
            seq, current, frame, command = (int(p) for p in parts[:4])
            p1, p2, p3, p4 = (float(p) for p in parts[4:8])
            items.append(MissionItem(seq, frame, command, current, int(parts[11]), p1, p2, p3,
                                     p4, deg7(float(parts[8])),
                                     deg7(float(parts[9])), float(parts[10])))
        except ValueError:
            raise ValueError(f"line {n}: expected 12 tab-separated numbers") from None
    if not items:
        raise ValueError("no mission items")
    return items
