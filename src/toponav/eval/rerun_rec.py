"""Rerun recordings of runs: the map, the scan, the particles, the estimate and the truth over time.

``toponav run SCENARIO --rerun OUT.rrd`` and ``toponav log localize ... --rerun OUT.rrd`` write a
Rerun file (open it with ``rerun OUT.rrd``); needs the ``rerun`` extra (``pip install
'toponav[rerun]'``). The recorders are observers fed by the runner
(:class:`~toponav.eval.runner.TrialObserver`) and by :func:`~toponav.localization.log_localize.localize_log`;
nothing below the harness imports Rerun.

Entities (``seed<S>/`` in front of each for a scenario run, one subtree per trial):

- ``world/map`` (static): the world the simulated robot lives in, as an image;
  ``world/m`` (static) maps metres of the world frame onto it, and everything under it is in metres:
  ``world/m/truth`` (true pose, a point and a heading arrow), ``world/m/scan`` (scan end points),
  ``world/m/trail`` (the true path so far, every :data:`TRAIL_EVERY` steps).
- ``map/map`` and ``map/m`` likewise for the prior (the plan, the sketch, the grid):
  ``map/m/places`` (static, labelled), ``map/m/graph`` (static: the method's topological map, when it
  builds one), ``map/m/estimate``, ``map/m/particles`` (at most :data:`MAX_PARTICLES`),
  ``map/m/path`` (the planned path, logged when it changes).
- ``task`` (a text log line at each task's start and end), ``error_m`` (localization error when the
  prior is the world map).

Timelines: ``sim_time`` (the run's clock, seconds of simulated or log time) and ``step``.
"""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from toponav.core.errors import ToponavError
from toponav.core.fileio import atomic_path
from toponav.eval.runner import StepView, TrialObserver
from toponav.maps.grid import OccupancyGrid

#: Particles logged per step, at most (an even subsample of the cloud).
MAX_PARTICLES = 1000
#: The true path is logged again every this many steps.
TRAIL_EVERY = 10
#: Scan end points logged per scan, at most.
MAX_BEAMS = 720


def import_rerun():
    """The ``rerun`` module, or one clear error naming the extra to install."""
    try:
        import rerun
    except ImportError:
        raise ToponavError("--rerun: needs the rerun extra; install it with: pip install 'toponav[rerun]'") from None
    return rerun


def grid_image(grid: OccupancyGrid) -> np.ndarray:
    """``(rows, cols)`` uint8 picture of ``grid``, top row first: free white, occupied black, unknown grey."""
    img = np.full(grid.shape, 200, dtype=np.uint8)
    img[grid.free] = 255
    img[grid.occupied] = 0
    return np.ascontiguousarray(img[::-1])


def metric_to_pixels(grid: OccupancyGrid) -> tuple[np.ndarray, np.ndarray]:
    """``(mat3x3, translation)`` taking a map-frame point [m] to the pixel of :func:`grid_image`."""
    geo = grid.geometry
    ox, oy, yaw = (float(v) for v in geo.origin)
    c, s = np.cos(-yaw), np.sin(-yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    scale = np.diag([1.0 / geo.resolution, -1.0 / geo.resolution, 1.0])
    mat = scale @ rot
    trans = np.array([0.0, float(geo.shape[0]), 0.0]) - mat @ np.array([ox, oy, 0.0])
    return mat, trans


def _even(a: np.ndarray, n: int) -> np.ndarray:
    if len(a) <= n:
        return a
    return a[np.linspace(0, len(a) - 1, n).round().astype(int)]


def _heading(pose: np.ndarray, length: float) -> np.ndarray:
    return np.array([[length * np.cos(pose[2]), length * np.sin(pose[2])]])


class RerunLog:
    """A Rerun recording stream writing one file; :meth:`close` finishes it, :meth:`abort` drops it.

    The stream goes to a temporary file beside ``path`` as it is logged (nothing piles up in
    memory), which replaces ``path`` when the recording closes: the file appears whole.
    """

    def __init__(self, path: str | Path, application: str = "toponav", recording_id: str | None = None) -> None:
        self.rr = import_rerun()
        self.rec = self.rr.RecordingStream(application, recording_id=recording_id or str(uuid.uuid4()))
        self.rr.set_log_time_enabled(False, recording=self.rec)
        self.path = Path(path)
        self._stack = contextlib.ExitStack()
        tmp = self._stack.enter_context(atomic_path(self.path))
        self.rec.save(str(tmp))

    def log(self, entity: str, *items, static: bool = False) -> None:
        self.rec.log(entity, *items, static=static)

    def set_time(self, t: float, step: int) -> None:
        self.rec.set_time("sim_time", duration=float(t))
        self.rec.set_time("step", sequence=int(step))

    def log_grid(self, root: str, grid: OccupancyGrid) -> None:
        """The grid as an image at ``root/map`` and the metres-to-pixels transform at ``root/m``."""
        rr = self.rr
        self.log(f"{root}/map", rr.Image(grid_image(grid)), static=True)
        mat, trans = metric_to_pixels(grid)
        self.log(f"{root}/m", rr.Transform3D(translation=trans, mat3x3=mat), static=True)

    def log_pose(self, entity: str, pose: np.ndarray, color, radius: float) -> None:
        rr = self.rr
        self.log(
            entity,
            rr.Points2D(pose[None, :2], radii=radius, colors=[color]),
            rr.Arrows2D(origins=pose[None, :2], vectors=_heading(pose, 2.5 * radius), colors=[color]),
        )

    def log_scan(self, entity: str, pose: np.ndarray, scan) -> None:
        """The scan's end points in the frame ``pose`` (``T_frame_base``) lies in."""
        pts = _even(scan.endpoints(), MAX_BEAMS)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        xy = pts @ np.array([[c, s], [-s, c]]) + pose[:2]
        self.log(entity, self.rr.Points2D(xy, radii=0.04, colors=[[220, 40, 40]]))

    def log_particles(self, entity: str, particles: np.ndarray) -> None:
        p = _even(np.asarray(particles)[:, :3], MAX_PARTICLES)
        self.log(entity, self.rr.Points2D(p[:, :2], radii=0.05, colors=[[30, 120, 230]]))

    def close(self) -> None:
        """Finish the file and move it into place."""
        self.rec.flush()
        self.rec.disconnect()
        self._stack.close()

    def abort(self) -> None:
        """End the stream and remove the unfinished file (``path`` stays as it was)."""
        self.rec.disconnect()
        self._stack.__exit__(RuntimeError, RuntimeError("recording aborted"), None)


def _graph_strips(tm) -> tuple[np.ndarray, list[np.ndarray], list[str]]:
    nodes = np.array([n.xy for n in tm.nodes], dtype=np.float64).reshape(-1, 2)
    labels = [n.id for n in tm.nodes]
    strips = [np.asarray(e.path, dtype=np.float64)[:, :2] for e in tm.edges]
    return nodes, strips, labels


class TrialRecorder(TrialObserver):
    """Logs one trial of a scenario run into a :class:`RerunLog` under ``seed<S>/``."""

    def __init__(self, out: RerunLog, seed: int) -> None:
        self.out = out
        self.root = f"seed{int(seed)}"
        self._path_id: int | None = None
        self._trail: list[np.ndarray] = []
        self._same_frame = False
        self._radius = 0.25
        self._step = 0

    def on_start(self, scenario, seed, simulator, navigator) -> None:
        rr, r = self.out.rr, self.root
        self._same_frame = bool(scenario.same_frame)
        self._radius = float(scenario.robot.radius)
        self.out.log_grid(f"{r}/world", scenario.world)
        if scenario.prior.grid is not None:
            self.out.log_grid(f"{r}/map", scenario.prior.grid)
        names = sorted(scenario.places)
        if names:
            for frame in ("world", "map"):
                xy = np.array([getattr(scenario.places[n], "world" if frame == "world" else "prior") for n in names])
                self.out.log(f"{r}/{frame}/m/places", rr.Points2D(xy, labels=names, radii=0.15,
                                                                    colors=[[0, 150, 60]]), static=True)  # fmt: skip
        from toponav.topology.graph import TopoMap

        for attr in ("topomap", "graph"):
            tm = getattr(navigator, attr, None)
            if isinstance(tm, TopoMap) and len(tm):
                nodes, strips, labels = _graph_strips(tm)
                self.out.log(f"{r}/map/m/graph/nodes", rr.Points2D(nodes, labels=labels, radii=0.12,
                                                                     colors=[[240, 160, 0]]), static=True)  # fmt: skip
                if strips:
                    self.out.log(f"{r}/map/m/graph/edges", rr.LineStrips2D(strips, colors=[[240, 160, 0]]),
                                 static=True)  # fmt: skip
                break

    def on_task_start(self, task_index: int, task: str) -> None:
        self.out.log(f"{self.root}/task", self.out.rr.TextLog(f"task {task_index}: go to {task}"))

    def on_step(self, v: StepView) -> None:
        out, rr, r = self.out, self.out.rr, self.root
        out.set_time(v.t, v.step)
        self._step = v.step
        out.log_pose(f"{r}/world/m/truth", v.truth, [0, 0, 0], self._radius)
        if v.observation.scan is not None:
            out.log_scan(f"{r}/world/m/scan", v.truth, v.observation.scan)
        if v.estimate is not None and np.all(np.isfinite(v.estimate)):
            out.log_pose(f"{r}/map/m/estimate", v.estimate, [30, 120, 230], self._radius)
            if self._same_frame:
                out.log(f"{r}/error_m", rr.Scalars(float(np.hypot(*(v.estimate[:2] - v.truth[:2])))))
        tel = v.navigator.telemetry()
        parts = tel.get("particles")
        if parts is not None and len(parts):
            out.log_particles(f"{r}/map/m/particles", parts)
        path = tel.get("path")
        if path is not None and id(path) != self._path_id and len(path) > 1:
            self._path_id = id(path)
            out.log(f"{r}/map/m/path", rr.LineStrips2D([np.asarray(path)[:, :2]], colors=[[160, 0, 200]]))
        self._trail.append(v.truth[:2].copy())
        if v.step % TRAIL_EVERY == 0 and len(self._trail) > 1:
            out.log(f"{r}/world/m/trail", rr.LineStrips2D([np.array(self._trail)], colors=[[90, 90, 90]]))

    def on_task_end(self, record: dict[str, Any]) -> None:
        ok = "reached" if record["success"] else f"failed ({record['reason']})"
        self.out.log(f"{self.root}/task", self.out.rr.TextLog(f"task {record['task']}: {record['goal']} {ok}"))

    def on_end(self, result) -> None:
        if len(self._trail) > 1:
            self.out.log(f"{self.root}/world/m/trail",
                         self.out.rr.LineStrips2D([np.array(self._trail)], colors=[[90, 90, 90]]))  # fmt: skip


@contextlib.contextmanager
def scenario_recording(path: str | Path, scenario) -> Iterator[Any]:
    """Yield an observer factory for :func:`~toponav.eval.runner.run_scenario` that records every
    trial into the Rerun file ``path`` (written when the block ends without an error)."""
    out = RerunLog(path, recording_id=f"toponav-run-{scenario.name}")
    ok = False
    try:
        yield lambda seed: TrialRecorder(out, seed)
        ok = True
    finally:
        if ok:
            out.close()
        else:
            out.abort()


class LogRecorder:
    """Logs a :func:`~toponav.localization.log_localize.localize_log` run: the map, each scan at the
    estimate, the particles, the estimate and (where the log has one) the reference pose."""

    def __init__(self, out: RerunLog, grid: OccupancyGrid, particles_every: int = 1) -> None:
        self.out = out
        self.particles_every = max(1, int(particles_every))
        out.log_grid("map", grid)
        self._trail: list[np.ndarray] = []

    def __call__(self, step) -> None:
        out, rr = self.out, self.out.rr
        out.set_time(step.t, step.index)
        est = np.asarray(step.estimate, dtype=np.float64)
        out.log_pose("map/m/estimate", est, [30, 120, 230], 0.25)
        out.log_scan("map/m/scan", est, step.scan)
        if step.index % self.particles_every == 0:
            out.log_particles("map/m/particles", step.particles)
        if step.reference is not None and np.all(np.isfinite(step.reference)):
            ref = np.asarray(step.reference, dtype=np.float64)
            out.log_pose("map/m/truth", ref, [0, 0, 0], 0.25)
            out.log("error_m", rr.Scalars(float(np.hypot(*(est[:2] - ref[:2])))))
            self._trail.append(ref[:2].copy())
            if step.index % TRAIL_EVERY == 0 and len(self._trail) > 1:
                out.log("map/m/trail", rr.LineStrips2D([np.array(self._trail)], colors=[[90, 90, 90]]))


def read_entities(path: str | Path) -> dict[str, dict[str, Any]]:
    """What a Rerun file holds, read back with Rerun's own reader: entity path ->
    ``{"rows": N, "static": bool, "components": [...]}`` (rows summed over the entity's chunks)."""
    rr = import_rerun()
    from rerun.chunk import RrdReader

    del rr
    out: dict[str, dict[str, Any]] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        ent = out.setdefault(chunk.entity_path, {"rows": 0, "static": chunk.is_static, "components": set()})
        ent["rows"] += int(chunk.num_rows)
        names = chunk.to_record_batch().schema.names
        ent["components"].update(n for n in names if ":" in n)
    for ent in out.values():
        ent["components"] = sorted(ent["components"])
    return out
