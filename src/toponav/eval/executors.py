"""Where trials run: this machine's worker processes, or a Ray cluster.

A trial is a pure function of ``(scenario, seed)`` (:func:`~toponav.eval.runner.run_trial`):
the simulator and the navigator draw from streams seeded by the seed alone,
and every worker runs numba single-threaded, so a trial gives the same
numbers bit for bit wherever it runs. An executor only decides where:

- :class:`LocalExecutor` (``--executor local``, the default): numba's kernels
  are compiled once in this process (into its on-disk cache), then worker
  processes from a fork server run the trials (see
  :func:`~toponav.eval.runner.run_scenario`).
- :class:`RayExecutor` (``--executor ray`` or ``ray:ADDRESS``): every trial is
  a Ray task; ``ray`` alone starts a Ray instance on this machine,
  ``ray:ADDRESS`` joins a running cluster (``ray:auto`` finds the local one,
  ``ray:HOST:6379`` a head node). Ray comes from the optional extra
  ``toponav[cluster]``. Each scenario is put into Ray's object store once;
  each worker process builds a scenario's world once and keeps it.

:func:`parse_executor` turns the CLI's text into one of them.
"""

from __future__ import annotations

import hashlib
import pickle
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from toponav.core.errors import ConfigError

if TYPE_CHECKING:
    from toponav.eval.runner import TrialResult
    from toponav.eval.scenario import Scenario

CLUSTER_HINT = "install the cluster extra: pip install 'toponav[cluster]'"


@dataclass(frozen=True)
class LocalExecutor:
    """Worker processes on this machine; ``workers`` None: all cores."""

    workers: int | None = None

    @property
    def name(self) -> str:
        return "local"

    def run_trials(
        self, jobs: Sequence[tuple[Scenario, int]], on_trial: Callable[[TrialResult], None] | None = None
    ) -> list[TrialResult]:
        """Run ``(scenario, seed)`` jobs; results in job order. Jobs of one scenario share a pool."""
        from toponav.eval.runner import run_scenario

        out: dict[int, TrialResult] = {}
        groups: dict[int, list[int]] = {}
        for i, (sc, _) in enumerate(jobs):
            groups.setdefault(id(sc), []).append(i)
        for idx in groups.values():
            sc = jobs[idx[0]][0]
            seeds = [jobs[i][1] for i in idx]
            res = run_scenario(_with_seeds(sc, seeds), workers=self.workers, on_trial=on_trial)
            for i, trial in zip(idx, res.trials):
                out[i] = trial
        return [out[i] for i in range(len(jobs))]


@dataclass(frozen=True)
class RayExecutor:
    """Ray tasks; ``address`` None starts Ray on this machine, else joins the cluster there."""

    address: str | None = None

    @property
    def name(self) -> str:
        return "ray" if self.address is None else f"ray:{self.address}"

    def run_trials(
        self, jobs: Sequence[tuple[Scenario, int]], on_trial: Callable[[TrialResult], None] | None = None
    ) -> list[TrialResult]:
        """Run ``(scenario, seed)`` jobs as Ray tasks; results in job order."""
        ray = self._init()
        from toponav.eval.runner import warm_up

        task = ray.remote(num_cpus=1)(_ray_trial)
        refs: dict[int, Any] = {}
        put: dict[int, Any] = {}
        for sc, _ in jobs:
            if id(sc) not in put:
                warm_up(sc)  # compile the kernels into numba's on-disk cache, which the workers load
                put[id(sc)] = (ray.put(sc), _world_key(sc))
        index = {}
        for i, (sc, seed) in enumerate(jobs):
            ref_sc, key = put[id(sc)]
            r = task.remote(ref_sc, key, int(seed))
            refs[i] = r
            index[r] = i
        out: dict[int, TrialResult] = {}
        pending = list(refs.values())
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                res = ray.get(r)
                out[index[r]] = res
                if on_trial is not None:
                    on_trial(res)
        return [out[i] for i in range(len(jobs))]

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]):
        """``fn(item)`` for every item as a Ray task; yields ``(index, result)`` as each finishes."""
        ray = self._init()
        task = ray.remote(num_cpus=1)(_single_threaded(fn))
        index = {task.remote(item): i for i, item in enumerate(items)}
        pending = list(index)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                yield index[r], ray.get(r)

    def _init(self):
        ray = import_ray()
        if not ray.is_initialized():
            try:
                ray.init(address=self.address, include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as err:
                where = self.address or "this machine"
                raise ConfigError(f"--executor {self.name}: cannot start or reach Ray on {where}: {err}") from None
        return ray


class _single_threaded:
    """``fn`` run with numba single-threaded (trials are the unit of parallelism); picklable."""

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self.fn = fn

    def __call__(self, item: Any) -> Any:
        import numba

        numba.set_num_threads(1)
        return self.fn(item)


def import_ray():
    """The ``ray`` module, or one clear error naming the extra that provides it."""
    try:
        import ray
    except ImportError:
        raise ConfigError(f"--executor ray: Ray is not installed; {CLUSTER_HINT}") from None
    return ray


def parse_executor(text: str | None, workers: int | None = None) -> LocalExecutor | RayExecutor:
    """``local`` | ``ray`` | ``ray:ADDRESS`` -> an executor (``workers`` is the local pool's size)."""
    t = (text or "local").strip()
    if t == "local":
        return LocalExecutor(workers)
    if t == "ray":
        return RayExecutor(None)
    if t.startswith("ray:") and t[4:].strip():
        return RayExecutor(t[4:].strip())
    raise ConfigError(f"--executor: expected local, ray or ray:ADDRESS, got {text!r}")


def _with_seeds(sc: Scenario, seeds: list[int]) -> Scenario:
    from dataclasses import replace

    return replace(sc, seeds=tuple(int(s) for s in seeds))


def _world_key(sc: Scenario) -> str:
    """A digest of what a trial's world is built from (the map)."""
    h = hashlib.sha1(usedforsecurity=False)
    h.update(pickle.dumps(sc.world, protocol=5))
    return h.hexdigest()


# -- inside a Ray worker process --------------------------------------------------------------
_WORLDS: dict[str, Any] = {}


def _ray_trial(scenario: Scenario, world_key: str, seed: int) -> TrialResult:
    """One trial in a Ray worker: numba single-threaded, the scenario's world built once per process."""
    import numba

    from toponav.eval.runner import run_trial
    from toponav.sim.world import World

    numba.set_num_threads(1)
    world = _WORLDS.get(world_key)
    if world is None:
        world = World(scenario.world)
        _WORLDS.clear()  # one world at a time: a sweep runs variants of one scenario
        _WORLDS[world_key] = world
    return run_trial(scenario, seed, world)
