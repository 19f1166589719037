"""The real page in Debian's Chromium (Playwright): draw a sketch, name places, watch a run; build a plan's map.

Skips without the web extra or without ``/usr/bin/chromium`` (``.ci/run`` installs both).
Screenshots go to the test's tmp folder.
"""

from __future__ import annotations

import os
import socket
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")
sync_api = pytest.importorskip("playwright.sync_api")

CHROMIUM = os.environ.get("TOPONAV_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip
SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
HOSPITAL = SHARED_DATA / "stage-floorplans" / "hospital.png"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).is_file(), reason=f"no Chromium at {CHROMIUM}"),
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    import uvicorn

    from toponav.web.app import create_app

    port = _free_port()
    app = create_app(max_runs=2, work_root=tmp_path_factory.mktemp("serve"))
    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    deadline = time.time() + 20
    while not srv.started and time.time() < deadline:
        time.sleep(0.05)
    assert srv.started, "the server did not start"
    yield f"http://127.0.0.1:{port}"
    srv.should_exit = True
    th.join(timeout=10)


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


@pytest.fixture
def page(browser, server):
    ctx = browser.new_context(viewport={"width": 1400, "height": 1500})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(server + "/")
    pg.wait_for_function("document.getElementById('world-select').options.length > 0")
    yield pg
    ctx.close()
    assert not errors, errors


def _drag(pg, box, a, b) -> None:
    pg.mouse.move(box["x"] + a[0], box["y"] + a[1])
    pg.mouse.down()
    pg.mouse.move(box["x"] + (a[0] + b[0]) / 2, box["y"] + (a[1] + b[1]) / 2, steps=3)
    pg.mouse.move(box["x"] + b[0], box["y"] + b[1], steps=3)
    pg.mouse.up()


def _rectangle(pg, box, x0, y0, x1, y1) -> None:
    for a, b in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))):
        _drag(pg, box, a, b)


# office-loop's corridor loop in canvas pixels at the nominal 0.05 m/px (x = px * 0.05, y = (540 - py) * 0.05):
# outer walls at x 6 and 38 m, y 6 and 20 m; the service core's walls at x 8 and 36 m, y 8 and 18 m.
OUTER = (120, 140, 760, 420)
INNER = (160, 180, 720, 380)
PLACES = {"corridor-southwest": (140, 400), "corridor-southeast": (740, 400), "corridor-northeast": (740, 160)}


def test_draw_sketch_name_places_and_watch_the_sketch_method(page, tmp_path):
    pg = page
    pg.click("button[data-source=drawing]")
    canvas = pg.locator("#draw")
    box = canvas.bounding_box()
    # a stray freehand stroke, undone
    _drag(pg, box, (300, 300), (420, 330))
    pg.click("#undo")
    pg.check("#tool-line")
    _rectangle(pg, box, *OUTER)
    _rectangle(pg, box, *INNER)
    # an eraser pass over empty paper changes nothing that matters; the pen draws on
    pg.click("#tool-eraser")
    _drag(pg, box, (850, 500), (880, 520))
    pg.click("#tool-pen")
    pg.select_option("#draw-world", "office-loop")
    pg.locator("#map-section").screenshot(path=str(tmp_path / "1-drawing.png"))
    pg.click("#use-drawing")
    pg.wait_for_selector("#places-section:not(.hidden)")
    assert "map ready" in pg.inner_text("#map-message")

    view = pg.locator("#map-view").bounding_box()
    for name, (px, py) in PLACES.items():
        pg.mouse.click(view["x"] + px, view["y"] + py)
        pg.fill("#place-name", name)
        pg.press("#place-name", "Enter")
    assert pg.locator("#place-list li").count() == 3
    # one place too many, deleted again
    pg.mouse.click(view["x"] + 440, view["y"] + 400)
    pg.fill("#place-name", "extra")
    pg.press("#place-name", "Enter")
    assert pg.locator("#place-list li").count() == 4
    pg.click("#place-list button[data-place=extra]")
    assert pg.locator("#place-list li").count() == 3
    assert pg.evaluate("Object.keys(window.toponav.places).sort()") == sorted(PLACES)
    # drag a place a little: it moves
    before = pg.evaluate("window.toponav.places['corridor-northeast'].slice()")
    px, py = PLACES["corridor-northeast"]
    _drag(pg, view, (px, py), (px, py + 4))
    after = pg.evaluate("window.toponav.places['corridor-northeast'].slice()")
    assert after[1] < before[1]  # dragged down the screen: south on the map
    pg.locator("#places-section").screenshot(path=str(tmp_path / "2-places.png"))

    assert pg.input_value("#method") == "sketch"
    assert pg.input_value("#run-world") == "office-loop"
    pg.select_option("#speed", "0")
    pg.click("#run")
    pg.wait_for_function("window.toponav.stats.frames >= 10", timeout=60_000)
    first = pg.evaluate("window.toponav.trail[0]")
    moved = "(() => { const t = window.toponav.frame.truth; return Math.hypot(t[0] - X, t[1] - Y) > 1.0; })()"
    pg.wait_for_function(moved.replace("X", str(first[0])).replace("Y", str(first[1])), timeout=60_000)
    pg.locator("#run-section").screenshot(path=str(tmp_path / "3-live.png"))
    pg.wait_for_selector("#results-section:not(.hidden)", timeout=240_000)
    rows = pg.locator("#results tbody tr")
    assert rows.count() == 2
    assert "corridor-southeast" in rows.nth(0).inner_text()
    assert pg.locator("#trajectory").evaluate("img => img.complete && img.naturalWidth > 0") or pg.wait_for_function(
        "document.getElementById('trajectory').naturalWidth > 0")  # fmt: skip
    assert pg.get_attribute("#dl-yaml", "href").endswith("/scenario.yaml")
    pg.locator("#results-section").screenshot(path=str(tmp_path / "4-results.png"))
    pg.screenshot(path=str(tmp_path / "5-page.png"), full_page=True)
    assert (tmp_path / "4-results.png").stat().st_size > 10_000
    # the page drew the run as it went (the view is redrawn between frames too)
    assert pg.evaluate("window.toponav.draws") >= pg.evaluate("window.toponav.stats.frames") / 2


@pytest.mark.realdata
@pytest.mark.skipif(not HOSPITAL.is_file(), reason="shared data absent")
def test_upload_hospital_plan_and_build_the_topometric_map(page, tmp_path):
    pg = page
    pg.click("button[data-source=plan]")
    pg.set_input_files("#plan-file", str(HOSPITAL))
    pg.fill("#plan-resolution", "0.0455")
    pg.click("#upload-plan")
    pg.wait_for_selector("#places-section:not(.hidden)", timeout=60_000)
    assert "hospital.png" in pg.inner_text("#map-title")
    pg.click("#build-topomap")
    pg.wait_for_function("document.getElementById('topomap-stats').textContent.includes('nodes (')", timeout=90_000)
    stats = pg.inner_text("#topomap-stats")
    n_nodes = int(stats.split()[0])
    assert n_nodes >= 40, stats
    assert pg.evaluate("window.toponav.topomap.edges.length") > 40
    pg.locator("#places-section").screenshot(path=str(tmp_path / "hospital-topomap.png"))


def test_bad_uploads_show_one_clear_line(page, tmp_path):
    pg = page
    pg.click("button[data-source=plan]")
    fake = tmp_path / "plan.png"
    fake.write_bytes(b"%PDF-1.4\n" + b"0" * 2000)
    pg.set_input_files("#plan-file", str(fake))
    pg.fill("#plan-resolution", "0.05")
    pg.click("#upload-plan")
    pg.wait_for_function("document.getElementById('map-message').textContent.includes('not an image')")
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    pg.click("button[data-source=sketch]")
    pg.set_input_files("#sketch-file", str(empty))
    pg.click("#upload-sketch")
    pg.wait_for_function("document.getElementById('map-message').textContent.includes('empty')")
    pg.screenshot(path=str(tmp_path / "bad-upload.png"))
    assert pg.locator("#places-section.hidden").count() == 1
