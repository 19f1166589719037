"""``toponav build floorplan`` on a small synthetic plan image."""

from __future__ import annotations

from pathlib import Path

import cv2
import networkx as nx
import numpy as np
import pytest
from typer.testing import CliRunner

from toponav.cli.build_cmd import build_app
from toponav.core.errors import ConfigError, FloorPlanError
from toponav.io.ros_map import load_ros_map
from toponav.topology.graph import TopoMap

runner = CliRunner()
RES = 0.05


@pytest.fixture(scope="module")
def plan_png(tmp_path_factory) -> Path:
    """A 16 x 10 m building on a 20 x 14 m sheet: a corridor, two rooms with doors, a room label."""
    h, w = int(14 / RES), int(20 / RES)
    img = np.full((h, w), 255, np.uint8)

    def rect(x0, y0, x1, y1):  # plan metres, y up
        cv2.rectangle(img, (int(x0 / RES), h - 1 - int(y0 / RES)), (int(x1 / RES), h - 1 - int(y1 / RES)), 0, -1)

    rect(2, 2, 18, 2.2)
    rect(2, 11.8, 18, 12)
    rect(2, 2, 2.2, 12)
    rect(17.8, 2, 18, 12)
    rect(2, 4.4, 5, 4.6)
    rect(6, 4.4, 13, 4.6)
    rect(14, 4.4, 18, 4.6)
    rect(9.9, 4.6, 10.1, 12)
    cv2.putText(img, "ROOM 7", (int(4 / RES), h - int(8 / RES)), cv2.FONT_HERSHEY_SIMPLEX, 0.3, 0, 1)
    cv2.putText(img, "PLAN", (int(2 / RES), h - int(12.8 / RES)), cv2.FONT_HERSHEY_SIMPLEX, 0.8, 0, 2)
    path = tmp_path_factory.mktemp("plans") / "plan.png"
    cv2.imwrite(str(path), img)
    return path


def test_build_floorplan(plan_png, tmp_path):
    places = tmp_path / "places.yaml"
    places.write_text("office: [6.0, 8.0]\nentrance: {prior: [16.5, 3.3]}\n")
    out = tmp_path / "map.json"
    args = ["floorplan", str(plan_png), "--resolution", str(RES), "--places", str(places), "-o", str(out)]
    args += ["--png", str(tmp_path / "m.png"), "--grid-out", str(tmp_path / "plan.yaml")]
    args += ["--nav2-route", str(tmp_path / "route.geojson")]
    res = runner.invoke(build_app, args)
    assert res.exit_code == 0, res.output
    tm = TopoMap.load(out)
    assert set(tm.places) == {"office", "entrance"}
    assert nx.is_connected(tm.graph)
    assert tm.attrs["builder"] == "floorplan" and tm.attrs["plan"]["image"] == str(plan_png)
    assert all("guide_points" in e.attrs for e in tm.edges)
    assert (tmp_path / "m.png").stat().st_size > 10_000
    grid = load_ros_map(tmp_path / "plan.yaml")
    assert grid.shape == (280, 400) and grid.free.any() and grid.unknown.any()
    assert "nodes" in res.output
    from toponav.io.route_geojson import load_route_geojson

    assert load_route_geojson(tmp_path / "route.geojson") == tm


def test_scale_points_match_resolution(plan_png, tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert runner.invoke(build_app, ["floorplan", str(plan_png), "--resolution", "0.05", "-o", str(a)]).exit_code == 0
    sp = "10,20,210,20,10.0"  # 200 px = 10 m
    assert runner.invoke(build_app, ["floorplan", str(plan_png), "--scale-points", sp, "-o", str(b)]).exit_code == 0
    assert TopoMap.load(a).to_json()["nodes"] == TopoMap.load(b).to_json()["nodes"]


def test_errors(plan_png, tmp_path):
    out = str(tmp_path / "x.json")
    res = runner.invoke(build_app, ["floorplan", str(plan_png), "-o", out])
    assert isinstance(res.exception, ConfigError)
    res = runner.invoke(
        build_app, ["floorplan", str(plan_png), "--resolution", "0.05", "--scale-points", "1,2,3", "-o", out]
    )
    assert isinstance(res.exception, ConfigError)
    res = runner.invoke(build_app, ["floorplan", str(plan_png), "--resolution", "2.0", "-o", out])
    assert isinstance(res.exception, FloorPlanError) and "scale" in str(res.exception)
    bad = tmp_path / "bad.yaml"
    bad.write_text("lost: [50.0, 50.0]\n")
    res = runner.invoke(
        build_app, ["floorplan", str(plan_png), "--resolution", "0.05", "--places", str(bad), "-o", out]
    )
    assert isinstance(res.exception, FloorPlanError) and "outside the building" in str(res.exception)
    bad.write_text("a: [1, 2, 3, 4]\n")
    res = runner.invoke(
        build_app, ["floorplan", str(plan_png), "--resolution", "0.05", "--places", str(bad), "-o", out]
    )
    assert isinstance(res.exception, ConfigError) and "bad.yaml" in str(res.exception)
    assert not Path(out).exists()
