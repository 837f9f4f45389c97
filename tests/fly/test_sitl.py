"""Against real PX4 / ArduPilot SITL (GCS_SITL_ENDPOINTS): connect, upload + verify, fly a plan.

Each endpoint is one vehicle standing on the ground near its home. The flight test builds a small
plan around where the vehicles stand (a 15 m leg each, 3 m apart in altitude) and flies it with
the monitor, in both execution modes (``--goto-start``, so a second run starts from where the
first landed); the plan clock follows the vehicles' own time, ``GCS_SITL_TIME_SCALE`` fixes it.
"""

import os

import numpy as np
import pytest

from gcs.core.trajectory import GeodeticOrigin, Trajectory, geodetic_to_enu
from gcs.export import mission_items
from gcs.fly.fleet import Fleet
from gcs.fly.fly import fly_plan
from gcs.fly.options import FlyOptions
from gcs.fly.upload import to_link_items, upload_all
from tests.fly.plans import plan_bundle

pytestmark = pytest.mark.sitl
SCALE = float(os.environ["GCS_SITL_TIME_SCALE"]) if os.environ.get("GCS_SITL_TIME_SCALE") \
    else None


def _plan_here(fleet):
    st0 = fleet.links[0].telemetry.state
    o = GeodeticOrigin(st0.lat_deg, st0.lon_deg, st0.alt_amsl_m)
    tracks = []
    for k, link in enumerate(fleet.links):
        st = link.telemetry.state
        p0 = geodetic_to_enu(st.lat_deg, st.lon_deg, st.alt_amsl_m, o)
        alt = 5.0 + 3.0 * k
        t = np.array([0.0, 3.0, 13.0, 16.0])
        enu = p0 + np.array([(0, 0, 0), (0, 0, alt), (15, 0, alt), (15, 0, alt)])
        tracks.append(Trajectory(t, enu, o, f"sitl{k}"))
    return tracks


async def test_sitl_connect_identify_upload(sitl_endpoints):
    async with Fleet(sitl_endpoints, time_scale=SCALE, discover_timeout_s=120) as fleet:
        for link in fleet.links:
            assert link.autopilot.name in ("px4", "ardupilot")
            assert link.telemetry.state.link_alive
        await fleet.wait_for(lambda: all(x.telemetry.state.has_position for x in fleet.links),
                             what="positions", timeout_s=60)
        tracks = _plan_here(fleet)
        missions = [to_link_items(mission_items(tr, autopilot=link.autopilot.name))
                    for link, tr in zip(fleet.links, tracks, strict=True)]
        res = await upload_all(fleet.links, missions)
        assert [r.items for r in res] == [len(m) for m in missions]


@pytest.mark.skipif(not os.environ.get("GCS_SITL_FLY"),
                    reason="set GCS_SITL_FLY=1 to also fly the SITL vehicles")
@pytest.mark.parametrize("follow", ["trajectory", "mission"])
async def test_sitl_fly_small_plan(sitl_endpoints, follow):
    async with Fleet(sitl_endpoints, time_scale=SCALE, discover_timeout_s=120) as fleet:
        await fleet.wait_for(lambda: all(x.telemetry.state.has_position for x in fleet.links),
                             what="positions", timeout_s=60)
        tracks = _plan_here(fleet)
        bundle = plan_bundle(tracks)
        result = await fly_plan(fleet, bundle, FlyOptions(follow=follow, airborne_timeout_s=120,
                                                          goto_start=True))
    assert result.completed
    assert all(v.finished and v.follow == follow for v in result.vehicles)
