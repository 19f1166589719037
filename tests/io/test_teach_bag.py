"""Teach runs through ROS 2 bags written from the simulator (rosbags writes them)."""

import numpy as np
import pytest

from toponav.core.errors import MapFormatError, TeachRunError
from toponav.io.teach_bag import read_teach_bag, write_teach_bag

pytest.importorskip("rosbags")


def test_bag_round_trip(tmp_path, short_teach_run):
    run = short_teach_run
    bag = write_teach_bag(run, tmp_path / "teach_bag")
    back = read_teach_bag(bag, reference_topic="/ground_truth", camera=run.camera)
    assert len(back) == len(run)
    assert np.allclose(back.t, run.t, atol=1e-8)
    assert np.allclose(back.odom, run.odom, atol=1e-9)
    assert np.allclose(back.truth, run.truth, atol=1e-9)
    assert all(np.array_equal(a, b) for a, b in zip(back.images, run.images))
    assert [(e.frame, e.value) for e in back.places()] == [(e.frame, e.value) for e in run.places()]
    assert back.segments() == run.segments()
    # Without a camera model the images' size gives a panorama.
    assert read_teach_bag(bag).camera.width == run.camera.width
    with pytest.raises(MapFormatError, match="exists"):
        write_teach_bag(run, bag)


def test_bad_bags(tmp_path, tiny_teach_run):
    with pytest.raises(TeachRunError, match="no such bag"):
        read_teach_bag(tmp_path / "missing")
    (tmp_path / "x.bag").write_bytes(b"not a bag")
    with pytest.raises(TeachRunError, match="not a readable bag"):
        read_teach_bag(tmp_path / "x.bag")
    bag = write_teach_bag(tiny_teach_run, tmp_path / "b")
    with pytest.raises(TeachRunError, match="no image topic '/nope'"):
        read_teach_bag(bag, image_topic="/nope")
    with pytest.raises(TeachRunError, match="is a nav_msgs/msg/Odometry"):
        read_teach_bag(bag, image_topic="/odom")
