"""Coarse-to-fine retrieval: the VLAD shortlist re-ranked by RANSAC-verified matches."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.types import CameraSpec
from toponav.vision.coarse_to_fine import CoarseToFineConfig, ImageDatabase, similarity_of
from toponav.vision.evaluation import QuerySet, evaluate_retrieval
from toponav.vision.retrieval import top1_accuracy

FRONT = CameraSpec(kind="pinhole", n_cameras=1, hfov_deg=60.0, width=160, height=120)


@pytest.fixture(scope="module")
def daylight_case():
    """Two legs of office-comb's route: a reference drive at night, a query drive (offset, wobbling) by day."""
    from toponav.cli.vision_cmd import drive_poses, route_path
    from toponav.eval.scenario import load_scenario
    from toponav.sim.camera import DAYLIGHT, CameraSim
    from toponav.sim.world import World
    from toponav.sim.worlds.catalog import world_path
    from toponav.vision.camera_model import camera_model
    from toponav.vision.features import FeatureExtractor

    sc = load_scenario(world_path("office-comb") / "scenario.yaml")
    sc = replace(sc, tasks=sc.tasks[:2])
    world = World(sc.world)
    path = route_path(sc, world)
    ref = drive_poses(path, world, 0.5, None)
    qry = drive_poses(path, world, 0.5, np.random.default_rng(1), offset=0.25, heading_wobble=np.deg2rad(8.0))
    night = CameraSim(FRONT, world, np.random.default_rng(0))
    day = CameraSim(replace(FRONT, lighting=DAYLIGHT), world, np.random.default_rng(2))
    ref_img = [night.render(p) for p in ref]
    q_img = [day.render(p) for p in qry]
    cam = camera_model(FRONT)
    fx = FeatureExtractor(camera=cam)
    qs = QuerySet("daylight", q_img, qry[:, :2], [fx(im) for im in q_img])
    return ref_img, ref, [fx(im) for im in ref_img], qs, cam, qry[:, 2]


@pytest.fixture(scope="module")
def database(daylight_case):
    return ImageDatabase.train(daylight_case[2], np.random.default_rng(0))


def test_beats_its_shortlist_descriptor_by_day(daylight_case, database):
    _, ref, _, q, _, _ = daylight_case
    assert len(q.images) > 150
    rng = np.random.default_rng(0)
    coarse = np.array([database.coarse(f, 1).best for f in q.features])
    fine = np.array([database.query(f, 1, rng).best for f in q.features])
    acc_coarse = top1_accuracy(q.xy, ref[coarse, :2])
    acc_fine = top1_accuracy(q.xy, ref[fine, :2])
    assert acc_fine >= 0.95 and acc_fine >= acc_coarse + 0.05, (acc_fine, acc_coarse)


def test_the_c2f_row_of_the_evaluation(daylight_case):
    ref_img, ref, ref_f, q, cam, _ = daylight_case
    few = QuerySet("daylight", q.images[::6], q.xy[::6], q.features[::6])
    (res,) = evaluate_retrieval(ref_img, ref[:, :2], [few], np.random.default_rng(0), camera=cam,
                                descriptors=["c2f"], ref_features=ref_f)  # fmt: skip
    assert res.descriptor == "c2f" and res.n_queries == len(few.images) and res.top1_accuracy >= 0.9


def test_similarity_and_headings(daylight_case, database):
    _, ref, ref_f, q, _, heading = daylight_case
    db = database
    r = db.retrieve(ref_f[40], 3, np.random.default_rng(0))
    assert r.ids[0] == 40 and r.similarity[0] > 0.8 and abs(r.dheading[0]) < 1e-9
    assert np.all(np.diff(r.inliers) <= 0) and np.all((r.similarity >= 0) & (r.similarity < 1))
    # the query drive's heading wobbles: the bearing change of the verified matches follows it
    errs = []
    for i in range(20, len(q.features) - 20, 10):
        k = int(np.argmin(np.hypot(*(ref[:, :2] - q.xy[i]).T)))
        got = db.retrieve(q.features[i], 1, np.random.default_rng(0), among=np.array([k]))
        if got.inliers[0] >= 15:
            errs.append(got.dheading[0] - (heading[i] - ref[k, 2]))
    errs = (np.array(errs) + np.pi) % (2 * np.pi) - np.pi
    assert len(errs) >= 10 and np.median(np.abs(errs)) < np.deg2rad(4.0)
    assert similarity_of(32, 8.0) == pytest.approx(0.8)
    blank = db.retrieve(type(ref_f[0]).empty("sift"), 2)
    assert len(blank) == 2 and np.all(blank.similarity == 0)


def test_save_load_and_errors(tmp_path, daylight_case):
    _, _, ref_f, q, _, _ = daylight_case
    db = ImageDatabase.train(ref_f[:30], np.random.default_rng(0), config=CoarseToFineConfig(shortlist=5))
    db.save(tmp_path / "db.npz")
    back = ImageDatabase.load(tmp_path / "db.npz")
    assert back.config == db.config and len(back) == 30
    a = db.query(q.features[10], 3, np.random.default_rng(4))
    b = back.query(q.features[10], 3, np.random.default_rng(4))
    np.testing.assert_array_equal(a.ids, b.ids)
    (tmp_path / "bad.npz").write_bytes(b"not a database")
    with pytest.raises(MapFormatError, match="not an image database"):
        ImageDatabase.load(tmp_path / "bad.npz")
    with pytest.raises(ConfigError):
        CoarseToFineConfig(shortlist=0)
