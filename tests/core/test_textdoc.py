"""User YAML/JSON with bounds: deep nesting and alias bombs are typed errors, fast."""

from __future__ import annotations

import json
import time

import pytest
import yaml

from toponav.core.errors import MapFormatError, ScenarioError
from toponav.core.textdoc import MAX_DEPTH, load_json, load_yaml

BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True)
)


def test_plain_documents_load_as_safe_load_does():
    text = "name: x\nplaces: {a: [1.0, 2], b: {prior: [3, 4]}}\nlist: [1, 'a[b', \"c{d\"]\n# [[[[ a comment\n"
    assert load_yaml(text, "f.yaml") == yaml.safe_load(text)
    shared = "base: &b {x: 1}\nuse: *b\n"
    assert load_yaml(shared, "f.yaml") == {"base": {"x": 1}, "use": {"x": 1}}
    assert load_json('{"a": [1, {"b": "[[[["}]}', "f.json") == {"a": [1, {"b": "[[[["}]}
    assert load_yaml("", "f.yaml") is None


@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 100_000])
def test_deep_nesting_is_refused_fast(depth):
    t0 = time.perf_counter()
    with pytest.raises(MapFormatError, match=f"f.json: nested {depth} levels deep"):
        load_json("[" * depth + "]" * depth, "f.json")
    with pytest.raises(ScenarioError, match="s.yaml: nested"):
        load_yaml("{a: " * depth + "1" + "}" * depth, "s.yaml", ScenarioError)
    assert time.perf_counter() - t0 < 1.0
    assert load_json("[" * MAX_DEPTH + "]" * MAX_DEPTH, "ok.json") is not None


def test_deep_block_yaml_is_refused_fast():
    text = "".join(" " * i + f"k{i}:\n" for i in range(3000))
    t0 = time.perf_counter()
    with pytest.raises(MapFormatError, match="block.yaml: indented 2999 spaces deep"):
        load_yaml(text, "block.yaml")
    assert time.perf_counter() - t0 < 2.0  # 4.5 MB of indentation; libyaml alone took 0.65 s to give up
    ok = "".join(" " * i + f"k{i}:\n" for i in range(150))
    assert load_yaml(ok, "ok.yaml") is not None


def test_an_alias_bomb_is_refused_before_it_expands():
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError, match=r"bomb.yaml: expands to \d+ values through its aliases"):
        load_yaml(BOMB, "bomb.yaml", ScenarioError)
    assert time.perf_counter() - t0 < 0.5


def test_the_parsers_use_it(tmp_path):
    from toponav.eval.scenario import load_scenario
    from toponav.io.ros_map import load_ros_map
    from toponav.io.route_geojson import load_route_geojson
    from toponav.topology.graph import TopoMap

    (tmp_path / "bomb.yaml").write_text(BOMB + "image: *i\n")
    with pytest.raises(MapFormatError, match="aliases"):
        load_ros_map(tmp_path / "bomb.yaml")
    with pytest.raises(ScenarioError, match="aliases"):
        load_scenario(tmp_path / "bomb.yaml")
    deep = "[" * 50_000 + "]" * 50_000
    (tmp_path / "deep.json").write_text(deep)
    for load in (TopoMap.load, load_route_geojson):
        with pytest.raises(MapFormatError, match="nested 50000 levels deep"):
            load(tmp_path / "deep.json")
    assert json.loads("[" * 10 + "]" * 10) is not None
