import json

import pytest

from toponav.core.errors import ConfigError
from toponav.eval.floorplan_bench import BenchConfig, default_data_dir, prepare_world, run_bench, write_figures


def test_config_is_validated():
    with pytest.raises(ConfigError, match="unknown world"):
        BenchConfig(worlds=("atlantis",))
    with pytest.raises(ConfigError):
        BenchConfig(trials=0)


def test_smoke_run_both_methods_one_short_route(tmp_path):
    cfg = BenchConfig(
        worlds=("office-loop",),
        routes={"office-loop": {"short": ("lobby", "corridor-southeast")}},
        trials=1,
        workers=1,
        people=2,
        time_per_task_s=90.0,
    )
    seen = []
    run = run_bench(cfg, tmp_path, on_start=seen.append, on_trial=seen.append)
    assert seen[0] == 2 and len(seen) == 3
    doc = json.loads(json.dumps(run.doc))
    assert doc["format"] == "toponav.bench.floorplan"
    w = doc["worlds"]["office-loop"]
    assert w["people"] == 2
    pert = w["perturbation"]
    assert abs(abs(pert["transform"]["scale"] - 1.0) - 0.01) < 1e-12
    assert pert["shifted_walls"] and all(0.19 <= abs(s["offset"]) <= 0.51 for s in pert["shifted_walls"])
    assert w["routes"]["short"]["legs"] == 1 and w["routes"]["short"]["length_m"] > 10
    assert {(r["method"], r["route"]) for r in doc["summary"]} == {("topometric", "short"), ("metric", "short")}
    for r in doc["summary"]:
        assert r["trials"] == 1 and r["legs"] == 1
        assert set(r) >= {"route_success_rate", "leg_success_rate", "mean_time_s", "failures_by_reason"}
    assert len(doc["trials"]) == 2
    for t in doc["trials"]:
        assert len(t["legs"]) == 1 and t["legs"][0]["goal"] == "corridor-southeast"
        assert t["success"] == t["legs"][0]["success"]
    assert (tmp_path / "worlds" / "office-loop" / "world.yaml").is_file()
    assert (tmp_path / "worlds" / "office-loop" / "short.yaml").is_file()
    (png,) = write_figures(run, tmp_path)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.skipif(
    not (default_data_dir() / "stage-floorplans" / "hospital_section.png").is_file(), reason="shared data absent"
)
def test_the_real_plan_world_has_long_routes_through_junctions(tmp_path):
    pwd = prepare_world("hospital-section", BenchConfig(), tmp_path)
    assert len(pwd.routes) >= 1
    for info in pwd.route_info.values():
        assert info["length_m"] >= 100 and info["junctions"] >= 4
    assert pwd.perturbed.closed_door is not None and pwd.perturbed.furniture > 0
