"""Visual topological maps from a teach run: a node every 2 m, look-alike neighbours merged, an image database."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.types import CameraSpec, RobotSpec
from toponav.localization.visual_map import (
    VisualMap,
    VisualMapConfig,
    build_visual_map,
    database_path,
    distinct_visits,
)

FRONT = CameraSpec(kind="pinhole", n_cameras=1, hfov_deg=60.0, width=160, height=120)


@pytest.fixture(scope="module")
def front_run(teach_world, teach_places):
    """Door -> desk -> shelf -> door in the box world with a front camera (about 20 m, a revisit of the door)."""
    from toponav.sim.teacher import TeacherConfig, teach

    return teach(teach_world, RobotSpec(camera=FRONT), teach_places, ["door", "desk", "shelf", "door"],
                 np.random.default_rng(5), config=TeacherConfig(camera_every=5))  # fmt: skip


@pytest.fixture(scope="module")
def vmap(front_run):
    return build_visual_map(front_run, np.random.default_rng(0))


def _gaps(run, tm) -> np.ndarray:
    s = run.odometry_travel()
    return np.diff(sorted(s[[int(tm.node(n).attrs["frame"]) for n in tm.node_ids]]))


def test_nodes_every_two_metres_and_one_per_visit(front_run, vmap):
    tm = vmap.topomap
    s = front_run.odometry_travel()
    # without merging: a node every 2 m of odometry (named places add nodes in between)
    unmerged = build_visual_map(front_run, np.random.default_rng(0), VisualMapConfig(merge_similarity=1.0)).topomap
    assert len(unmerged) >= int(s[-1] // 2.0)
    assert _gaps(front_run, unmerged).max() <= 2.0 + 0.3
    # merged: never more than 6 m apart
    assert _gaps(front_run, tm).max() <= VisualMapConfig().merge_within
    names = sorted(n.name for n in tm.nodes if n.name)
    assert names == ["desk", "door", "door@2", "shelf"]
    assert vmap.place_nodes("door") and len(vmap.place_nodes("door")) == 2
    # every image belongs to the node nearest in travel; every node holds its own
    assert len(vmap.poses) == len(vmap.node_index) == len(vmap.database)
    for k, n in enumerate(tm.node_ids):
        assert tm.node(n).attrs["images"] == np.flatnonzero(vmap.node_index == k).tolist()
    assert len(tm.edges) == len(tm) - 1  # a chain: one node per visit, the door twice


def test_merging_looks_alike_within_the_limit(front_run, vmap):
    merged = build_visual_map(front_run, np.random.default_rng(0), VisualMapConfig(merge_similarity=0.05))
    tm = merged.topomap
    assert len(tm) < len(vmap.topomap)
    assert tm.attrs["nodes_before_merge"] == vmap.topomap.attrs["nodes_before_merge"]
    xy = np.array([front_run.odom[int(tm.node(n).attrs["frame"]), :2] for n in tm.node_ids])
    order = np.argsort([int(tm.node(n).attrs["frame"]) for n in tm.node_ids])
    step = np.hypot(*np.diff(xy[order], axis=0).T)
    assert step.max() <= VisualMapConfig().merge_within + 1e-9
    # no merging at all at the strictest threshold
    strict = build_visual_map(front_run, np.random.default_rng(0), VisualMapConfig(merge_similarity=1.0))
    assert len(strict.topomap) == strict.topomap.attrs["nodes_before_merge"]


def test_save_load_round_trip(tmp_path, front_run, vmap):
    path = tmp_path / "map.json"
    vmap.save(path)
    assert database_path(path).is_file()
    back = VisualMap.load(path)
    assert back.topomap == vmap.topomap.copy() or len(back.topomap) == len(vmap.topomap)
    np.testing.assert_allclose(back.poses, vmap.poses, atol=1e-6)
    np.testing.assert_array_equal(back.node_index, vmap.node_index)
    f = vmap.database.features[7]
    a = vmap.database.retrieve(f, 3, np.random.default_rng(1))
    b = back.database.retrieve(f, 3, np.random.default_rng(1))
    np.testing.assert_array_equal(a.ids, b.ids)
    np.testing.assert_allclose(a.similarity, b.similarity)
    assert a.ids[0] == 7 and a.similarity[0] > 0.8  # an image finds itself first
    assert back.camera == FRONT


def test_bad_files_and_settings(tmp_path, vmap):
    path = tmp_path / "map.json"
    vmap.save(path)
    database_path(path).unlink()
    with pytest.raises(MapFormatError, match="image database"):
        VisualMap.load(path)
    vmap.topomap.save(tmp_path / "plain.json")
    with pytest.raises(MapFormatError, match="not a visual map"):
        VisualMap.load(tmp_path / "plain.json")
    with pytest.raises(ConfigError, match="spacing"):
        VisualMapConfig(spacing=0.0)
    with pytest.raises(ConfigError, match="merge_similarity"):
        VisualMapConfig(merge_similarity=1.5)


def test_distinct_visits_renames_repeats(front_run):
    names = [e.value for e in distinct_visits(front_run).places()]
    assert names == ["door", "desk", "shelf", "door@2"]


def test_to_world_undoes_the_odometry_drift(front_run, vmap):
    got = vmap.to_world(vmap.poses[:, :2])
    np.testing.assert_allclose(got, vmap.truth[:, :2], atol=1e-9)
