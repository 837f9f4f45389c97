"""Built-in simulated multicopters that speak real MAVLink 2 (``gcs sim``).

A test double for PX4 / ArduPilot SITL with fidelity at the protocol: an unmodified MAVSDK,
QGroundControl or MAVProxy sees PX4-like (or ArduPilot-like) vehicles. What differs between the
two autopilots comes from :mod:`gcs.autopilot`. Layout::

    model.py       point-mass airframe, wind, GPS noise, battery (pure, explicit dt, seeded rng)
    params.py      real parameter names and their SI settings
    mission.py     mission items as stored and their targets
    vehicle.py     VehicleBody: airframe, settings, home, frame, events, position controller;
                   the one surface the parts below see (pure)
    autopilot.py   SimAutopilot: modes and commands over a VehicleBody (pure)
    store.py       the stored mission, fence and rally items (pure)
    executor.py    the mission, item by item (pure)
    legs.py        how each autopilot flies a mission leg (a registry by autopilot; pure)
    wpnav.py       ArduCopter's waypoint navigation (pure), on scurve_leg.py's S-curve legs
    guidance.py    return to launch and the sticks (pure)
    setpoints.py   offboard / guided setpoints (pure)
    events.py      what the autopilot asks its link to send; ground truth
    telemetry.py   one encoder per MAVLink message (motionmsgs.py: attitude, IMU, odometry)
    streams.py     stream rates and when each message is due
    commands.py    COMMAND_LONG / COMMAND_INT: a table from MAV_CMD to its handler
    paramlink.py   the parameter protocol
    missionlink.py the mission protocol (upload, download, clear, set current)
    ftp.py, timesync.py  the small protocols
    endpoint.py    MAVLink per vehicle over UDP: routing the above
    inprocess.py   a gcs.link VehicleLink driving a simulated vehicle directly (no MAVLink)
    fleet.py       SimFleet: sockets, the simulated clock, faults, ground truth
    cli.py         ``gcs sim``
"""

from gcs.sim.autopilot import SimAutopilot
from gcs.sim.events import TrueState
from gcs.sim.fleet import DEFAULT_HOME, Faults, SimFleet, SimVehicle

__all__ = ["DEFAULT_HOME", "Faults", "SimAutopilot", "SimFleet", "SimVehicle", "TrueState"]
