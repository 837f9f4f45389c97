"""gcs fly reads each vehicle's real limits and names every parameter that differs from the
profile its plan was made with (both ArduCopter parameter generations)."""

import numpy as np

from gcs.autopilot import ARDUPILOT as ARDUPILOT_FW
from gcs.core.clock import run_virtual
from gcs.core.profile import ARDUPILOT, PX4
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.fly.fleet import LinkFleet
from gcs.fly.fly import Flight
from gcs.fly.params import check_parameters, read_profile_params
from gcs.fly.preflight import check
from gcs.link import FaultyParam
from tests.fly.inprocess import sim_links
from tests.fly.plans import plan_bundle

HOME = (47.3977, 8.5456, 488.0)


def _check(kinds, profiles, *, edit=None, wrap=None):
    async def main():
        links = sim_links([HOME] * len(kinds), kinds)
        if edit:
            edit(links)
        used = [wrap(x) for x in links] if wrap else links
        async with LinkFleet(used):
            return await check_parameters(used, profiles)

    return run_virtual(main)


def test_vehicles_with_the_plan_profile_give_no_warning():
    # the simulator's stock parameters are the autopilots' defaults, as the profiles are
    assert _check(["px4", "ardupilot"], [PX4, ARDUPILOT]) == []
    assert _check(["px4"], [None]) == []  # the paper planner records no profile


def test_a_changed_parameter_is_named_with_both_values_and_units():
    def slow(links):
        links[1].ap.vehicle.set_param("WPNAV_SPEED", 500.0)
        links[0].ap.vehicle.set_param("MPC_ACC_HOR", 2.0)

    got = _check(["px4", "ardupilot"], [PX4, ARDUPILOT], edit=slow)
    assert got == [
        "v1: MPC_ACC_HOR = 2 (2 m/s²) but the plan assumed 3 m/s² (accel_h_m_s2)",
        "v2: WPNAV_SPEED = 500 (5 m/s) but the plan assumed 10 m/s (speed_h_m_s)",
    ]


def test_arducopter_4_7_names_in_si_units_are_read_and_compared():
    def rename(links):
        params = links[0].ap.vehicle.params
        for p in ARDUPILOT_FW.params.for_profile().values():
            if p.name in params:
                value, kind = params.pop(p.name)
                params[p.renamed.name] = (p.to_si(value), kind)
        params["WP_RADIUS_M"] = (1.0, params["WP_RADIUS_M"][1])

    async def main():
        (link,) = sim_links([HOME], "ardupilot")
        rename([link])
        async with LinkFleet([link]):
            return await read_profile_params(link), await check_parameters([link], [ARDUPILOT])

    read, got = run_virtual(main)
    assert "WP_SPD" in read and read["WP_SPD"] == 10.0 and "WPNAV_SPEED" not in read
    assert got == ["v1: WP_RADIUS_M = 1 (1 m) but the plan assumed 2 m (acceptance_radius_m)"]


def test_wrong_autopilot_or_unreadable_parameters_are_said_once():
    got = _check(["ardupilot"], [PX4])
    assert got == ["v1: planned with a px4 profile but the vehicle runs ardupilot: its limits "
                   "were not compared"]
    class Unreadable(FaultyParam):
        async def read(self, name):
            return None  # as a link answers when the vehicle does not

    def wrap(link):
        link.param = Unreadable(link.param)
        return link

    got = _check(["px4"], [PX4], wrap=wrap)
    assert len(got) == 1 and got[0].startswith("v1: could not read its speed and acceleration")


def test_the_flight_warns_before_it_starts_about_its_plans_profile():
    origin = GeodeticOrigin(*HOME)
    track = Trajectory(np.array([0.0, 5.0]), [(0, 0, 0), (0, 0, 5)], origin, "a")
    bundle = plan_bundle([track], profiles=[ARDUPILOT])
    said: list[str] = []

    async def main():
        (link,) = sim_links([HOME], "ardupilot")
        link.ap.vehicle.set_param("WPNAV_ACCEL", 100.0)
        async with LinkFleet([link]) as fleet:
            await check(Flight(fleet, bundle, progress=said.append).ctx)

    run_virtual(main)
    assert said == ["warning: a: WPNAV_ACCEL = 100 (1 m/s²) but the plan assumed 2.5 m/s² "
                    "(accel_h_m_s2)"]
