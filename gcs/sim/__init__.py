"""Built-in simulated multicopters that speak real MAVLink 2 (``gcs sim``).

A test double for PX4 / ArduPilot SITL with fidelity at the protocol: an unmodified MAVSDK,
QGroundControl or MAVProxy sees PX4-like (or ArduPilot-like) vehicles. Layout::

    model.py      point-mass airframe, wind, GPS noise, battery (pure, explicit dt, seeded rng)
    modes.py      flight modes and their PX4 / ArduPilot Copter encodings
    params.py     real parameter names and their SI settings
    mission.py    stored mission items and their targets
    autopilot.py  commands, modes and mission execution (pure)
    endpoint.py   MAVLink protocol per vehicle (streams, commands, parameters)
    missionlink.py  the mission protocol (upload, download, clear, set current)
    fleet.py      SimFleet: sockets, the simulated clock, faults, ground truth
    cli.py        ``gcs sim``
"""

from gcs.sim.autopilot import Autopilot, TrueState
from gcs.sim.fleet import DEFAULT_HOME, Faults, SimFleet, SimVehicle

__all__ = ["DEFAULT_HOME", "Autopilot", "Faults", "SimFleet", "SimVehicle", "TrueState"]
