"""Teach priors in scenario files: a teach-run folder, or a teach run driven on the fly.

``prior: {kind: teach, run: DIR}`` loads a folder written by ``toponav teach``
(or converted from a bag); ``prior: {kind: teach, route: [a, b, ...],
lighting: nominal, seed: 0}`` has the simulated teacher
(:func:`toponav.sim.teacher.teach`) drive the route in the scenario's world
with the scenario's robot when the scenario is loaded (the run is kept per
process, so several loads of one scenario teach once).

Places come from the runs' name events: a place's ``prior`` position is the
teach odometry at the frame where its name was typed (the first run's); its
``world`` position is the scenario's ``places.<name>.world`` when given, else
the true position at that frame (a simulated run records it). Places listed
in the scenario but never named while teaching keep their given positions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, ScenarioError, TeachRunError, ToponavError
from toponav.core.rng import make_rng
from toponav.core.teach import TeachRun
from toponav.io.teach_run import load_teach_run
from toponav.maps.grid import OccupancyGrid
from toponav.sim.camera import LIGHTINGS
from toponav.sim.teacher import teach
from toponav.sim.world import World

_TAUGHT: dict[tuple, TeachRun] = {}


_LOADED: dict[tuple, TeachRun] = {}


def load_cached(folder: Path) -> TeachRun:
    """A teach-run folder, read once per process (while unchanged); only its features when it keeps them."""
    index = folder / "teach.json"
    try:
        key = (str(folder.resolve()), index.stat().st_mtime_ns)
    except OSError:
        return load_teach_run(folder)  # raises the clear error
    run = _LOADED.get(key)
    if run is None:
        run = load_teach_run(folder, images=not (folder / "features.npz").is_file())
        if len(_LOADED) > 2:
            _LOADED.clear()
        _LOADED[key] = run
    return run


def lighting_of(value, where: str):
    """A :class:`~toponav.core.types.LightingSpec` from a preset name or a lighting model (None: None)."""
    if value is None:
        return None
    if isinstance(value, str):
        if value not in LIGHTINGS:
            raise ScenarioError(f"{where}: unknown lighting {value!r}; known: {', '.join(LIGHTINGS)}")
        return LIGHTINGS[value]
    return value.spec()


def teach_runs_for(model, path: Path, world: OccupancyGrid) -> tuple[TeachRun, ...]:
    """The teach runs a scenario's ``prior`` names (one), loaded or driven."""
    pm = model.prior
    if (pm.run is None) == (pm.route is None):
        raise ScenarioError(
            f"{path}: prior: a teach prior needs either run (a teach-run folder) or route (place names)"
        )
    if pm.run is not None:
        folder = Path(pm.run).expanduser()
        folder = folder if folder.is_absolute() else path.parent / folder
        try:
            return (load_cached(folder),)
        except TeachRunError as err:
            raise ScenarioError(f"{path}: prior.run: {err}") from None
    if model.robot.camera is None:
        raise ScenarioError(f"{path}: robot.camera: a teach route is driven with a camera; add robot.camera")
    names = list(pm.route)
    missing = [n for n in names if n not in model.places or model.places[n].world is None]
    if missing:
        raise ScenarioError(f"{path}: prior.route: place {missing[0]!r} needs places.{missing[0]}.world to be taught")
    lighting = lighting_of(pm.lighting, f"{path}: prior.lighting")
    robot = model.robot.spec()
    places = {n: np.array(model.places[n].world, dtype=np.float64) for n in names}
    key = (world.data.tobytes().__hash__(), tuple(names), repr(lighting), int(pm.seed), repr(robot))
    run = _TAUGHT.get(key)
    if run is None:
        try:
            run = teach(
                World(world),
                robot,
                places,
                names,
                make_rng(int(pm.seed)),
                lighting=lighting,
                meta={
                    "lighting": pm.lighting
                    if isinstance(pm.lighting, str)
                    else "custom"
                    if pm.lighting
                    else "scenario",
                    "seed": int(pm.seed),
                },
            )
        except (ConfigError, ToponavError) as err:
            raise ScenarioError(f"{path}: prior.route: {err}") from None
        if len(_TAUGHT) > 4:
            _TAUGHT.clear()
        _TAUGHT[key] = run
    return (run,)


def teach_places(model, path: Path, runs: tuple[TeachRun, ...]) -> dict[str, tuple]:
    """Place name -> ``(prior (2,), world (2,))`` from the runs' name events and the scenario's places."""
    out: dict[str, tuple] = {}
    for r, run in enumerate(runs):
        for ev in run.places():
            if ev.value in out:
                continue
            prior_xy = run.odom[ev.frame, :2] if r == 0 else None
            given = model.places.get(ev.value)
            if given is not None and given.world is not None:
                world_xy = np.array(given.world)
            elif run.truth is not None:
                world_xy = run.truth[ev.frame, :2]
            else:
                world_xy = None
            if prior_xy is None or world_xy is None:
                continue
            out[ev.value] = (np.array(prior_xy), np.array(world_xy))
    for name, pm in model.places.items():
        if name in out:
            continue
        if pm.prior is None or pm.world is None:
            raise ScenarioError(
                f"{path}: places.{name}: not named in the teach run, so it needs both prior and world positions"
            )
        out[name] = (pm.prior, pm.world)
    return out


__all__ = ["lighting_of", "teach_places", "teach_runs_for"]
