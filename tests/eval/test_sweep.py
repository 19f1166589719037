"""``toponav sweep`` and the executors: the grid, its table, bad input, Ray against local bit for bit."""

from __future__ import annotations

import json

import pytest

from toponav.cli.main import main
from toponav.core.errors import ConfigError, ScenarioError
from toponav.eval.executors import LocalExecutor, RayExecutor, parse_executor
from toponav.eval.sweep import build_variants, parse_set, run_sweep, sweep_markdown

ONE_TASK = "tasks: [b]"


@pytest.fixture
def sweep_scenario(scenario_dir, good_yaml):
    _, write = scenario_dir
    return write(good_yaml.replace("tasks: [b, c]", ONE_TASK))


def test_parse_set_reads_values_as_yaml():
    ax = parse_set("robot.lidar.beams=180, 360")
    assert ax.key == "robot.lidar.beams" and ax.values == (180, 360)
    assert parse_set("params.sensor_model=beam,likelihood_field").values == ("beam", "likelihood_field")
    for bad in ("params.x", "=1,2", "params.x=", "params..x=1", "params.x=1,,2"):
        with pytest.raises(ScenarioError, match="--set"):
            parse_set(bad)


def test_variants_are_validated_with_the_set_named(sweep_scenario):
    vs = build_variants(sweep_scenario, [parse_set("success_radius=0.5,0.8"), parse_set("robot.lidar.beams=90,180")],
                        trials=1)  # fmt: skip
    assert [v.assignments for v in vs] == [
        {"success_radius": 0.5, "robot.lidar.beams": 90},
        {"success_radius": 0.5, "robot.lidar.beams": 180},
        {"success_radius": 0.8, "robot.lidar.beams": 90},
        {"success_radius": 0.8, "robot.lidar.beams": 180},
    ]
    assert vs[3].scenario.robot.lidar.beams == 180 and vs[3].scenario.success_radius == 0.8
    with pytest.raises(ScenarioError, match=r"--set success_radius=-1.*success_radius"):
        build_variants(sweep_scenario, [parse_set("success_radius=-1")])
    with pytest.raises(ScenarioError, match="--set robot.lidar.colour=1"):
        build_variants(sweep_scenario, [parse_set("robot.lidar.colour=1")])
    with pytest.raises(ScenarioError, match="set twice"):
        build_variants(sweep_scenario, [parse_set("dt=0.1"), parse_set("dt=0.2")])


def test_parse_executor():
    assert parse_executor("local", 3) == LocalExecutor(3)
    assert parse_executor("ray") == RayExecutor(None)
    assert parse_executor("ray:127.0.0.1:6379") == RayExecutor("127.0.0.1:6379")
    for bad in ("ray:", "dask", ""):
        if bad == "":
            assert parse_executor(bad) == LocalExecutor(None)
            continue
        with pytest.raises(ConfigError, match="--executor"):
            parse_executor(bad)


def test_sweep_cli_writes_one_table(sweep_scenario, tmp_path, capsys):
    out, md = tmp_path / "sweep.json", tmp_path / "sweep.md"
    rc = main(["sweep", str(sweep_scenario), "--set", "robot.lidar.beams=90,180", "--trials", "1",
               "--workers", "1", "--json", str(out), "--markdown", str(md)])  # fmt: skip
    assert rc == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "toponav.sweep" and doc["grid"] == {"robot.lidar.beams": [90, 180]}
    assert doc["executor"] == "local" and doc["seeds"] == [0]
    assert [v["set"] for v in doc["variants"]] == [{"robot.lidar.beams": 90}, {"robot.lidar.beams": 180}]
    for v in doc["variants"]:
        assert v["summary"]["tasks"] == 1 and len(v["records"]) == 1
    lines = md.read_text().splitlines()
    assert lines[0].startswith("| robot.lidar.beams | tasks | success") and len(lines) == 4
    assert sweep_markdown(doc) == md.read_text()


def test_sweep_cli_bad_input_is_one_line(sweep_scenario, capsys):
    assert main(["sweep", str(sweep_scenario), "--set", "robot.lidar.beams"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--set" in err[0]
    assert main(["sweep", str(sweep_scenario), "--set", "dt=0.1", "--executor", "spark"]) == 2
    assert "--executor" in capsys.readouterr().err


def test_ray_on_a_two_node_cluster_gives_the_local_results_bit_for_bit(sweep_scenario):
    ray = pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    axes = [parse_set("robot.lidar.beams=90,180")]
    variants = build_variants(sweep_scenario, axes, trials=2)
    local = run_sweep(variants, LocalExecutor(1))
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    try:
        nodes = [cluster.add_node(num_cpus=1) for _ in range(2)]
        cluster.wait_for_nodes()
        remote = run_sweep(build_variants(sweep_scenario, axes, trials=2), RayExecutor(cluster.address))
        alive = [n for n in ray.nodes() if n["Alive"] and n["Resources"].get("CPU", 0) > 0]
        assert len(alive) == len(nodes) == 2
    finally:
        ray.shutdown()
        cluster.shutdown()
    assert remote["executor"].startswith("ray:")
    assert json.dumps(remote["variants"]) == json.dumps(local["variants"])
