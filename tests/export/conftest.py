"""MAVSDK's mission importers without a vehicle.

MAVSDK's MissionRaw plugin needs a ``System``. A ``raw://`` connection lets us hand MAVSDK one
autopilot HEARTBEAT built with pymavlink (no socket, no vehicle): MAVSDK then discovers system 1
and the importers (pure file parsing on its side) can run.
"""

from __future__ import annotations

import pytest


class Importer:
    def __init__(self, mission_raw):
        self._mr = mission_raw

    def qgc(self, text: str):
        return list(self._mr.import_qgroundcontrol_mission_from_string(text).mission_items)

    def mission_planner(self, text: str):
        return list(self._mr.import_mission_planner_mission_from_string(text).mission_items)


@pytest.fixture(scope="session")
def mavsdk_importer():
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw
    from pymavlink.dialects.v20 import common as mav

    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    m.add_any_connection("raw://")
    m.subscribe_raw_bytes_to_be_sent(lambda data: None)  # nowhere to send: drop
    link = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = link.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 0, 0, 0)
    m.pass_received_raw_bytes(hb.pack(link))
    system = m.first_autopilot(5.0)
    assert system is not None, "MAVSDK did not take the heartbeat passed on raw://"
    yield Importer(MissionRaw(system))
    m.destroy()
