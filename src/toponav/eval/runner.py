"""Run a scenario: trials x tasks, each trial a closed loop of simulator and navigator.

Every trial is independent and seeded: the simulator and the navigator get
their own random streams from the trial's seed, so the same scenario and seed
give the same records bit for bit, in any worker process, in any order.
Trials run in parallel worker processes, or on a Ray cluster
(:mod:`toponav.eval.executors`).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from toponav.core.rng import spawn_rngs
from toponav.core.se2 import distance
from toponav.core.types import Command, NavState, Observation
from toponav.eval.metrics import summarize, teach_figures
from toponav.eval.scenario import Scenario
from toponav.localization.log_relocalize import found_index
from toponav.navigation import make_navigator
from toponav.navigation.base import Navigator
from toponav.sim.simulator import Simulator
from toponav.sim.world import World

#: Particles kept per snapshot for plots.
SNAPSHOT_PARTICLES = 300


@dataclass
class Snapshot:
    """The navigator's belief at one instant: time [s] and particles ``(K, 3)`` in the map frame."""

    t: float
    particles: np.ndarray


@dataclass
class TrialResult:
    """One trial: its task records and what the plots need.

    ``truth`` is ``(K, 3)`` ``T_world_base`` per step, the pose each step's observation was
    taken at; ``estimate`` is ``(K, 3)`` ``T_map_base``, the navigator's estimate of that same
    pose after the step (NaN where the navigator had none); ``task_index`` ``(K,)``
    tells which task each step belonged to; ``traces`` holds the navigator's
    per-step scalars (:meth:`~toponav.navigation.base.Navigator.trace`), ``(K,)`` each;
    ``people`` is ``(K, N, 2)``, the positions [m] of the scenario's N people at each
    step's observation (``(0, 0, 2)`` without people).
    """

    seed: int
    records: list[dict[str, Any]]
    truth: np.ndarray
    estimate: np.ndarray
    task_index: np.ndarray
    snapshots: list[Snapshot] = field(default_factory=list)
    collisions: list[tuple[float, float, float]] = field(default_factory=list)
    people: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    traces: dict[str, np.ndarray] = field(default_factory=dict)
    kidnap: dict[str, Any] | None = None
    """With a ``faults.kidnap``: when and where the robot was carried, and how the navigator coped
    (see :func:`kidnap_figures`)."""


#: A re-localization counts once every later estimate is this close [m] to the truth.
RELOCALIZED_WITHIN_M = 0.5


def kidnap_figures(
    t: np.ndarray, err: np.ndarray, lost: np.ndarray, collided: np.ndarray, k0: int, at_s: float
) -> dict[str, Any]:
    """How a navigator coped with being carried away at step ``k0`` (time ``at_s`` [s]).

    ``t``, ``err`` (estimate error [m], NaN where unknown), ``lost`` (the navigator said LOST) and
    ``collided`` (a collision this step) are per step. ``noticed_after_s`` is the time until the
    navigator first said LOST; ``relocalized_after_s`` the time until the error stays within
    :data:`RELOCALIZED_WITHIN_M` to the end (None if it never does); ``collisions_while_lost``
    counts collisions in between.
    """
    out: dict[str, Any] = {"at_s": float(at_s), "noticed_after_s": None, "relocalized_after_s": None}
    hit = k0 + np.flatnonzero(lost[k0:])
    if hit.size:
        out["noticed_after_s"] = round(float(t[hit[0]] - at_s), 6)
    k1 = found_index(err, RELOCALIZED_WITHIN_M, begin=k0)
    if k1 is not None:
        out["relocalized_after_s"] = round(float(t[k1] - at_s), 6)
    out["collisions_while_lost"] = int(collided[k0 : len(t) if k1 is None else k1].sum())
    return out


def _subsample(particles: np.ndarray, rng_seed: int) -> np.ndarray:
    p = np.asarray(particles)
    if len(p) <= SNAPSHOT_PARTICLES:
        return p.copy()
    idx = np.random.default_rng(rng_seed).choice(len(p), SNAPSHOT_PARTICLES, replace=False)
    return p[np.sort(idx)].copy()


def task_record(
    seed: int,
    task_index: int,
    from_place: str,
    goal: str,
    success: bool,
    reason: str,
    sim: Simulator,
    t0: float,
    travelled0: float,
    collisions0: int,
    start_xy: np.ndarray,
    goal_world: np.ndarray,
) -> dict[str, Any]:
    """The figures of one finished task, common to every way of running one (in process, over ROS):
    the simulator's clock, odometer and collision count at the task's start are ``t0``,
    ``travelled0`` and ``collisions0``."""
    return {
        "trial": int(seed),
        "seed": int(seed),
        "task": task_index,
        "from": from_place,
        "goal": goal,
        "success": success,
        "reason": reason,
        "time_s": round(float(sim.t - t0), 6),
        "path_length_m": float(sim.distance_travelled - travelled0),
        "straight_line_m": float(distance(start_xy, goal_world)),
        "final_distance_m": float(distance(sim.truth, goal_world)),
        "collisions": int(sim.collision_count - collisions0),
    }


@dataclass
class StepView:
    """What a :class:`TrialObserver` sees after each closed-loop step of a trial.

    ``truth`` is ``T_world_base`` ``(3,)`` where ``observation`` was taken, at time ``t`` [s];
    ``estimate`` the navigator's ``T_map_base`` after the step (None when it keeps none);
    ``command`` what it answered. ``navigator`` and ``simulator`` are the live objects (read only:
    an observer must not change them, or the run is no longer the scenario's).
    """

    seed: int
    step: int
    t: float
    task_index: int
    task: str
    truth: np.ndarray
    estimate: np.ndarray | None
    observation: Observation
    command: Command
    navigator: Navigator
    simulator: Simulator


class TrialObserver:
    """Watches one trial as it runs (a recorder, a live view); every hook does nothing by default.

    The runner calls :meth:`on_start` once the navigator has its prior and first goal,
    :meth:`on_step` after every step, :meth:`on_task_end` with each task's record and
    :meth:`on_end` with the trial's result. An exception raised by a hook ends the trial
    and reaches the caller of :func:`run_trial` (a live view's stop button).
    """

    def on_start(self, scenario: Scenario, seed: int, simulator: Simulator, navigator: Navigator) -> None:
        """The trial starts: the navigator has been reset on the prior."""

    def on_task_start(self, task_index: int, task: str) -> None:
        """Task ``task_index`` (goal place ``task``) starts."""

    def on_step(self, view: StepView) -> None:
        """One step has been taken."""

    def on_task_end(self, record: dict[str, Any]) -> None:
        """A task ended with this record (see :func:`task_record`)."""

    def on_end(self, result: TrialResult) -> None:
        """The trial ended."""


def run_trial(
    scenario: Scenario, seed: int, world: World | None = None, observer: TrialObserver | None = None
) -> TrialResult:
    """Run every task of ``scenario`` in order with one seed.

    ``observer`` (a :class:`TrialObserver`) watches the trial step by step; it
    draws no random number, so the records are the same with or without one.

    A task succeeds when the true position comes within ``success_radius`` of
    the goal's world position before the time limit, without a collision.
    Failure reasons: ``collision``, ``timeout``, ``stopped_short`` (the
    navigator declared success elsewhere) or the navigator's own reason.
    """
    world = world if world is not None else World(scenario.world)
    sim_rng, nav_rng = spawn_rngs(seed, 2)
    sim = Simulator(world, scenario.robot, scenario.start_world, sim_rng, dt=scenario.dt, people=scenario.people,
                    image_every=scenario.image_every, camera_blackout=scenario.camera_blackout)  # fmt: skip
    nav = make_navigator(scenario.method, scenario.robot, scenario.params, nav_rng)

    truth: list[np.ndarray] = []
    est: list[np.ndarray] = []
    traces: dict[str, list[float]] = {}
    task_of_step: list[int] = []
    snapshots: list[Snapshot] = []
    records: list[dict[str, Any]] = []
    nan3 = np.full(3, np.nan)
    kidnap_step: int | None = None
    kidnap_task = -1
    step_t: list[float] = []
    step_lost: list[bool] = []
    step_coll: list[bool] = []
    step_err: list[float] = []
    coll_seen = 0
    from_place = scenario.start_hint.place or "start"

    for ti, task in enumerate(scenario.tasks):
        max_steps = int(np.ceil(scenario.time_limit(ti) / scenario.dt))
        goal = scenario.goal(task)
        goal_world = scenario.places[task].world
        if ti == 0:
            nav.reset(scenario.prior, scenario.start_hint, goal)
            if observer is not None:
                observer.on_start(scenario, int(seed), sim, nav)
        else:
            nav.set_goal(goal)
        if observer is not None:
            observer.on_task_start(ti, task)
        t0 = sim.t
        k_task = len(truth)
        start_xy = sim.truth[:2].copy()
        travelled0 = sim.distance_travelled
        coll0 = sim.collision_count
        loc_err: list[float] = []
        success, reason = False, "timeout"
        snap_at = {0, max(1, int(2.0 / scenario.dt))}
        for k in range(max_steps):
            if scenario.kidnap is not None and kidnap_step is None and sim.t >= scenario.kidnap[0]:
                sim.kidnap(scenario.kidnap[1])
                kidnap_step, kidnap_task = len(truth), ti
            obs = sim.observe()
            cmd = nav.step(obs)
            e = nav.estimate()
            # The estimate is of the pose the observation was taken at: pair it with that truth,
            # before the command moves the robot on.
            pose, t_obs = sim.truth.copy(), sim.t
            sim.step(cmd)
            truth.append(pose)
            est.append(nan3 if e is None else np.asarray(e, dtype=np.float64))
            tr = nav.trace()
            for key in sorted(tr.keys() - traces.keys()):
                traces[key] = [np.nan] * (len(truth) - 1)
            for key, values in traces.items():
                values.append(float(tr.get(key, np.nan)))
            task_of_step.append(ti)
            step_t.append(t_obs)
            step_lost.append(nav.status.state is NavState.LOST)
            step_coll.append(sim.collision_count > coll_seen)
            coll_seen = sim.collision_count
            step_err.append(float(distance(e, pose)) if scenario.same_frame and e is not None else np.nan)
            if observer is not None:
                e_view = None if e is None else np.asarray(e, dtype=np.float64)
                observer.on_step(StepView(int(seed), len(truth) - 1, t_obs, ti, task, pose, e_view, obs, cmd, nav, sim))
            if scenario.same_frame and e is not None:
                loc_err.append(float(distance(e, pose)))
            if k in snap_at:
                parts = nav.telemetry().get("particles")
                if parts is not None:
                    snapshots.append(Snapshot(t_obs, _subsample(parts, seed * 1000 + len(snapshots))))
            if sim.collision_count > coll0:
                reason = "collision"
                break
            if distance(sim.truth, goal_world) <= scenario.success_radius:
                success, reason = True, ""
                break
            status = nav.status
            if status.state is NavState.FAILED:
                reason = status.reason.split(":", 1)[0] or "failed"
                break
            if status.state is NavState.SUCCEEDED:
                reason = "stopped_short"
                break
        parts = nav.telemetry().get("particles")
        if parts is not None:
            snapshots.append(Snapshot(sim.t, _subsample(parts, seed * 1000 + len(snapshots))))
        rec = task_record(seed, ti, from_place, task, success, reason, sim, t0, travelled0, coll0, start_xy, goal_world)
        if loc_err:
            rec["localization_error_mean_m"] = float(np.mean(loc_err))
            rec["localization_error_max_m"] = float(np.max(loc_err))
        if scenario.teach_runs:
            rec["teach"] = teach_figures(scenario.teach_runs, np.array(truth[k_task:]), {
                k: np.array(v[k_task:]) for k, v in traces.items()})  # fmt: skip
        figs = nav.figures()
        if figs:
            rec["method"] = {k: float(v) for k, v in sorted(figs.items())}
        records.append(rec)
        if observer is not None:
            observer.on_task_end(rec)
        from_place = task

    def _stack(rows: list[np.ndarray]) -> np.ndarray:
        return np.array(rows, dtype=np.float64).reshape(-1, 3)

    kidnap = None
    if kidnap_step is not None:
        kidnap = kidnap_figures(
            np.array(step_t), np.array(step_err), np.array(step_lost), np.array(step_coll), kidnap_step,
            scenario.kidnap[0],
        )  # fmt: skip
        kidnap["task"] = kidnap_task
        records[kidnap_task]["kidnap"] = dict(kidnap)

    result = TrialResult(
        seed=int(seed),
        records=records,
        truth=_stack(truth),
        estimate=_stack(est),
        task_index=np.array(task_of_step, dtype=np.int32),
        snapshots=snapshots,
        collisions=list(sim.collisions),
        people=sim.people_trajectory[:-1] if sim.crowd is not None else np.zeros((0, 0, 2)),
        traces={k: np.array(v, dtype=np.float64) for k, v in traces.items()},
        kidnap=kidnap,
    )
    if observer is not None:
        observer.on_end(result)
    return result


# -- parallel execution --------------------------------------------------------------------
_WORKER_SCENARIO: Scenario | None = None
_WORKER_WORLD: World | None = None


def _init_worker(scenario: Scenario) -> None:
    global _WORKER_SCENARIO, _WORKER_WORLD
    import numba

    # Trials are the unit of parallelism; threads inside a worker would only oversubscribe.
    numba.set_num_threads(1)
    # Ctrl-C reaches the whole process group: the parent alone handles it (and stops the
    # workers), so the workers do not each print a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER_SCENARIO = scenario
    _WORKER_WORLD = World(scenario.world)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop now (Ctrl-C, an error): drop the queued trials and end the running ones.

    ``shutdown(wait=True)`` would first finish every submitted trial.
    """
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=5)
    pool.shutdown(wait=True)  # the manager thread sees the ended workers and releases the queues


def _run_in_worker(seed: int) -> TrialResult:
    assert _WORKER_SCENARIO is not None
    return run_trial(_WORKER_SCENARIO, seed, _WORKER_WORLD)


@dataclass
class RunResult:
    """All trials of a scenario run, ordered by seed."""

    scenario: Scenario
    trials: list[TrialResult]

    @property
    def records(self) -> list[dict[str, Any]]:
        return [r for t in self.trials for r in t.records]

    def summary(self) -> dict[str, Any]:
        return summarize(self.records)

    def to_json(self) -> dict[str, Any]:
        """The results document: scenario, method, seeds, summary and one record per (trial, task)."""
        sc = self.scenario
        return {
            "format": "toponav.results",
            "version": 1,
            "scenario": sc.name,
            "scenario_file": str(sc.path.name),
            "method": sc.method,
            "params": sc.params,
            "seeds": [t.seed for t in self.trials],
            "tasks": list(sc.tasks),
            "success_radius_m": sc.success_radius,
            "summary": self.summary(),
            "records": self.records,
        }


def warm_up(scenario: Scenario) -> None:
    """Run a few closed-loop steps of the scenario's first trial, discarding the result."""
    world = World(scenario.world)
    sim_rng, nav_rng = spawn_rngs(0, 2)
    sim = Simulator(world, scenario.robot, scenario.start_world, sim_rng, dt=scenario.dt, people=scenario.people,
                    image_every=scenario.image_every, camera_blackout=scenario.camera_blackout)  # fmt: skip
    nav = make_navigator(scenario.method, scenario.robot, scenario.params, nav_rng)
    nav.reset(scenario.prior, scenario.start_hint, scenario.goal(scenario.tasks[0]))
    for _ in range(3):
        sim.step(nav.step(sim.observe()))


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_scenario(
    scenario: Scenario,
    *,
    workers: int | None = None,
    on_trial: Callable[[TrialResult], None] | None = None,
    executor=None,
    observer: Callable[[int], TrialObserver] | None = None,
) -> RunResult:
    """Run every seed of ``scenario``; ``workers`` processes (default: all cores).

    ``on_trial`` is called in the parent process as each trial finishes (in
    completion order); the result lists trials by seed. ``executor`` (see
    :mod:`toponav.eval.executors`) runs the trials elsewhere, e.g. on a Ray
    cluster; None or a local one runs them here. The records are the same
    bit for bit either way. ``observer`` makes a :class:`TrialObserver` per seed
    (a Rerun recorder, say); with one, the trials run here, one after another.
    """
    if observer is not None:
        world = World(scenario.world)
        trials = []
        for s in scenario.seeds:
            res = run_trial(scenario, s, world, observer(int(s)))
            trials.append(res)
            if on_trial:
                on_trial(res)
        return RunResult(scenario, trials)
    if executor is not None and executor.name != "local":
        trials = executor.run_trials([(scenario, s) for s in scenario.seeds], on_trial)
        return RunResult(scenario, trials)
    if executor is not None and workers is None:
        workers = executor.workers
    seeds = list(scenario.seeds)
    n_workers = min(workers or default_workers(), len(seeds))
    results: dict[int, TrialResult] = {}
    if n_workers <= 1:
        world = World(scenario.world)
        for s in seeds:
            res = run_trial(scenario, s, world)
            results[s] = res
            if on_trial:
                on_trial(res)
    else:
        # Compile every numba kernel once here (into numba's on-disk cache, which the workers
        # load instead of each compiling its own copy). Workers start from a fork server, not
        # a fork of this process: the warm-up may have started the OpenMP thread pool of a
        # parallel kernel (a global start weighs 30 000 particles), and GNU OpenMP aborts a
        # process forked after that. Workers run numba single-threaded (see _init_worker).
        warm_up(scenario)
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("forkserver") if "forkserver" in methods else mp.get_context("spawn")
        pool = ProcessPoolExecutor(
            max_workers=n_workers, mp_context=ctx, initializer=_init_worker, initargs=(scenario,)
        )
        try:
            futures = {pool.submit(_run_in_worker, s): s for s in seeds}
            for fut in as_completed(futures):
                res = fut.result()
                results[futures[fut]] = res
                if on_trial:
                    on_trial(res)
        except BaseException:
            _stop_pool(pool)
            raise
        pool.shutdown(wait=True)
    return RunResult(scenario, [results[s] for s in seeds])
