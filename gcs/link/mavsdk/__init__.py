"""A vehicle through MAVSDK 4.x (``mavsdk.asyncio``, ctypes binding), one class per facet::

    link.py            MavsdkLink: identity, run, the facets below on one System
    commander.py       Commander: every command through retry, latency, COMMAND_LONG
    telemetry.py       MavsdkTelemetry: streams drained into VehicleState, heartbeat watchdog,
                       the local NED frame's origin
    action.py          MavsdkAction (Action plugin; GUIDED by raw DO_SET_MODE where needed)
    mission.py         MavsdkMission (MissionRaw)
    param.py           MavsdkParam (Param; remembers and puts back what gcs changed)
    offboard.py        MavsdkOffboard (Offboard: setpoints in the local NED frame)
    manual_control.py  MavsdkManualControl (ManualControl; the autopilot's GCS-id parameter)

What differs between autopilots is read from the link's :class:`~gcs.autopilot.Autopilot`.
MAVSDK is imported inside the functions that need it.
"""

from gcs.link.mavsdk.link import MavsdkLink
from gcs.link.mavsdk.telemetry import LagAllowance

__all__ = ["LagAllowance", "MavsdkLink"]
