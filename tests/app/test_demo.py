"""`gcs demo`: the Quick start's whole workflow writes every output it promises."""

import json

from gcs.app.demo import run_demo
from gcs.sim.ports import free_udp_base


async def test_demo_writes_recordings_plan_and_flight_report(tmp_path):
    code = await run_demo(tmp_path, speedup=10.0, base_port=free_udp_base(2), quiet=True)
    assert code in (0, 1)
    rec = tmp_path / "recordings"
    csvs = sorted(rec.glob("*.csv"))
    assert len(csvs) == 2 and all(p.with_suffix(".tlog").stat().st_size > 1000 for p in csvs)
    plan = json.loads((tmp_path / "plan" / "report.json").read_text())
    names = [v["name"] if isinstance(v, dict) else v for v in plan["vehicles"]]
    assert sorted(names) == sorted(p.stem for p in csvs)
    rep = json.loads((tmp_path / "flight.json").read_text())
    assert rep["completed"]
    assert rep["separation_basis"] == "truth" and rep["pairs_truth"]
    assert code == (0 if rep["separation_kept"] else 1)
    assert (tmp_path / "flight.png").stat().st_size > 10_000
