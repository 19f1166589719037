import cv2
import numpy as np
import pytest
import yaml

from toponav.cli.main import main
from toponav.io.ros_map import load_ros_map
from toponav.sim.worlds import world_path


def _drawing(path):
    img = np.full((300, 400), 245, np.uint8)
    cv2.rectangle(img, (20, 20), (380, 280), 30, 3)
    cv2.line(img, (200, 20), (200, 120), 30, 3)
    cv2.line(img, (200, 170), (200, 280), 30, 3)  # a door between the two rooms
    cv2.imwrite(str(path), img)


def test_sketch_import_writes_a_ros_map(tmp_path, capsys):
    _drawing(tmp_path / "s.png")
    s, o, p = (str(tmp_path / f) for f in ("s.png", "s.yaml", "p.png"))
    rc = main(["sketch", "import", s, "--approx-resolution", "0.05", "-o", o, "--png", p])
    assert rc == 0, capsys.readouterr()
    g = load_ros_map(tmp_path / "s.yaml")
    assert g.resolution == 0.05 and g.shape == (300, 400)
    assert g.free.mean() > 0.5 and g.unknown.any() and g.occupied.any()
    assert (tmp_path / "p.png").stat().st_size > 0


@pytest.mark.parametrize("fill", [255, 0])
def test_sketch_import_of_a_blank_or_black_image_is_one_line(tmp_path, capsys, fill):
    cv2.imwrite(str(tmp_path / "b.png"), np.full((100, 100), fill, np.uint8))
    rc = main(
        ["sketch", "import", str(tmp_path / "b.png"), "--approx-resolution", "0.05", "-o", str(tmp_path / "o.yaml")]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "b.png" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o.yaml").exists()


def test_sketch_synth_writes_a_runnable_scenario(tmp_path, capsys):
    d = world_path("office-loop")
    rc = main(["sketch", "synth", str(d / "world.yaml"), "--walls", str(d / "plan.yaml"), "--quality", "poor",
               "--seed", "2", "-o", str(tmp_path / "sk"), "--start", "lobby", "--tasks", "lab-1,kitchen"])  # fmt: skip
    assert rc == 0, capsys.readouterr()
    doc = yaml.safe_load((tmp_path / "sk" / "scenario.yaml").read_text())
    assert doc["prior"]["kind"] == "sketch" and doc["method"] == "sketch" and doc["tasks"] == ["lab-1", "kitchen"]
    for f in ("sketch.yaml", "sketch.pgm", "warp.json", "sketch.png"):
        assert (tmp_path / "sk" / f).is_file()


@pytest.mark.parametrize(
    "extra, needle",
    [(["--quality", "awful"], "--quality"), (["--tasks", "atlantis"], "atlantis"), (["--start", "nowhere"], "--start")],
)
def test_sketch_synth_bad_input(tmp_path, capsys, extra, needle):
    d = world_path("office-loop")
    rc = main(["sketch", "synth", str(d / "world.yaml"), "-o", str(tmp_path / "sk"), *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and needle in err and len(err.splitlines()) == 1
