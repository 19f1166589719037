"""The browser app's state: maps (bundled, uploaded, drawn) and live runs, each in a private folder.

Nothing here speaks HTTP (:mod:`toponav.web.app` does): a :class:`MapStore` turns uploads into
occupancy grids, a :class:`RunManager` turns a run request into a scenario (written and loaded with
the same checks and errors as ``toponav run``) and runs it in a thread, paced to a chosen speed-up,
with a :class:`LiveObserver` that keeps the latest view of the robot for the page.

Every map and run gets its own folder (mode 0700) under the server's work folder; file names there
are the server's own, never a client's. A run's folder is removed when the run ends (its results,
trajectory PNG and scenario bundle stay in memory); the work folder goes when the server stops.
"""

from __future__ import annotations

import io
import math
import re
import shutil
import tempfile
import threading
import time
import uuid
import zipfile
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from toponav.core.errors import ConfigError, ToponavError
from toponav.eval.runner import StepView, TrialObserver, run_trial
from toponav.eval.scenario import load_scenario
from toponav.maps.grid import OccupancyGrid
from toponav.web.uploads import decode_image, encode_png, safe_name

#: Map kinds: a bundled world's plan, an uploaded floor plan, an uploaded photo of a sketch, a drawn sketch.
MAP_KINDS = ("world", "plan", "sketch", "drawing")
#: Maps kept at once (the oldest go first).
MAX_MAPS = 32
#: Finished runs whose results are kept.
MAX_FINISHED_RUNS = 32
#: The live view is rebuilt at most this often [Hz].
FRAME_HZ = 30.0
#: Particles and scan end points sent per frame, at most.
FRAME_PARTICLES = 300
FRAME_BEAMS = 240
PLACE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,39}$")
#: Speed-ups offered (0 means as fast as the machine goes).
MAX_SPEED = 64.0


class Busy(ToponavError):
    """The server (or this tab) already runs as many runs as it allows."""


class NotFound(ToponavError):
    """No map or run of that id."""


class RunStopped(Exception):
    """Raised inside a run's thread when its page pressed stop."""


def _private_dir(root: Path, prefix: str) -> Path:
    return Path(tempfile.mkdtemp(prefix=prefix, dir=root))  # mkdtemp makes it 0700


def _scrub(text: str, folder: Path, shown: str) -> str:
    """An error message without the private folder's path (the client never sees server paths)."""
    return str(text).replace(str(folder / "upload.png"), shown).replace(str(folder) + "/", "").replace(str(folder), "")


def grid_picture(grid: OccupancyGrid) -> np.ndarray:
    """``(rows, cols)`` uint8 picture of a grid, top row first (free white, walls black, unknown grey)."""
    img = np.full(grid.shape, 205, dtype=np.uint8)
    img[grid.free] = 255
    img[grid.occupied] = 0
    return np.ascontiguousarray(img[::-1])


def grid_info(grid: OccupancyGrid) -> dict[str, Any]:
    """Size [cells], resolution [m] and origin ``[x, y]`` [m] of a grid, for the page's drawings."""
    geo = grid.geometry
    return {"width": int(geo.shape[1]), "height": int(geo.shape[0]), "resolution": float(geo.resolution),
            "origin": [float(geo.origin[0]), float(geo.origin[1])]}  # fmt: skip


@dataclass
class StoredMap:
    """A map the page can navigate on: the prior grid, its picture and where it came from."""

    id: str
    kind: str
    name: str
    folder: Path
    grid: OccupancyGrid
    png: bytes
    world: str | None = None
    """Bundled world name (kind ``world``)."""
    world_places: dict[str, list[float]] = field(default_factory=dict)
    topomap: dict[str, Any] | None = None

    def info(self) -> dict[str, Any]:
        geo = self.grid.geometry
        return {
            "id": self.id,
            "kind": self.kind,
            "name": self.name,
            "width": int(geo.shape[1]),
            "height": int(geo.shape[0]),
            "resolution": float(geo.resolution),
            "origin": [float(geo.origin[0]), float(geo.origin[1])],
            "image": f"/api/maps/{self.id}/image.png",
            "world": self.world,
            "world_places": self.world_places,
        }


def _float_field(value, name: str, *, positive: bool = True) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0):
        raise ConfigError(f"{name}: expected a positive finite number, got {value!r}")
    return v


def parse_scale_points(text: str) -> tuple[float, ...]:
    """``X1,Y1,X2,Y2,DIST`` (pixels, x right, y down; metres) as five finite numbers."""
    parts = [p for p in str(text).replace(" ", "").split(",") if p]
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"scale_points: expected X1,Y1,X2,Y2,DIST, got {text!r}") from None
    if len(vals) != 5 or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"scale_points: expected 5 comma-separated finite numbers X1,Y1,X2,Y2,DIST, got {text!r}")
    return vals


def _world_places(name: str) -> dict[str, list[float]]:
    from toponav.sim.worlds import world_path

    doc = yaml.safe_load((world_path(name) / "places.yaml").read_text())
    return {str(k): [float(v[0]), float(v[1])] for k, v in doc["places"].items()}


class MapStore:
    """Maps by id, each in its own private folder under ``root``."""

    def __init__(self, root: Path, max_maps: int = MAX_MAPS) -> None:
        self.root = root
        self.max_maps = int(max_maps)
        self._maps: OrderedDict[str, StoredMap] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, map_id: str) -> StoredMap:
        with self._lock:
            m = self._maps.get(str(map_id))
        if m is None:
            raise NotFound(f"map: no map {map_id!r} (maps are kept while the server runs, {self.max_maps} at most)")
        return m

    def _add(self, m: StoredMap) -> StoredMap:
        with self._lock:
            self._maps[m.id] = m
            while len(self._maps) > self.max_maps:
                _, old = self._maps.popitem(last=False)
                shutil.rmtree(old.folder, ignore_errors=True)
        return m

    def add_world(self, name: str) -> StoredMap:
        """A bundled world: its plan (walls only) is the map, its places are offered by name."""
        from toponav.io.ros_map import load_ros_map
        from toponav.sim.worlds import list_worlds, world_path

        known = [w.name for w in list_worlds()]
        if name not in known:
            raise ConfigError(f"world: unknown world {name!r}; known: {', '.join(known)}")
        grid = load_ros_map(world_path(name) / "plan.yaml")
        folder = _private_dir(self.root, "map-")
        m = StoredMap(uuid.uuid4().hex[:12], "world", name, folder, grid, encode_png(grid_picture(grid)), world=name,
                      world_places=_world_places(name))  # fmt: skip
        return self._add(m)

    def add_upload(
        self,
        kind: str,
        data: bytes,
        filename: str | None,
        *,
        resolution=None,
        scale_points: str | None = None,
        approx_resolution=None,
        world: str | None = None,
        force: bool = False,
    ) -> StoredMap:
        """Import an uploaded plan, sketch photo or drawing (the image is checked by its content)."""
        if kind not in MAP_KINDS or kind == "world":
            raise ConfigError(f"kind: expected one of plan, sketch, drawing (or world with a world name), got {kind!r}")
        shown = safe_name(filename, "drawing.png" if kind == "drawing" else "upload")
        # Validate every field before the image is decoded or anything is written.
        res = sp = approx = None
        if kind == "plan":
            if (resolution is None) == (scale_points is None):
                raise ConfigError("plan scale: give exactly one of resolution [m/pixel] and scale_points")
            res = None if resolution is None else _float_field(resolution, "resolution")
            sp = None if scale_points is None else parse_scale_points(scale_points)
        else:
            approx = _float_field(0.05 if approx_resolution is None else approx_resolution, "approx_resolution")
        world_places: dict[str, list[float]] = {}
        if world not in (None, "", "own"):
            from toponav.sim.worlds import list_worlds

            known = [w.name for w in list_worlds()]
            if world not in known:
                raise ConfigError(f"world: unknown world {world!r}; known: own, {', '.join(known)}")
            world_places = _world_places(world)
        pixels, _fmt = decode_image(data)
        folder = _private_dir(self.root, "map-")
        try:
            src = folder / "upload.png"
            src.write_bytes(encode_png(pixels))
            if kind == "plan":
                from toponav.maps.floorplan import import_floorplan

                grid = import_floorplan(src, res, scale_points=sp, force=force).grid
            else:
                from toponav.maps.sketch import import_sketch

                grid = import_sketch(src, approx)
        except ToponavError as err:
            shutil.rmtree(folder, ignore_errors=True)
            raise type(err)(_scrub(str(err), folder, shown)) from None
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        m = StoredMap(uuid.uuid4().hex[:12], kind, shown, folder, grid, encode_png(grid_picture(grid)),
                      world=world if world_places else None, world_places=world_places)  # fmt: skip
        return self._add(m)

    def build_topomap(self, map_id: str, robot_radius: float = 0.25) -> dict[str, Any]:
        """The topometric map of a plan (``toponav build floorplan``), as nodes and edges in metres."""
        from toponav.topology.build_floorplan import FloorPlanGraphConfig, build_floorplan_topomap

        m = self.get(map_id)
        if m.kind not in ("plan", "world"):
            raise ConfigError(f"map: a topometric map is built from a floor plan, not a {m.kind}")
        if m.topomap is None:
            t0 = time.perf_counter()
            tm = build_floorplan_topomap(m.grid, {}, FloorPlanGraphConfig(robot_radius=_float_field(
                robot_radius, "robot_radius")))  # fmt: skip
            nodes = [{"id": n.id, "kind": n.kind, "xy": [round(float(v), 3) for v in n.xy]} for n in tm.nodes]
            edges = [
                {"source": e.source, "target": e.target, "path": _rounded(np.asarray(e.path)[:, :2], 3)}
                for e in tm.edges
            ]
            st = tm.attrs.get("stats", {})
            m.topomap = {"nodes": nodes, "edges": edges, "stats": {"nodes": len(nodes), "edges": len(edges),
                         "kinds": st.get("kinds", {}), "build_s": round(time.perf_counter() - t0, 2)}}  # fmt: skip
        return m.topomap

    def close(self) -> None:
        with self._lock:
            for m in self._maps.values():
                shutil.rmtree(m.folder, ignore_errors=True)
            self._maps.clear()


# -- runs ----------------------------------------------------------------------------------
@dataclass
class RunRequest:
    """A validated run request (see :class:`toponav.web.app.RunBody` for the JSON)."""

    map_id: str
    method: str
    places: dict[str, tuple[float, float]]
    start: str
    tasks: list[str]
    world: str = "own"
    theta: float = 0.0
    seed: int = 0
    speed: float = 1.0
    tab: str = ""
    time_per_task_s: float = 300.0
    params: dict[str, Any] = field(default_factory=dict)


def _rounded(a: np.ndarray, nd: int = 2) -> list:
    return np.round(np.asarray(a, dtype=np.float64), nd).tolist()


def _flat_cm(xy: np.ndarray) -> list[int]:
    """``(N, 2)`` points [m] as a flat list of whole centimetres ``[x0, y0, x1, y1, ...]``: what a
    frame carries for its many points (integers are cheap to encode and to send)."""
    return np.rint(np.asarray(xy, dtype=np.float64)[:, :2] * 100.0).astype(np.int64).ravel().tolist()


class LiveObserver(TrialObserver):
    """Keeps the latest view of a running trial for the page and paces the run to its speed-up."""

    def __init__(self, run: LiveRun) -> None:
        self.run = run
        self._last_frame = -1.0
        self._path_id: int | None = None
        self._path: list | None = None
        self._sync_wall = time.perf_counter()
        self._sync_sim = 0.0
        self._speed = run.speed

    def on_step(self, v: StepView) -> None:
        run = self.run
        if run.stop_requested:
            raise RunStopped()
        now = time.perf_counter()
        if run.speed != self._speed:
            self._speed, self._sync_wall, self._sync_sim = run.speed, now, v.t
        if self._speed > 0:
            due = self._sync_wall + (v.t - self._sync_sim) / self._speed
            while now < due and not run.stop_requested:
                time.sleep(min(due - now, 0.05))
                now = time.perf_counter()
        if now - self._last_frame >= 1.0 / FRAME_HZ:
            self._last_frame = now
            run.publish(self._frame(v))

    def _frame(self, v: StepView) -> dict[str, Any]:
        tel = v.navigator.telemetry()
        out: dict[str, Any] = {"type": "frame", "t": round(v.t, 3), "step": v.step, "task": v.task,
                               "task_index": v.task_index, "truth": _rounded(v.truth, 3),
                               "command": [round(v.command.v, 3), round(v.command.w, 3)]}  # fmt: skip
        if v.estimate is not None and np.all(np.isfinite(v.estimate)):
            out["estimate"] = _rounded(v.estimate, 3)
        scan = v.observation.scan
        if scan is not None:
            pts = scan.endpoints(FRAME_BEAMS)
            c, s = math.cos(v.truth[2]), math.sin(v.truth[2])
            out["scan"] = _flat_cm(pts @ np.array([[c, s], [-s, c]]) + v.truth[:2])
        parts = tel.get("particles")
        if parts is not None and len(parts):
            p = np.asarray(parts)
            idx = np.linspace(0, len(p) - 1, min(len(p), FRAME_PARTICLES)).round().astype(int)
            out["particles"] = _flat_cm(p[idx, :2])
        path = tel.get("path")
        if path is not None and len(path) > 1:
            if id(path) != self._path_id:
                self._path_id = id(path)
                self._path = _flat_cm(np.asarray(path)[:, :2])
            out["path"] = self._path
        return out

    def on_task_end(self, record: dict[str, Any]) -> None:
        self.run.task_records.append(record)


@dataclass(eq=False)
class LiveRun:
    """One run of one trial, in its own thread and private folder."""

    id: str
    tab: str
    folder: Path
    scenario: Any
    speed: float
    state: str = "starting"
    error: str | None = None
    stop_requested: bool = False
    seq: int = 0
    frame: dict[str, Any] | None = None
    task_records: list[dict[str, Any]] = field(default_factory=list)
    result: dict[str, Any] | None = None
    trajectory_png: bytes | None = None
    scenario_yaml: str = ""
    bundle: bytes | None = None
    wall_s: float = 0.0
    """Wall time [s] of the closed loop (pacing included, the trajectory picture not)."""
    sim_s: float = 0.0
    frames: int = 0
    prior_map: dict[str, Any] = field(default_factory=dict)
    world_png: bytes = b""
    lock: threading.Lock = field(default_factory=threading.Lock)
    thread: threading.Thread | None = None
    watchers: list = field(default_factory=list)

    def publish(self, frame: dict[str, Any]) -> None:
        with self.lock:
            self.seq += 1
            self.frames += 1
            self.frame = frame
            watchers = list(self.watchers)
        for wake in watchers:
            wake()

    def watch(self, wake) -> None:
        """Call ``wake()`` (from the run's thread) on every new frame and at the end."""
        with self.lock:
            self.watchers.append(wake)

    def unwatch(self, wake) -> None:
        with self.lock:
            if wake in self.watchers:
                self.watchers.remove(wake)

    def latest(self) -> tuple[int, dict[str, Any] | None]:
        with self.lock:
            return self.seq, self.frame

    @property
    def finished(self) -> bool:
        return self.state in ("done", "stopped", "failed")

    def set_speed(self, speed) -> None:
        self.speed = check_speed(speed)

    def info(self) -> dict[str, Any]:
        sc = self.scenario
        out = {"id": self.id, "state": self.state, "error": self.error, "method": sc.method, "speed": self.speed,
               "tasks": list(sc.tasks), "records": self.task_records, "wall_s": round(self.wall_s, 3),
               "sim_s": round(self.sim_s, 3), "frames": self.frames,
               "websocket": f"/api/runs/{self.id}/ws", "prior_map": self.prior_map,
               "world_map": {**grid_info(sc.world), "image": f"/api/runs/{self.id}/world.png"}}  # fmt: skip
        if self.result is not None:
            out["summary"] = self.result["summary"]
            out["trajectory"] = f"/api/runs/{self.id}/trajectory.png"
            out["scenario"] = f"/api/runs/{self.id}/scenario.yaml"
            out["bundle"] = f"/api/runs/{self.id}/scenario.zip"
        return out


def check_speed(speed) -> float:
    """A speed-up in ``[0, MAX_SPEED]``: 1 is real time, 0 as fast as it goes."""
    v = _float_field(speed, "speed", positive=False)
    if not 0.0 <= v <= MAX_SPEED:
        raise ConfigError(f"speed: expected 0 (as fast as possible) or a speed-up up to {MAX_SPEED:g}, got {speed!r}")
    return v


def _bundle(folder: Path) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(folder.iterdir()):
            if p.suffix in (".yaml", ".pgm"):
                z.write(p, f"toponav-run/{p.name}")
    return buf.getvalue()


class RunManager:
    """Starts runs (at most ``max_active`` at once, one per tab) and keeps their results."""

    def __init__(self, root: Path, maps: MapStore, max_active: int = 2) -> None:
        self.root = root
        self.maps = maps
        self.max_active = int(max_active)
        self._runs: OrderedDict[str, LiveRun] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, run_id: str) -> LiveRun:
        with self._lock:
            r = self._runs.get(str(run_id))
        if r is None:
            raise NotFound(f"run: no run {run_id!r}")
        return r

    def active(self) -> list[LiveRun]:
        with self._lock:
            return [r for r in self._runs.values() if not r.finished]

    def scenario_doc(self, req: RunRequest) -> tuple[dict[str, Any], StoredMap]:
        """The scenario a request describes (places checked, world chosen), before any file is written."""
        m = self.maps.get(req.map_id)
        if not req.places:
            raise ConfigError("places: add at least two places (a start and a goal)")
        if len(req.places) > 50:
            raise ConfigError(f"places: at most 50, got {len(req.places)}")
        for name, xy in req.places.items():
            if not PLACE_NAME.match(name):
                raise ConfigError(f"places: {name!r} is not a usable name (letters, digits, - _ . ; at most 40)")
            if len(xy) != 2 or not all(math.isfinite(float(c)) for c in xy):
                raise ConfigError(f"places.{name}: expected [x, y] in metres, got {xy!r}")
        if req.start not in req.places:
            raise ConfigError(f"start: unknown place {req.start!r}; known: {', '.join(req.places)}")
        if not req.tasks:
            raise ConfigError("tasks: give at least one goal place")
        for i, t in enumerate(req.tasks):
            if t not in req.places:
                raise ConfigError(f"tasks[{i}]: unknown place {t!r}; known: {', '.join(req.places)}")
        world = req.world or "own"
        if m.kind == "world":
            world = m.world
        world_xy: dict[str, list[float]] = {}
        if world != "own":
            wp = m.world_places if m.world_places and m.world == world else _world_places_checked(world)
            for name in req.places:
                if name not in wp:
                    raise ConfigError(
                        f"places: {name!r} is not a place of the world {world!r}; name the places after the "
                        f"world's: {', '.join(sorted(wp))}"
                    )
                world_xy[name] = wp[name]
        kind = {"world": "floorplan", "plan": "floorplan", "sketch": "sketch", "drawing": "sketch"}[m.kind]
        doc = {
            "name": f"web {m.kind} {m.name} ({req.method})",
            "world": {"map": "world.yaml" if world != "own" else "prior.yaml"},
            "prior": {"kind": kind, "map": "prior.yaml"},
            "places": {
                n: {"prior": [round(float(xy[0]), 3), round(float(xy[1]), 3)],
                    "world": world_xy.get(n, [round(float(xy[0]), 3), round(float(xy[1]), 3)])}
                for n, xy in req.places.items()
            },  # fmt: skip
            "start": {"place": req.start, "theta": float(req.theta)},
            "tasks": list(req.tasks),
            "method": req.method,
            "params": dict(req.params),
            "seeds": [int(req.seed)],
            "limits": {"time_per_task_s": float(req.time_per_task_s)},
        }
        return doc, m

    def start(self, req: RunRequest) -> LiveRun:
        """Write and load the scenario (the CLI's checks), then start the run's thread."""
        speed = check_speed(req.speed)
        if not isinstance(req.seed, int) or req.seed < 0:
            raise ConfigError(f"seed: expected an integer >= 0, got {req.seed!r}")
        tab = str(req.tab)[:64]
        with self._lock:
            active = [r for r in self._runs.values() if not r.finished]
            if tab and any(r.tab == tab for r in active):
                raise Busy("run: this tab already has a run going; stop it first")
            if len(active) >= self.max_active:
                raise Busy(f"run: the server runs {self.max_active} runs at once; try again when one ends")
        doc, m = self.scenario_doc(req)
        from toponav.io.ros_map import load_ros_map, save_ros_map

        folder = _private_dir(self.root, "run-")
        try:
            save_ros_map(m.grid, folder / "prior.yaml")
            if doc["world"]["map"] == "world.yaml":
                from toponav.sim.worlds import world_path

                world_name = m.world if m.kind == "world" else req.world
                save_ros_map(load_ros_map(world_path(world_name) / "world.yaml"), folder / "world.yaml")
            text = yaml.safe_dump(doc, sort_keys=False)
            (folder / "scenario.yaml").write_text(text)
            scenario = load_scenario(folder / "scenario.yaml")
            bundle = _bundle(folder)
        except ToponavError as err:
            shutil.rmtree(folder, ignore_errors=True)
            raise type(err)(_scrub(str(err), folder, "scenario")) from None
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        run = LiveRun(uuid.uuid4().hex[:12], tab, folder, scenario, speed, scenario_yaml=text, bundle=bundle,
                      prior_map={**grid_info(m.grid), "image": f"/api/maps/{m.id}/image.png"},
                      world_png=m.png if scenario.same_frame else encode_png(grid_picture(scenario.world)))  # fmt: skip
        with self._lock:
            active = [r for r in self._runs.values() if not r.finished]
            if len(active) >= self.max_active or (tab and any(r.tab == tab for r in active)):
                shutil.rmtree(folder, ignore_errors=True)
                raise Busy("run: the server is busy; try again when a run ends")
            self._runs[run.id] = run
            finished = [k for k, r in self._runs.items() if r.finished]
            for k in finished[: max(0, len(finished) - MAX_FINISHED_RUNS)]:
                del self._runs[k]
        run.thread = threading.Thread(target=self._work, args=(run,), name=f"toponav-run-{run.id}", daemon=True)
        run.state = "running"
        run.thread.start()
        return run

    def _work(self, run: LiveRun) -> None:
        sc = run.scenario
        t0 = time.perf_counter()
        final = "failed"
        try:
            trial = run_trial(sc, sc.seeds[0], observer=LiveObserver(run))
            run.wall_s = time.perf_counter() - t0  # the closed loop alone, not the picture below
            run.sim_s = float(trial.truth.shape[0] * sc.dt)
            from toponav.eval.runner import RunResult

            run.result = RunResult(sc, [trial]).to_json()
            from toponav.viz.trajectory import plot_trial

            ok = sum(r["success"] for r in trial.records)
            png = run.folder / "trajectory.png"
            plot_trial(png, world=sc.world, prior=sc.prior.grid,
                       places_world={n: p.world for n, p in sc.places.items()},
                       places_prior={n: p.prior for n, p in sc.places.items()}, goals=list(sc.tasks),
                       truth=trial.truth, estimate=trial.estimate,
                       snapshots=[(s.t, s.particles) for s in trial.snapshots], collisions=trial.collisions,
                       title=f"{sc.method} · seed {trial.seed} · {ok}/{len(trial.records)} tasks",
                       same_frame=sc.same_frame)  # fmt: skip
            run.trajectory_png = png.read_bytes()
            final = "done"
        except RunStopped:
            final = "stopped"
        except ToponavError as err:
            run.error = _scrub(str(err), run.folder, "scenario")
        except Exception as err:  # a bug: the page says so, the server keeps serving
            run.error = f"internal error: {type(err).__name__}: {err}"
        finally:
            if final != "done":
                run.wall_s = time.perf_counter() - t0
            shutil.rmtree(run.folder, ignore_errors=True)
            run.state = final  # last: a finished run has no folder left
            with run.lock:
                watchers = list(run.watchers)
            for wake in watchers:
                wake()

    def stop(self, run_id: str) -> LiveRun:
        run = self.get(run_id)
        run.stop_requested = True
        return run

    def close(self) -> None:
        for r in self.active():
            r.stop_requested = True
        for r in list(self._runs.values()):
            if r.thread is not None:
                r.thread.join(timeout=10)
            shutil.rmtree(r.folder, ignore_errors=True)


def _world_places_checked(name: str) -> dict[str, list[float]]:
    from toponav.sim.worlds import list_worlds

    known = [w.name for w in list_worlds()]
    if name not in known:
        raise ConfigError(f"world: unknown world {name!r}; known: own, {', '.join(known)}")
    return _world_places(name)


class AppState:
    """The server's work folder, maps and runs."""

    def __init__(self, max_runs: int = 2, root: Path | None = None) -> None:
        self.root = Path(tempfile.mkdtemp(prefix="toponav-serve-", dir=root))
        self.maps = MapStore(self.root)
        self.runs = RunManager(self.root, self.maps, max_runs)

    def close(self) -> None:
        self.runs.close()
        self.maps.close()
        shutil.rmtree(self.root, ignore_errors=True)
