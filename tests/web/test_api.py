"""The JSON API of ``toponav serve``: maps, bad uploads, runs over the WebSocket."""

from __future__ import annotations

import io
import os
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

from fastapi.testclient import TestClient  # noqa: E402
from PIL import Image  # noqa: E402

from toponav.web.app import create_app  # noqa: E402
from toponav.web.uploads import MAX_UPLOAD_BYTES, safe_name  # noqa: E402


def _png(img: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return buf.getvalue()


def loop_drawing(w: int = 900, h: int = 540) -> np.ndarray:
    """A drawn corridor loop: an outer and an inner rectangle, 3 px black pen on white."""
    img = np.full((h, w), 255, np.uint8)
    for x0, y0, x1, y1 in ((100, 100, 760, 400), (140, 140, 720, 360)):
        img[y0 : y0 + 3, x0:x1] = img[y1 - 3 : y1, x0:x1] = 0
        img[y0:y1, x0 : x0 + 3] = img[y0:y1, x1 - 3 : x1] = 0
    return img


@pytest.fixture
def client(tmp_path):
    app = create_app(max_runs=2, work_root=tmp_path)
    with TestClient(app) as c:
        c.work = Path(app.state.toponav.root)
        yield c


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def test_safe_name():
    assert safe_name("../../etc/passwd") == "passwd"
    assert safe_name("..\\..\\boot.ini") == "boot.ini"
    assert safe_name("a b$c.png") == "a_b_c.png"
    assert safe_name("") == "upload" and safe_name("...") == "upload"


def test_world_map_and_openapi(client):
    r = client.post("/api/maps", data={"kind": "world", "world": "office-loop"})
    assert r.status_code == 201, r.text
    info = r.json()
    assert info["kind"] == "world" and "lobby" in info["world_places"] and info["resolution"] == pytest.approx(0.05)
    png = client.get(info["image"])
    assert png.status_code == 200 and Image.open(io.BytesIO(png.content)).size == (info["width"], info["height"])
    spec = client.get("/openapi.json").json()
    for route in ("/api/maps", "/api/runs", "/api/runs/{run_id}", "/api/maps/{map_id}/topomap"):
        assert route in spec["paths"]
    assert "WS /api/runs/{run_id}/ws" in spec["info"]["description"]  # the WebSocket, which OpenAPI lacks
    r = client.post("/api/maps", data={"kind": "world", "world": "atlantis"})
    assert r.status_code == 400 and "unknown world 'atlantis'" in r.json()["error"]


@pytest.mark.parametrize(
    "name, content, fields, status, words",
    [
        ("empty.png", b"", {"kind": "plan", "resolution": "0.05"}, 400, "empty"),
        ("plan.png", b"%PDF-1.4\n1 0 obj\n<<>>\nendobj\n" * 50, {"kind": "plan", "resolution": "0.05"}, 400,
         "not an image"),
        ("../../etc/passwd", b"root:x:0:0:root:/root:/bin/bash\n", {"kind": "sketch"}, 400, "not an image"),
        ("plan.png", None, {"kind": "plan"}, 400, "exactly one of resolution"),
        ("plan.png", None, {"kind": "plan", "resolution": "-1"}, 400, "resolution"),
        ("plan.png", None, {"kind": "plan", "scale_points": "1,2,3"}, 400, "scale_points"),
        ("plan.png", None, {"kind": "map"}, 400, "kind"),
        ("s.png", None, {"kind": "drawing", "world": "../../etc"}, 400, "unknown world"),
    ],
)  # fmt: skip
def test_bad_uploads(client, tmp_path, name, content, fields, status, words):
    if content is None:
        content = _png(loop_drawing())
    before = _tree(tmp_path)
    r = client.post("/api/maps", data=fields, files={"file": (name, content, "image/png")})
    assert r.status_code == status, r.text
    assert words in r.json()["error"]
    assert str(client.work) not in r.json()["error"]  # no server path in a message
    assert _tree(tmp_path) == before  # nothing left behind, not even in the work folder


def test_upload_too_large_is_refused_before_reading(client, tmp_path):
    before = _tree(tmp_path)
    big = b"\x89PNG\r\n\x1a\n" + b"\0" * (50 * 1024 * 1024)
    r = client.post("/api/maps", data={"kind": "plan", "resolution": "0.05"}, files={"file": ("big.png", big)})
    assert r.status_code == 413 and "over the limit of 20 MB" in r.json()["error"]
    assert _tree(tmp_path) == before
    assert len(big) > MAX_UPLOAD_BYTES


def test_path_name_stays_a_name(client, tmp_path):
    target = (tmp_path / "../../evil.png").resolve()
    r = client.post("/api/maps", data={"kind": "drawing"},
                    files={"file": ("../../evil.png", _png(loop_drawing()), "image/png")})  # fmt: skip
    assert r.status_code == 201, r.text
    assert r.json()["name"] == "evil.png"
    assert not target.exists()
    folders = [p for p in client.work.iterdir() if p.is_dir()]
    assert len(folders) == 1 and oct(folders[0].stat().st_mode & 0o777) == "0o700"
    assert sorted(p.name for p in folders[0].iterdir()) == ["upload.png"]


def _drawing_map(client) -> dict:
    r = client.post("/api/maps", data={"kind": "drawing", "approx_resolution": "0.05"},
                    files={"file": ("drawing.png", _png(loop_drawing()), "image/png")})  # fmt: skip
    assert r.status_code == 201, r.text
    return r.json()


def _corridor_places(info: dict) -> dict[str, list[float]]:
    """Three places in the drawn corridor (pixel positions -> map metres)."""
    res, (ox, oy), h = info["resolution"], info["origin"], info["height"]

    def m(px, py):
        return [ox + px * res, oy + (h - py) * res]

    assert (info["width"], info["height"]) == (900, 540)  # the whole drawing, not cropped
    return {"a": m(121, 270), "b": m(430, 121), "c": m(738, 270)}


def test_run_over_websocket(client, tmp_path):
    info = _drawing_map(client)
    body = {"map": info["id"], "method": "metric", "world": "own", "places": _corridor_places(info),
            "start": "a", "tasks": ["b"], "speed": 0, "tab": "t1", "time_per_task_s": 20}  # fmt: skip
    r = client.post("/api/runs", json=body)
    assert r.status_code == 201, r.text
    run = r.json()
    frames = []
    with client.websocket_connect(run["websocket"]) as ws:
        while True:
            m = ws.receive_json()
            if m["type"] == "end":
                end = m
                break
            frames.append(m)
    assert end["state"] == "done", end
    assert len(frames) >= 2 and frames[-1]["t"] > frames[0]["t"]
    assert {"truth", "scan", "particles", "estimate"} <= set(frames[-1])
    scan = np.array(frames[-1]["scan"]).reshape(-1, 2) / 100.0  # whole centimetres, world frame
    assert len(scan) > 10 and np.all(np.hypot(*(scan - frames[-1]["truth"][:2]).T) < 10.5)
    assert len(end["records"]) == 1 and end["summary"]["tasks"] == 1
    png = client.get(end["trajectory"])
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
    yml = client.get(end["scenario"]).text
    assert "method: metric" in yml and "prior.yaml" in yml
    z = client.get(end["bundle"])
    assert z.status_code == 200 and z.content[:2] == b"PK"
    # the bundle reproduces the run from the CLI's loader, record for record
    import zipfile

    from toponav.eval.runner import run_trial
    from toponav.eval.scenario import load_scenario

    out = tmp_path / "bundle"
    zipfile.ZipFile(io.BytesIO(z.content)).extractall(out)
    sc = load_scenario(out / "toponav-run" / "scenario.yaml")
    again = run_trial(sc, sc.seeds[0]).records
    assert [(r["success"], r["time_s"]) for r in again] == [(r["success"], r["time_s"]) for r in end["records"]]
    # the run's folder is gone; the map's stays
    assert not [p for p in client.work.iterdir() if p.name.startswith("run-")]


def test_run_errors_and_limits(client):
    info = _drawing_map(client)
    places = _corridor_places(info)
    base = {"map": info["id"], "method": "metric", "places": places, "start": "a", "tasks": ["b"], "tab": "t2"}
    r = client.post("/api/runs", json={**base, "tasks": ["nowhere"]})
    assert r.status_code == 400 and "unknown place 'nowhere'" in r.json()["error"]
    r = client.post("/api/runs", json={**base, "method": "teleport"})
    assert r.status_code == 400 and "unknown method 'teleport'" in r.json()["error"]
    assert str(client.work) not in r.json()["error"]
    r = client.post("/api/runs", json={**base, "world": "office-loop"})
    assert r.status_code == 400 and "not a place of the world 'office-loop'" in r.json()["error"]
    r = client.post("/api/runs", json={**base, "speed": 1000})
    assert r.status_code == 400 and "speed" in r.json()["error"]
    r = client.post("/api/runs", json={k: v for k, v in base.items() if k != "start"})
    assert r.status_code == 400 and r.json()["error"] == "start: required field is missing"
    assert client.get("/api/runs/nope").status_code == 404
    # one run per tab, two server-wide
    slow = {**base, "speed": 1, "time_per_task_s": 60}
    first = client.post("/api/runs", json=slow)
    assert first.status_code == 201
    again = client.post("/api/runs", json=slow)
    assert again.status_code == 409 and "this tab" in again.json()["error"]
    second = client.post("/api/runs", json={**slow, "tab": "t3"})
    assert second.status_code == 201
    third = client.post("/api/runs", json={**slow, "tab": "t4"})
    assert third.status_code == 409 and "2 runs at once" in third.json()["error"]
    for rid in (first.json()["id"], second.json()["id"]):
        client.post(f"/api/runs/{rid}/stop")
    deadline = time.time() + 20
    while time.time() < deadline and any(client.get(f"/api/runs/{rid}").json()["state"] == "running"
                                         for rid in (first.json()["id"], second.json()["id"])):  # fmt: skip
        time.sleep(0.1)
    assert client.get(f"/api/runs/{first.json()['id']}").json()["state"] == "stopped"
    assert not [p for p in client.work.iterdir() if p.name.startswith("run-")]


def test_server_folder_is_removed_on_shutdown(tmp_path):
    app = create_app(work_root=tmp_path)
    with TestClient(app) as c:
        assert c.post("/api/maps", data={"kind": "world", "world": "office-loop"}).status_code == 201
        root = Path(app.state.toponav.root)
        assert root.is_dir() and os.stat(root).st_mode & 0o077 == 0
    assert not root.exists()


def test_plan_upload_with_scale_points_and_topomap(client):
    from toponav.io.ros_map import load_ros_map
    from toponav.sim.worlds import world_path
    from toponav.web.service import grid_picture

    plan = grid_picture(load_ros_map(world_path("office-loop") / "plan.yaml"))  # 901 x 541 px at 0.05 m
    # scale points: the image's width, 901 px, is 45.05 m
    r = client.post("/api/maps", data={"kind": "plan", "scale_points": f"0,10,901,10,{901 * 0.05}"},
                    files={"file": ("plan.png", _png(plan), "image/png")})  # fmt: skip
    assert r.status_code == 201, r.text
    info = r.json()
    assert info["kind"] == "plan"
    tm = client.post(f"/api/maps/{info['id']}/topomap").json()
    assert tm["stats"]["nodes"] >= 10 and len(tm["edges"]) >= 10
    xy = np.array([n["xy"] for n in tm["nodes"]])
    assert xy[:, 0].max() < 46 and xy[:, 1].max() < 28  # metres at the plan's scale, not pixels
    # a drawing is no floor plan
    d = _drawing_map(client)
    r = client.post(f"/api/maps/{d['id']}/topomap")
    assert r.status_code == 400 and "floor plan" in r.json()["error"]


def test_sketch_photo_of_a_world(client):
    photo = loop_drawing().astype(np.int16)
    photo = np.clip(photo * 0.8 + 30 + np.random.default_rng(0).normal(0, 6, photo.shape), 0, 255).astype(np.uint8)
    r = client.post("/api/maps", data={"kind": "sketch", "approx_resolution": "0.05", "world": "office-loop"},
                    files={"file": ("photo.jpg", _png(photo), "image/jpeg")})  # fmt: skip
    assert r.status_code == 201, r.text
    info = r.json()
    assert info["world"] == "office-loop" and "lobby" in info["world_places"]
