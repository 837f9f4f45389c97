"""Flying plans together on simulated vehicles: planned crossing, conflicting pair with the
monitor's hold, heartbeat loss mid-flight, cancellation (Ctrl-C) during flight."""

import asyncio
import json
from types import SimpleNamespace

import numpy as np
import pytest

from gcs.app.demo import truth_sampler
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.export import PlannedVehicle, load_plan_dir, write_plan_dir
from gcs.fly.fleet import Fleet
from gcs.fly.fly import FlyOptions, fly_plan
from gcs.fly.report import write_report
from gcs.fly.separation import Level
from gcs.sim.ports import free_udp_base

HOME = (47.3977, 8.5456, 488.0)
SPEEDUP = 6.0
H, V = 5.0, 2.0


def _crossing():
    """a flies west->east, b south->north; both reach the crossing point at t = 12 s."""
    o = GeodeticOrigin(*HOME)
    t = np.array([0.0, 2.0, 12.0, 22.0])
    a = Trajectory(t, [(-20, 0, 0), (-20, 0, 5), (0, 0, 5), (20, 0, 5)], o, "a")
    b = Trajectory(t, [(0, -20, 0), (0, -20, 5), (0, 0, 5), (0, 20, 5)], o, "b")
    return [a, b]


def _bundle(tracks):
    return SimpleNamespace(vehicles=[PlannedVehicle(t.name, t, k) for k, t in enumerate(tracks)],
                           separation_h_m=H, separation_v_m=V)


async def _fly(bundle, options=None, *, during=None):
    from gcs.sim import SimFleet

    homes = [tuple(float(x[0]) for x in pv.track.geodetic()) for pv in bundle.vehicles]
    async with SimFleet(len(homes), homes=homes, base_port=free_udp_base(len(homes)),
                        speedup=SPEEDUP, seed=4) as sim:
        async with Fleet(sim.endpoints, time_scale=SPEEDUP) as fleet:
            origin = bundle.vehicles[0].track.origin
            coro = fly_plan(fleet, bundle, options or FlyOptions(),
                            truth=truth_sampler(sim, origin))
            if during is None:
                return await coro
            async with asyncio.TaskGroup() as tg:
                task = tg.create_task(coro)
                tg.create_task(during(sim, fleet, task))
            return task.result()


def _truth_pair(result):
    (p,) = result.truth_pairs
    return p


async def test_planned_crossing_keeps_separation(tmp_path):
    from gcs.deconflict import plan

    res = plan(_crossing(), separation_h_m=H, separation_v_m=V)
    assert res.conflict_free
    write_plan_dir(tmp_path / "plan", res)
    bundle = load_plan_dir(tmp_path / "plan")
    result = await _fly(bundle)
    assert result.completed
    truth = _truth_pair(result)
    # flown truth: the protected cylinder was never entered (d_h >= H or d_v >= V at all times)
    assert truth["min_normalised_separation"] >= 1.0
    assert all(v.finished for v in result.vehicles)
    # conformance was measured; timing stayed within a few seconds of the plan
    for v in result.vehicles:
        errs = np.array([e[1] for e in v.timing_error_s])
        assert errs.size > 10
        assert np.median(np.abs(errs)) < 3.0
    j, p = write_report(result, tmp_path)
    rep = json.loads(j.read_text())
    assert rep["separation_kept"] and rep["separation_basis"] == "truth"
    assert p.stat().st_size > 10_000


async def test_conflicting_pair_hold_keeps_truth_separation():
    bundle = _bundle(_crossing())  # deliberately conflicting: same point at the same time
    result = await _fly(bundle)
    # critical by the live look-ahead, or by the plans met from where the vehicles are
    alerts = [e for e in result.log if (e["kind"] == "alert" and e["level"] == "critical")
              or e["kind"] == "intent"]
    holds = [e for e in result.log if e["kind"] == "action" and e["action"] == "hold"]
    resumes = [e for e in result.log if e["kind"] == "action" and e["action"] == "resume"]
    assert alerts and holds and resumes
    assert holds[0]["vehicle"] == "b"  # the give-way vehicle is the later one in plan order
    assert holds[0]["t_s"] < 12.0  # before the planned meeting
    truth = _truth_pair(result)
    assert truth["min_distance_m"] >= H  # floor kept by the hold
    assert result.completed


async def test_conflicting_pair_without_action_loses_separation():
    # The control for the test above: with "log" only, the same pair does collide.
    opts = FlyOptions(actions={Level.ADVISORY: "log", Level.WARNING: "log",
                               Level.CRITICAL: "log"})
    result = await _fly(_bundle(_crossing()), opts)
    assert _truth_pair(result)["min_distance_m"] < H
    assert not [e for e in result.log if e["kind"] == "action"]


async def test_heartbeat_loss_mid_flight_is_shown_and_vehicle_picked_up():
    # Far apart in parallel: only the lost link can raise an alert.
    o = GeodeticOrigin(*HOME)
    t = np.array([0.0, 2.0, 16.0])
    a = Trajectory(t, [(0, 0, 0), (0, 0, 5), (30, 0, 5)], o, "a")
    b = Trajectory(t, [(0, 60, 0), (0, 60, 5), (30, 60, 5)], o, "b")

    async def drop(sim, fleet, task):
        b_link = fleet.links[1]
        await fleet.wait_for(lambda: b_link.state.mode == "AUTO.MISSION", what="mission",
                             timeout_s=30)
        await fleet.sleep(3.0)
        sim.vehicles[1].faults.link_silence(5.0)
        await fleet.wait_for(lambda: not b_link.state.link_alive, what="loss seen",
                             timeout_s=5.0 / SPEEDUP + 3.0 / SPEEDUP + 1.0)
        await fleet.wait_for(lambda: b_link.state.link_alive, what="back", timeout_s=5.0)

    result = await _fly(_bundle([a, b]), during=drop)
    texts = [e["event"] for e in result.events if e["vehicle"] == "b"]
    assert any(t.startswith("link lost") for t in texts)
    assert sum(t.startswith("link up") for t in texts) >= 2  # first contact and the return
    stale = [e for e in result.log if e["kind"] == "alert" and e["stale"]]
    assert stale and stale[0]["level"] in ("warning", "critical")  # unknown is never safe
    assert result.completed and result.vehicles[1].finished


async def test_cancel_during_flight_leaves_nothing_running():
    started = asyncio.Event()

    async def cancel(sim, fleet, task):
        await fleet.wait_for(lambda: all(x.state.mode == "AUTO.MISSION" for x in fleet.links),
                             what="mission", timeout_s=30)
        started.set()
        await fleet.sleep(2.0)
        task.cancel()

    with pytest.raises(asyncio.CancelledError):
        await _fly(_bundle(_crossing()), during=cancel)
    assert started.is_set()
    others = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
    assert others == []
