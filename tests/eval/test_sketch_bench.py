import numpy as np

from toponav.eval.sketch_bench import islands, topologically_consistent, winding_numbers
from toponav.maps.grid import GridGeometry, OccupancyGrid


def _ring_world() -> OccupancyGrid:
    """10 x 10 m room (outer wall) with a 4 x 4 m block in the middle."""
    n = 100
    data = np.zeros((n, n), dtype=np.int8)
    data[:2, :] = data[-2:, :] = data[:, :2] = data[:, -2:] = 100
    data[30:70, 30:70] = 100
    return OccupancyGrid(data, GridGeometry(0.1, (0.0, 0.0, 0.0), (n, n)))


def test_islands_finds_the_inner_block_not_the_outer_wall():
    pts = islands(_ring_world())
    assert pts.shape == (1, 2)
    assert 3.0 <= pts[0, 0] <= 7.0 and 3.0 <= pts[0, 1] <= 7.0


def test_winding_numbers_of_a_square_loop():
    loop = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    w = winding_numbers(loop, np.array([[0.5, 0.5], [2.0, 0.5]]))
    assert w.tolist() == [1, 0]
    assert winding_numbers(loop[::-1], np.array([[0.5, 0.5]])).tolist() == [-1]


def test_paths_around_the_block_on_the_same_and_opposite_sides():
    block = islands(_ring_world())
    a = np.array([[1.0, 5.0], [1.0, 9.0], [9.0, 9.0], [9.0, 5.0]])  # over the top
    b = np.array([[1.0, 5.0], [2.0, 8.5], [8.0, 8.5], [9.0, 5.0]])  # over the top too, another way
    c = np.array([[1.0, 5.0], [1.0, 1.0], [9.0, 1.0], [9.0, 5.0]])  # under the bottom
    assert topologically_consistent(a, b, block)
    assert not topologically_consistent(a, c, block)


def test_bench_smoke_run_writes_table_json_and_figures(tmp_path):
    import json

    from toponav.eval.sketch_bench import SketchSpec, run_sketch_bench

    doc = run_sketch_bench(
        tmp_path, data_dir=None, worlds=["office-loop"], sketches=[SketchSpec("A", "good", 1)],
        methods=("sketch",), trials=1, paths=1, workers=1,
    )  # fmt: skip
    assert doc["format"] == "toponav.bench.sketch"
    assert any("willow" in n for n in doc["notes"])  # no data folder: the real map is left out, and said so
    (row,) = doc["rows"]
    assert row["path"] == "lobby -> lab-1" and row["attempts"] == 1 and row["length_m"] > 10
    assert doc["summary"]["office-loop"]["sketch"]["A"]["attempts"] == 1
    on_disk = json.loads((tmp_path / "sketch_bench.json").read_text())
    assert on_disk["rows"] == doc["rows"]
    for f in ("trajectories_sketch.png", "scales.png", "scenario.yaml", "warp.json"):
        assert (tmp_path / "office-loop" / "sketch-A" / f).is_file()
