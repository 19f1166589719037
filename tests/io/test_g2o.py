"""g2o files: round trip, clear errors, and the real INTEL / MIT-B graphs (skipped without the shared data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from toponav.core.errors import MapFormatError
from toponav.core.pose_graph import PoseGraph
from toponav.io.g2o import read_g2o, write_g2o

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "pose-graphs-carlone"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason="../shared/data/pose-graphs-carlone is absent")


def test_round_trip(tmp_path):
    info = np.array([[[50.0, 1.0, 0.0], [1.0, 40.0, 0.5], [0.0, 0.5, 900.0]]] * 2)
    g = PoseGraph(
        [[0, 0, 0], [1.0, 0.1, 0.2], [2.0, 0.3, 0.25]],
        [0, 1],
        [1, 2],
        [[1, 0.1, 0.2], [1, 0.2, 0.05]],
        info,
        ids=[10, 11, 12],
    )
    write_g2o(g, tmp_path / "g.g2o")
    h = read_g2o(tmp_path / "g.g2o")
    assert np.array_equal(h.poses, g.poses) and np.array_equal(h.measurements, g.measurements)
    assert np.array_equal(h.information, g.information) and list(h.ids) == [10, 11, 12]
    assert list(h.i) == [0, 1] and list(h.j) == [1, 2]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("VERTEX_SE2 0 0 0\n", r":1: expected VERTEX_SE2"),
        ("VERTEX_SE2 0 0 0 0\nEDGE_SE3 0 1\n", r":2: unsupported line type"),
        ("VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 7 1 0 0 1 0 0 1 0 1\n", r"vertex 7"),
        ("", r"no VERTEX_SE2"),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0 0 0\nEDGE_SE2 0 1 1 0 0 0 0 0 1 0 1\n", r"positive definite"),
        ("VERTEX_SE2 0 x 0 0\n", r":1: could not convert"),
    ],
)
def test_bad_files_name_the_line(tmp_path, text, match):
    f = tmp_path / "bad.g2o"
    f.write_text(text)
    with pytest.raises(MapFormatError, match=match):
        read_g2o(f)


@needs_data
def test_real_graphs_read_and_mitb_relaxes_to_gtsams_cost():
    from toponav.localization.relaxation import RelaxConfig, gtsam_available, relax

    intel = read_g2o(DATA / "input_INTEL_g2o.g2o")
    assert (len(intel), intel.n_constraints) == (1228, 1483)
    mitb = read_g2o(DATA / "input_MITb_g2o.g2o")
    assert (len(mitb), mitb.n_constraints) == (808, 827)
    r = relax(mitb, RelaxConfig(backend="scipy"))
    assert r.cost < 1e-6 * r.initial_cost
    if gtsam_available():
        ref = relax(mitb, RelaxConfig(backend="gtsam"))
        assert r.cost <= 1.01 * ref.cost
