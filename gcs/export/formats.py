"""Mission file texts: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` (``.waypoints``).

Pure text encoding of :class:`gcs.export.mission.Mission`; writing is the caller's business.
"""

from __future__ import annotations

import json
import math

from gcs.export.mission import MAV_FRAME_MISSION, Mission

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
