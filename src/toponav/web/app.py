"""The JSON API and the page of ``toponav serve`` (FastAPI; OpenAPI at ``/docs``).

Every error is ``{"error": "one line"}`` with a 4xx status: the same messages ``toponav`` prints
on the command line. Routes:

- ``GET /`` the page; ``GET /api/worlds`` the bundled worlds; ``GET /api/methods`` the methods.
- ``POST /api/maps`` (multipart: ``kind``, ``file``, scale fields) -> 201 ``{id, ...}``;
  ``GET /api/maps/{id}``, ``GET /api/maps/{id}/image.png``, ``POST /api/maps/{id}/topomap``.
- ``POST /api/runs`` (JSON) -> 201 ``{id, websocket, ...}``; ``GET /api/runs/{id}``;
  ``POST /api/runs/{id}/stop``; ``GET /api/runs/{id}/trajectory.png|scenario.yaml|scenario.zip``;
  ``WS /api/runs/{id}/ws``: frames ``{"type": "frame", t, truth, estimate, scan, particles, path, ...}``
  (``scan``, ``particles`` and ``path`` as flat lists of whole centimetres ``[x0, y0, x1, y1, ...]``)
  then ``{"type": "end", ...run}``; the page sends ``{"speed": S}`` or ``{"stop": true}``.
"""

from __future__ import annotations

import asyncio
import contextlib
from importlib import resources
from pathlib import Path
from typing import Any

from fastapi import FastAPI, File, Form, Request, UploadFile, WebSocket, WebSocketDisconnect
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from toponav.core.errors import ToponavError
from toponav.web.service import AppState, Busy, NotFound, RunRequest
from toponav.web.uploads import MAX_UPLOAD_BYTES

#: Multipart overhead allowed above the upload limit in a request's Content-Length [bytes].
FORM_OVERHEAD = 64 * 1024


class RunBody(BaseModel):
    """A run: a map, the places on it [m, map frame], the start, the goals and the method."""

    map: str = Field(max_length=64, description="Map id from POST /api/maps.")
    method: str = Field("sketch", max_length=40, description="Navigation method (GET /api/methods).")
    world: str = Field("own", max_length=40,
                       description="World the robot lives in: a bundled world's name, or own (the map itself).")
    places: dict[str, tuple[float, float]] = Field(description="Place name -> [x, y] [m] in the map frame.")
    start: str = Field(max_length=40, description="Start place.")
    tasks: list[str] = Field(min_length=1, max_length=20, description="Goal places, in order.")
    theta: float = Field(0.0, description="Start heading [rad].")
    seed: int = Field(0, ge=0, le=2**31 - 1)
    speed: float = Field(1.0, ge=0, le=64, description="Speed-up: 1 real time, 0 as fast as possible.")
    tab: str = Field("", max_length=64, description="The browser tab's id: one run per tab.")
    time_per_task_s: float = Field(300.0, gt=0, le=3600)
    params: dict[str, Any] = Field(default_factory=dict, description="Method parameters.")


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": " ".join(str(message).split())}, status_code=status)


def create_app(max_runs: int = 2, work_root: Path | None = None) -> FastAPI:
    """The app; its state (work folder, maps, runs) lives until the app shuts down."""
    state = AppState(max_runs=max_runs, root=work_root)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        try:
            yield
        finally:
            state.close()

    about = (
        "Draw or upload a map, name places, run a navigation method and watch it live.\n\n"
        "**The run's WebSocket**, `WS /api/runs/{run_id}/ws` (the `websocket` of `POST /api/runs`): the server "
        "sends frames `{\"type\": \"frame\", t, step, task, task_index, truth: [x, y, theta], estimate, scan, "
        "particles, path, command: [v, w], speed, state}` (metres and radians; `truth` and `scan` in the world "
        "frame, the rest in the map frame; `scan`, `particles`, `path` as flat lists of whole centimetres "
        "`[x0, y0, x1, y1, ...]`), at most 30 a second, then one `{\"type\": \"end\", ...}` with the run's "
        "state, records and summary. The page sends `{\"speed\": S}` (0 = as fast as possible, up to 64) or "
        "`{\"stop\": true}`. Errors everywhere are `{\"error\": \"one line\"}` with a 4xx status."
    )
    app = FastAPI(title="toponav", version="1", lifespan=lifespan, description=about)
    app.state.toponav = state

    @app.exception_handler(ToponavError)
    async def _toponav_error(request: Request, err: ToponavError):
        status = 404 if isinstance(err, NotFound) else 409 if isinstance(err, Busy) else 400
        return _error(status, str(err) or type(err).__name__)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, err: RequestValidationError):
        first = err.errors()[0]
        loc = ".".join(str(p) for p in first.get("loc", ()) if p not in ("body", "query", "path"))
        msg = "required field is missing" if first.get("type") == "missing" else first.get("msg", "invalid")
        return _error(400, f"{loc or 'request'}: {msg}")

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, err: StarletteHTTPException):
        return _error(err.status_code, err.detail)

    @app.middleware("http")
    async def _bounded_uploads(request: Request, call_next):
        # Refuse an oversized upload before its body is read (nothing reaches the disk).
        if request.method == "POST" and request.url.path == "/api/maps":
            length = request.headers.get("content-length")
            if length is None:
                return _error(411, "file: the upload must say its Content-Length")
            try:
                n = int(length)
            except ValueError:
                return _error(400, "file: bad Content-Length")
            if n > MAX_UPLOAD_BYTES + FORM_OVERHEAD:
                return _error(413, f"file: {n} bytes is over the limit of {MAX_UPLOAD_BYTES // (1024 * 1024)} MB")
        return await call_next(request)

    static = resources.files("toponav.web") / "static"

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def index() -> HTMLResponse:
        return HTMLResponse((static / "index.html").read_text(encoding="utf-8"))

    app.mount("/static", StaticFiles(directory=str(static)), name="static")

    @app.get("/api/worlds", summary="The bundled worlds and their places")
    def worlds() -> list[dict[str, Any]]:
        from toponav.sim.worlds import list_worlds
        from toponav.web.service import _world_places

        return [{"name": w.name, "description": w.description, "places": _world_places(w.name)} for w in list_worlds()]

    @app.get("/api/methods", summary="The navigation methods and the prior kinds each takes")
    def methods() -> list[dict[str, Any]]:
        from toponav.navigation import NAVIGATORS

        return [{"name": n, "priors": list(NAVIGATORS.get(n).priors)} for n in NAVIGATORS.names()]

    @app.post("/api/maps", status_code=201, summary="Add a map: a bundled world, a plan, a sketch photo or a drawing")
    async def post_map(
        kind: str = Form(description="world | plan | sketch | drawing"),
        file: UploadFile | None = File(None, description="The image (plan, sketch, drawing); at most 20 MB."),  # noqa: B008
        world: str | None = Form(None, description="kind world: its name; sketch/drawing: the world it depicts."),
        resolution: float | None = Form(None, description="plan: metres per pixel."),
        scale_points: str | None = Form(None, description="plan: X1,Y1,X2,Y2,DIST (pixels, y down; metres)."),
        approx_resolution: float | None = Form(None, description="sketch/drawing: nominal metres per pixel."),
    ) -> dict[str, Any]:
        if kind == "world":
            if not world:
                raise ToponavError("world: give the bundled world's name with kind world")
            m = await asyncio.to_thread(state.maps.add_world, world)
            return m.info()
        if file is None:
            raise ToponavError(f"file: required for kind {kind!r}")
        data = await file.read(MAX_UPLOAD_BYTES + 1)
        m = await asyncio.to_thread(
            state.maps.add_upload, kind, data, file.filename, resolution=resolution, scale_points=scale_points,
            approx_resolution=approx_resolution, world=world,
        )  # fmt: skip
        return m.info()

    @app.get("/api/maps/{map_id}", summary="A map's size, scale and picture")
    def get_map(map_id: str) -> dict[str, Any]:
        return state.maps.get(map_id).info()

    @app.get("/api/maps/{map_id}/image.png", summary="The map as a picture (top row first)")
    def map_image(map_id: str) -> Response:
        return Response(state.maps.get(map_id).png, media_type="image/png")

    @app.post("/api/maps/{map_id}/topomap", summary="Build the topometric map of a floor plan")
    def topomap(map_id: str, robot_radius: float = 0.25) -> dict[str, Any]:
        return state.maps.build_topomap(map_id, robot_radius)

    @app.post("/api/runs", status_code=201, summary="Start a run; watch it on its WebSocket")
    def post_run(body: RunBody) -> dict[str, Any]:
        req = RunRequest(map_id=body.map, method=body.method, places=dict(body.places), start=body.start,
                         tasks=list(body.tasks), world=body.world, theta=body.theta, seed=body.seed, speed=body.speed,
                         tab=body.tab, time_per_task_s=body.time_per_task_s, params=dict(body.params))  # fmt: skip
        return state.runs.start(req).info()

    @app.get("/api/runs/{run_id}", summary="A run's state, task records and (at the end) results")
    def get_run(run_id: str) -> dict[str, Any]:
        return state.runs.get(run_id).info()

    @app.post("/api/runs/{run_id}/stop", summary="Stop a run")
    def stop_run(run_id: str) -> dict[str, Any]:
        return state.runs.stop(run_id).info()

    def _finished(run_id: str):
        run = state.runs.get(run_id)
        if run.result is None:
            raise ToponavError(f"run {run_id}: no results (the run is {run.state})")
        return run

    @app.get("/api/runs/{run_id}/trajectory.png", summary="The run's trajectory picture")
    def trajectory(run_id: str) -> Response:
        return Response(_finished(run_id).trajectory_png or b"", media_type="image/png")

    @app.get("/api/runs/{run_id}/world.png", summary="The world the run's robot lives in, as a picture")
    def world_png(run_id: str) -> Response:
        return Response(state.runs.get(run_id).world_png, media_type="image/png")

    @app.get("/api/runs/{run_id}/scenario.yaml", summary="The scenario YAML of the run")
    def scenario_yaml(run_id: str) -> Response:
        run = state.runs.get(run_id)
        return Response(run.scenario_yaml, media_type="application/x-yaml",
                        headers={"Content-Disposition": 'attachment; filename="scenario.yaml"'})  # fmt: skip

    @app.get("/api/runs/{run_id}/scenario.zip", summary="The scenario with its maps: `toponav run scenario.yaml`")
    def scenario_zip(run_id: str) -> Response:
        run = state.runs.get(run_id)
        return Response(run.bundle or b"", media_type="application/zip",
                        headers={"Content-Disposition": 'attachment; filename="toponav-run.zip"'})  # fmt: skip

    @app.websocket("/api/runs/{run_id}/ws")
    async def run_ws(websocket: WebSocket, run_id: str) -> None:
        await websocket.accept()
        try:
            run = state.runs.get(run_id)
        except NotFound as err:
            await websocket.send_json({"type": "error", "error": str(err)})
            await websocket.close(code=4404)
            return

        async def listen() -> None:
            while True:
                msg = await websocket.receive_json()
                if not isinstance(msg, dict):
                    continue
                try:
                    if "speed" in msg:
                        run.set_speed(msg["speed"])
                    if msg.get("stop"):
                        run.stop_requested = True
                except ToponavError as err:
                    await websocket.send_json({"type": "error", "error": str(err)})

        listener = asyncio.create_task(listen())
        loop = asyncio.get_running_loop()
        news = asyncio.Event()

        def wake() -> None:  # called from the run's thread
            with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                loop.call_soon_threadsafe(news.set)

        run.watch(wake)
        last = 0
        try:
            while True:
                news.clear()  # before looking: a frame published after the look sets it again
                seq, frame = run.latest()
                if seq != last and frame is not None:
                    last = seq
                    await websocket.send_json({**frame, "speed": run.speed, "state": run.state})
                    continue
                if run.finished:
                    await websocket.send_json({"type": "end", **run.info()})
                    break
                if listener.done():
                    break
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(news.wait(), timeout=0.25)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            run.unwatch(wake)
            if not run.finished:  # the page went away (its tab closed): its run ends with it
                run.stop_requested = True
            listener.cancel()
            with contextlib.suppress(Exception):
                await websocket.close()

    return app
