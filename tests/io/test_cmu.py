"""CMU Wean Hall logs and map: O / L lines, units, sensor offset, map layout, bad input."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.se2 import compose
from toponav.io.cmu import read_cmu_log, read_wean_map, wean_angles
from toponav.io.logs import read_log, sniff_log_format

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
WEAN = SHARED_DATA / "cmu-wean-hall"
needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(), reason="../shared/data is absent")


def l_line(robot_cm_rad, ranges_cm, t, offset_cm=25.0) -> str:
    laser = compose(np.array(robot_cm_rad, dtype=float), [offset_cm, 0.0, 0.0])
    vals = [*robot_cm_rad, *laser, *ranges_cm, t]
    return "L " + " ".join(f"{v:.6f}" for v in vals)


def write(tmp_path: Path, name: str, lines, compress: bool = False) -> Path:
    text = "\n".join(lines) + "\n"
    p = tmp_path / name
    p.write_bytes(gzip.compress(text.encode()) if compress else text.encode())
    return p


RANGES_CM = [100.0 + i for i in range(180)]


def test_o_and_l_lines(tmp_path):
    lines = [
        "O -94.234001 -139.953995 -1.342158 0.025863",
        l_line((-94.234001, -139.953995, -1.342158), RANGES_CM, 0.05),
        "O -90.0 -140.0 -1.30 0.1",
        l_line((-90.0, -140.0, -1.30), [8183.0] * 5 + RANGES_CM[5:], 0.12),
    ]
    log = read_cmu_log(write(tmp_path, "robotdata.log.gz", lines, compress=True))
    assert len(log) == 2 and log.reference is None
    np.testing.assert_allclose(log.odom[0], [-0.94234001, -1.39953995, -1.342158])
    np.testing.assert_allclose(log.t, [0.05, 0.12])
    np.testing.assert_allclose(log.odom_t, [0.025863, 0.1])
    np.testing.assert_allclose(log.odom_stream[1], [-0.9, -1.4, -1.3])
    s = log.scans[0]
    np.testing.assert_allclose(s.ranges, np.asarray(RANGES_CM) / 100.0)
    np.testing.assert_allclose(s.T_base_laser, [0.25, 0.0, 0.0], atol=1e-9)
    assert s.angles[0] == pytest.approx(-math.pi / 2) and s.angles[-1] == pytest.approx(math.radians(89.0))
    np.testing.assert_allclose(s.angles, wean_angles())
    # 8183 cm is the SICK no-return code
    s1 = log.scans[1]
    assert s1.range_max == 80.0 and not s1.valid()[:5].any() and s1.valid()[5:].all()
    assert log.report.counts == {"O": 2, "L": 2}


def test_malformed_unknown_and_truncated(tmp_path):
    good = l_line((0.0, 0.0, 0.0), RANGES_CM, 1.0)
    lines = [
        good,
        good.rsplit(" ", 3)[0],  # too short
        good.replace(" 110.000000 ", " 11O.0 ", 1),  # letter O for a zero
        "O 1 2 3",
        "O 1 2 x 4",
        "X 1 2 3",
        "# a comment",
        l_line((10.0, 0.0, 0.0), RANGES_CM, 2.0),
    ]
    log = read_cmu_log(write(tmp_path, "bad.log", lines))
    r = log.report
    assert len(log) == 2
    assert r.malformed == {"L": 2, "O": 2}
    assert r.unknown == {"X": 1} and r.counts["#"] == 1
    assert [n for n, _ in r.examples] == [2, 3, 4, 5]

    many = [l_line((float(i), 0.0, 0.0), RANGES_CM, float(i)) for i in range(30)]
    data = gzip.compress(("\n".join(many) + "\n").encode())
    cut = tmp_path / "cut.log.gz"
    cut.write_bytes(data[: len(data) // 2])
    part = read_cmu_log(cut)
    assert part.report.truncated and 0 < len(part) < 30
    np.testing.assert_allclose(part.t, np.arange(len(part)))


def test_empty_or_useless_log_is_an_error(tmp_path):
    with pytest.raises(MapFormatError, match="empty.log"):
        read_cmu_log(write(tmp_path, "empty.log", []))
    with pytest.raises(MapFormatError, match="only_odom.log"):
        read_cmu_log(write(tmp_path, "only_odom.log", ["O 1 2 3 4", "O 1 2 3 5"]))
    with pytest.raises(ConfigError):
        read_cmu_log(write(tmp_path, "x.log", ["O 1 2 3 4"]), poses="corrected")


def test_read_log_tells_the_formats_apart(tmp_path):
    cmu = write(tmp_path, "a.log", ["O 1 2 3 4", l_line((0.0, 0.0, 0.0), RANGES_CM, 1.0)])
    carmen = write(tmp_path, "b.log", ["# header", "PARAM a b", "ODOM 0 0 0 0 0 0 1 h 1"])
    assert sniff_log_format(cmu) == "cmu" and sniff_log_format(carmen) == "carmen"
    assert read_log(cmu).report.format == "cmu"


def _wean_text(values_by_x: np.ndarray, res_cm: float = 10.0) -> str:
    sx, sy = values_by_x.shape
    head = [
        f"robot_specifications->global_mapsize_x  {sx * res_cm:g}",
        f"robot_specifications->global_mapsize_y  {sy * res_cm:g}",
        f"robot_specifications->resolution {res_cm:g}",
        "robot_specifications->autoshifted_x 0",
        "robot_specifications->autoshifted_y 0",
        "",
        f"global_map[0]: {sx} {sy}",
    ]
    body = [" ".join(f"{v:.3f}" for v in row) for row in values_by_x]
    return "\n".join(head + body) + "\n"


def test_wean_map_layout_and_values(tmp_path):
    # line i is x = i, value j is y = j; values are P(free)
    v = np.array([[1.0, 0.0], [-1.0, 0.25], [0.8, 1.0]])  # sx = 3, sy = 2
    p = tmp_path / "wean.dat.gz"
    p.write_bytes(gzip.compress(_wean_text(v).encode()))
    g = read_wean_map(p)
    assert g.shape == (2, 3) and g.resolution == pytest.approx(0.1)
    assert g.geometry.origin == (0.0, 0.0, 0.0)
    # cell [row = y, col = x]
    assert g.data[0, 0] == 0 and g.data[1, 0] == 100  # x=0: free at y=0, wall at y=1
    assert g.data[0, 1] == -1 and g.data[1, 1] == 75
    assert g.data[0, 2] == 20 and g.data[1, 2] == 0
    assert g.free[0, 0] and g.occupied[1, 0] and g.unknown[0, 1] and g.occupied[1, 1]
    # a point at (x, y) = (0.05, 0.15) m lies in the wall cell
    assert not g.is_free(np.array([[0.05, 0.15]]))[0] and g.is_free(np.array([[0.05, 0.05]]))[0]


def test_wean_map_errors(tmp_path):
    good = _wean_text(np.ones((3, 2)))
    cases = {
        "nosize.dat": good.replace("global_map[0]: 3 2\n", ""),
        "count.dat": good.replace("global_map[0]: 3 2", "global_map[0]: 3 3"),
        "nan.dat": good.replace("1.000 1.000\n", "1.000 abc\n", 1),
        "badsize.dat": good.replace("global_map[0]: 3 2", "global_map[0]: three 2"),
        "junk.dat": "hello world\n",
        "empty.dat": "",
    }
    for name, text in cases.items():
        p = tmp_path / name
        p.write_text(text)
        with pytest.raises(MapFormatError, match=name):
            read_wean_map(p)
    with pytest.raises(MapFormatError, match="absent.dat"):
        read_wean_map(tmp_path / "absent.dat")


@needs_data
@pytest.mark.realdata
def test_real_wean_map():
    g = read_wean_map(WEAN / "map" / "wean.dat.gz")
    assert g.shape == (800, 800) and g.resolution == pytest.approx(0.1)
    assert 45_000 < g.free.sum() < 60_000 and 15_000 < g.occupied.sum() < 25_000
    assert g.unknown.sum() == 466_143  # the -1 cells of the file
    # the long corridor runs along x at y ~ 40 m (the free band of wean.gif)
    assert g.free[400, 300:500].mean() > 0.9


@needs_data
@pytest.mark.realdata
@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_real_wean_log_excerpts(k):
    log = read_log(WEAN / "log" / f"robotdata{k}.log.gz", max_scans=40)
    assert len(log) == 40 and log.report.format == "cmu" and not log.has_reference
    assert log.report.n_malformed == 0 and log.report.n_unknown == 0
    np.testing.assert_allclose(log.scans[0].T_base_laser, [0.25, 0.0, 0.0], atol=1e-5)
    assert log.report.nonmonotonic_times == 0
    assert all(s.ranges.size == 180 for s in log.scans)
