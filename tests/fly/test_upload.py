"""Upload + read-back verification: through MAVSDK on `gcs sim` vehicles (PX4 and ArduPilot), and
its failures and the autopilots' stored precision on in-process vehicles in virtual time."""

import dataclasses

import numpy as np
import pytest

from gcs.autopilot import ARDUPILOT
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.errors import CommandRejected, UploadError
from gcs.export import mission_items
from gcs.export.mission import MissionItem
from gcs.fly.fleet import Fleet
from gcs.fly.upload import compare_missions, to_link_items, upload_all, upload_one
from gcs.link import FaultyMission
from gcs.sim.ports import free_udp_base

HOME = (47.3977, 8.5456, 488.0)
SPEEDUP = 5.0


def _track(name, east0_m):
    o = GeodeticOrigin(*HOME)
    t = np.array([0.0, 3.0, 8.0, 14.0, 20.0])
    enu = np.array([(0, 0, 0), (0, 0, 5), (15, 0, 5), (15, 12, 7), (0, 12, 7)], float)
    enu[:, 0] += east0_m
    return Trajectory(t, enu, o, name)


def _missions(fleet, tracks):
    return [to_link_items(mission_items(tr, autopilot=link.autopilot.name), link.autopilot)
            for link, tr in zip(fleet.links, tracks, strict=True)]


def _inprocess(test):
    """Run ``test(links, fleet)`` on a PX4 and an ArduPilot in-process vehicle, virtual time."""
    from gcs.core.clock import run_virtual
    from gcs.fly.fleet import LinkFleet
    from tests.fly.inprocess import sim_links

    async def main():
        links = sim_links([HOME, HOME], ["px4", "ardupilot"], names=["a", "b"])
        async with LinkFleet(links) as fleet:
            return await test(links, fleet)

    return run_virtual(main)


@pytest.fixture
async def fleet2():
    from gcs.sim import SimFleet

    async with SimFleet(2, autopilot=["px4", "ardupilot"], base_port=free_udp_base(2),
                        home=HOME, spacing_m=10.0, speedup=SPEEDUP) as sim:
        async with Fleet(sim.endpoints, names=["a", "b"], time_scale=SPEEDUP) as fleet:
            yield sim, fleet


async def test_upload_and_verify_px4_and_ardupilot(fleet2):
    _sim, fleet = fleet2
    assert [link.autopilot.name for link in fleet.links] == ["px4", "ardupilot"]
    tracks = [_track("a", 0.0), _track("b", 10.0)]
    missions = _missions(fleet, tracks)
    # ArduPilot carries a home placeholder at seq 0: one item more
    assert len(missions[1]) == len(missions[0]) + 1
    progress = []
    res = await upload_all(fleet.links, missions, progress=progress.append)
    assert [r.vehicle for r in res] == ["a", "b"]
    assert [r.items for r in res] == [len(m) for m in missions]
    assert any("verified (2/2 ready)" in p for p in progress)
    # what the vehicles hold is what was sent (read back independently of upload_all)
    for link, items in zip(fleet.links, missions, strict=True):
        compare_missions(items, await link.mission.download(), vehicle=link.name,
                         from_seq=link.autopilot.compare_from_seq, autopilot=link.autopilot)


def test_rejected_upload_names_the_vehicle_and_nobody_is_ready():
    async def test(links, fleet):
        missions = _missions(fleet, [_track("a", 0.0), _track("b", 10.0)])
        bad = links[1].mission = FaultyMission(links[1].mission)
        bad.fail["upload"] = CommandRejected("b", "mission upload refused", "DENIED")
        with pytest.raises(UploadError) as ei:
            await upload_all(links, missions)
        assert ei.value.vehicle == "b"
        assert "vehicle b" in str(ei.value)

    _inprocess(test)


def test_link_drop_during_upload():
    async def test(links, fleet):
        missions = _missions(fleet, [_track("a", 0.0), _track("b", 10.0)])
        # The link goes silent as the transfer starts (the heartbeat watchdog has not noticed
        # yet, so the upload is attempted and must fail on its own deadline).
        links[0].silence(60.0)
        assert links[0].telemetry.state.link_alive
        with pytest.raises(UploadError) as ei:
            await upload_one(links[0], missions[0], timeout_s=3.0)
        assert ei.value.vehicle == "a"

    _inprocess(test)


def test_readback_mismatch_is_an_error():
    class Tampering(FaultyMission):
        async def download(self):
            got = await self.inner.download()
            got[3] = dataclasses.replace(got[3], z=got[3].z + 1.0)
            return got

    async def test(links, fleet):
        missions = _missions(fleet, [_track("a", 0.0), _track("b", 10.0)])
        with pytest.raises(UploadError) as ei:
            links[0].mission = Tampering(links[0].mission)
            await upload_all(links, missions)
        assert ei.value.vehicle == "a" and "seq 3" in str(ei.value)

    _inprocess(test)


def test_ardupilot_centimetre_altitudes_read_back_exactly():
    # ArduPilot keeps int(z * 100.0f) centimetres: 3.0989999 m would come back as 3.09 m, and
    # float32(k / 100) itself truncates to k - 1 for some k. What gcs sends keeps the nearest
    # centimetre on every value, and the read-back is compared exactly with what ArduPilot keeps.
    ap = ARDUPILOT
    for cm in range(0, 20000, 7):
        for z in (cm / 100.0, cm / 100.0 + 0.0089999, cm / 100.0 - 0.0021):
            item = dataclasses.replace(_ITEM, z=z)
            wire = ap.to_wire(item)
            stored_cm = int(np.float32(wire.z) * np.float32(100.0))
            assert stored_cm == round(z * 100), z
            kept = ap.quantise(wire)  # what a read-back returns
            compare_missions([item], [kept], vehicle="b", autopilot=ap)
            with pytest.raises(UploadError, match="z"):
                compare_missions([item], [dataclasses.replace(kept, z=kept.z - 0.01)],
                                 vehicle="b", autopilot=ap)

    async def test(links, fleet):
        tr = _track("b", 10.0)
        tr = tr.replace(enu_m=np.asarray(tr.enu_m) + np.array([0, 0, 0.0989999]))
        await upload_all(links, _missions(fleet, [tr, tr]))

    _inprocess(test)


_ITEM = MissionItem(5, 3, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, 473977000, 85456000, 3.0)


def test_compare_missions_tolerates_float32_and_skips_home():
    tr = _track("a", 0.0)
    sent = to_link_items(mission_items(tr, autopilot="ardupilot"), ARDUPILOT)
    got = [dataclasses.replace(it) for it in sent]
    got[0] = dataclasses.replace(got[0], x=0, y=0, z=0.0)  # ArduPilot rewrote home
    got[2] = dataclasses.replace(got[2], param2=float(np.float32(got[2].param2)))
    compare_missions(sent, got, vehicle="a", from_seq=1)
    with pytest.raises(UploadError):
        compare_missions(sent, got, vehicle="a", from_seq=0)
    with pytest.raises(UploadError, match="2 mission items"):
        compare_missions(sent, got[:2], vehicle="a")


async def test_parameters_gcs_changes_are_put_back(fleet2):
    """Setpoint-loss parameters set for a flight are the user's values again afterwards."""
    sim, fleet = fleet2
    for vehicle, link in zip(sim.vehicles, fleet.links, strict=True):
        changes = link.autopilot.setpoint_loss_params()
        before = {n: vehicle.autopilot.vehicle.params[n][0] for n in changes}
        await link.param.configure_setpoint_loss()
        during = {n: vehicle.autopilot.vehicle.params[n][0] for n in changes}
        assert during == pytest.approx(changes)
        assert during != pytest.approx(before)
        await link.param.restore()
        after = {n: vehicle.autopilot.vehicle.params[n][0] for n in changes}
        assert after == pytest.approx(before)
