"""A photograph is not a floor plan: refused with its statistics unless forced."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import skimage.data

import toponav.cli.main as cli_main
from toponav.core.errors import FloorPlanError
from toponav.maps.floorplan import _as_grey, import_floorplan, photo_reason, plan_image_statistics, read_plan_image

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
PLANS = sorted((DATA / "stage-floorplans").glob("*.png")) + [
    DATA / "willow-garage" / "willow-full-0.05.pgm",
    DATA / "hbrs-brsu-c069" / "map.pgm",
    *sorted((DATA / "nav2-bringup-maps").glob("*.pgm")),
]
PHOTOS = ["coffee", "astronaut", "camera", "chelsea", "rocket", "grass", "gravel", "coins", "page"]


def _grey(name: str) -> np.ndarray:
    a = getattr(skimage.data, name)()
    if a.dtype != np.uint8:
        a = (a * 255 if a.max() <= 1 else a).astype(np.uint8)
    return _as_grey(a)[0]


@pytest.mark.parametrize("name", PHOTOS)
def test_photographs_look_like_photographs(name):
    assert photo_reason(plan_image_statistics(_grey(name))) is not None


@pytest.mark.skipif(not (DATA / "stage-floorplans").is_dir(), reason="needs ../shared/data")
@pytest.mark.parametrize("path", PLANS, ids=lambda p: p.name)
def test_plans_do_not_look_like_photographs_even_as_jpeg(path):
    if not path.is_file():
        pytest.skip(f"{path} absent")
    g = np.clip(np.rint(read_plan_image(path)), 0, 255).astype(np.uint8)
    st = plan_image_statistics(g)
    assert photo_reason(st) is None and st["entropy_bits"] < 3.0 and st["paper_share"] > 0.75, st
    ok, buf = cv2.imencode(".jpg", g, [cv2.IMWRITE_JPEG_QUALITY, 70])
    assert photo_reason(plan_image_statistics(cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE))) is None


def test_a_drawn_plan_is_paper_and_ink():
    g = np.full((200, 300), 255, np.uint8)
    g[20:24, 20:280] = g[176:180, 20:280] = g[20:180, 20:24] = g[20:180, 276:280] = g[20:120, 150:153] = 0
    st = plan_image_statistics(g)
    assert st["entropy_bits"] < 1.0 and st["paper_share"] > 0.99 and st["stroke_share"] > 0.8


def test_coffee_at_0_2_m_per_px_is_refused_unless_forced(tmp_path, capsys):
    img = tmp_path / "coffee.png"
    cv2.imwrite(str(img), skimage.data.coffee()[:, :, ::-1])
    with pytest.raises(FloorPlanError, match="photograph"):
        import_floorplan(img, 0.2)
    rc = cli_main.main(["build", "floorplan", str(img), "--resolution", "0.2", "-o", str(tmp_path / "m.json")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("error: ") and "photograph" in err and "--force" in err
    assert "entropy" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "m.json").exists()
    plan = import_floorplan(img, 0.2, force=True)
    assert plan.stats["forced"] and plan.stats["looks"]["entropy_bits"] > 4.0
