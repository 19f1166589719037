"""Teach-run folders: exact round trip, atomic replacement, one clear error per broken folder."""

import json
import shutil

import numpy as np
import pytest

from toponav.core.errors import TeachRunError
from toponav.io.teach_run import is_teach_run, load_teach_run, save_teach_run
from toponav.vision.camera_model import camera_model
from toponav.vision.features import FeatureExtractor


def _same(a, b):
    assert len(a) == len(b)
    assert np.array_equal(a.t, b.t) and np.array_equal(a.odom, b.odom) and np.array_equal(a.truth, b.truth)
    assert a.events == b.events and a.camera == b.camera and a.meta == b.meta


def test_round_trip_is_exact(tmp_path, short_teach_run):
    run = short_teach_run
    dest = save_teach_run(run, tmp_path / "run")
    assert is_teach_run(dest) and not is_teach_run(tmp_path)
    back = load_teach_run(dest)
    _same(run, back)
    assert all(np.array_equal(x, y) for x, y in zip(run.images, back.images))
    # Saving again replaces the folder and leaves nothing beside it.
    save_teach_run(back, dest)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_features_round_trip(tmp_path, tiny_teach_run):
    fx = FeatureExtractor(camera=camera_model(tiny_teach_run.camera))
    run = tiny_teach_run.with_features([fx(im) for im in tiny_teach_run.images])
    dest = save_teach_run(run, tmp_path / "run")
    back = load_teach_run(dest, images=False)
    assert back.images is None and len(back.features) == len(run)
    for a, b in zip(run.features, back.features):
        assert np.array_equal(a.descriptors, b.descriptors) and np.array_equal(a.angular_size, b.angular_size)


@pytest.mark.parametrize(
    "breakage, message",
    [
        (lambda d: (d / "teach.json").unlink(), "not a teach run"),
        (lambda d: (d / "teach.json").write_text("{oops"), "not valid JSON"),
        (lambda d: _edit(d, lambda j: j.update(version=99)), "version: expected 1, got 99"),
        (lambda d: _edit(d, lambda j: j.update(format="other")), "format: expected"),
        (lambda d: (d / "frames" / "000004.png").unlink(), r"000004\.png: missing or not a readable image"),
        (lambda d: (d / "frames" / "000002.png").write_bytes(b"nope"), r"000002\.png"),
        (lambda d: _edit(d, lambda j: j["frames"][3].update(odom=[1, 2])), r"frames\[3\]\.odom: expected 3 numbers"),
        (lambda d: _edit(d, lambda j: j["frames"][3].update(t=0.0)), "strictly increasing"),
        (lambda d: _edit(d, lambda j: j["events"].append({"frame": 10_000, "value": "x"})), "frame 10000"),
        (lambda d: shutil.rmtree(d), "no such teach-run folder"),
    ],
)
def test_broken_folder_gives_one_clear_error(tmp_path, tiny_teach_run, breakage, message):
    dest = save_teach_run(tiny_teach_run, tmp_path / "run")
    breakage(dest)
    with pytest.raises(TeachRunError, match=message) as info:
        load_teach_run(dest)
    assert "\n" not in str(info.value)


def _edit(d, change):
    doc = json.loads((d / "teach.json").read_text())
    change(doc)
    (d / "teach.json").write_text(json.dumps(doc))
