"""A seeded sample of ``benchmarks/fuzz.py``: every parser, generated and mutated inputs, no untyped error."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("hypothesis")

FUZZ = Path(__file__).resolve().parents[2] / "benchmarks" / "fuzz.py"


@pytest.fixture(scope="module")
def fuzz():
    spec = importlib.util.spec_from_file_location("toponav_fuzz", FUZZ)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["toponav_fuzz"] = mod
    spec.loader.exec_module(mod)
    return mod


PARSERS = ["ros-map", "scenario", "topomap", "geojson", "carmen", "cmu", "bag", "sketch", "floorplan", "g2o"]


def test_every_parser_is_fuzzed(fuzz):
    assert sorted(fuzz.TARGETS) == sorted(PARSERS)


@pytest.mark.parametrize("parser", PARSERS)
def test_a_seeded_sample_raises_only_typed_errors(fuzz, parser):
    tally = fuzz.run_target(fuzz.TARGETS[parser], 60, seed=19, timeout=5.0)
    assert tally.cases == 60
    assert tally.untyped == 0, tally.examples
    assert tally.hangs == 0, tally.examples
    assert tally.ok + tally.typed == 60 and tally.typed > 0  # the sample does reach the error paths


def test_mutations_are_deterministic_and_change_the_input(fuzz):
    import random

    data = b"image: map.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n"
    a = [fuzz.mutate(data, random.Random(s)) for s in range(20)]
    b = [fuzz.mutate(data, random.Random(s)) for s in range(20)]
    assert a == b and sum(x != data for x in a) >= 18


def test_the_script_prints_its_table(fuzz, capsys):
    assert fuzz.main(["--cases", "20", "--parser", "topomap", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("| parser | cases |") and "| topomap | 20 |" in out
