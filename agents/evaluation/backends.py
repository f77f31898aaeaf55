"""Where a comparison's episodes run: in this process, a local process pool, or Ray.

Each backend is an executor of the experiment harness (:mod:`lcd.experiments.harness`,
:func:`executor`) and runs the same work, :class:`Episodes` (:func:`run_episode_spec`),
on one (agent, dataset, seed) episode with a fixed torch and OpenCV thread count, so the same
seeds give the same numbers on every backend (the generation-1 cache key holds
the thread count too). Results come back to the driver, which writes each one
as it arrives (:mod:`agents.evaluation.compare`): an interrupted comparison resumes.

- ``inprocess`` (:class:`SharedEnvs`): one episode after the other; episodes of one (dataset, seed)
  and env settings share one env, so its drives are simulated once.
- ``pool`` (the harness's :class:`~lcd.experiments.harness.ProcessPool`): ``workers`` processes of a
  ``forkserver`` pool on this machine (forked children of a process that ran torch hang in their first
  torch call).
- ``ray`` (:class:`RayTasks`): one Ray task per episode with ``num_cpus=threads``, at most
  ``workers`` of them in flight; ``address`` joins a running cluster (``ray start --head`` on one machine, ``--address``
  on the others; every node needs this project installed), else a local Ray
  instance with ``workers * threads`` CPUs is started and stopped again.

An agent may bring env settings of its own (``noise-floor``'s retraining
seed, :func:`agents.baselines.episode_env_kwargs`); they are merged into the
comparison's for its episodes on every backend.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Hashable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from lcd.experiments.harness import Executor, ProcessPool

__all__ = ["BACKENDS", "Backend", "Episodes", "RayTasks", "SharedEnvs", "executor", "run_episode_spec",
           "warm_generation1"]  # fmt: skip

BACKENDS = ("inprocess", "pool", "ray")

Spec = tuple[str, str, int]  # (agent, dataset, seed)
U = TypeVar("U", bound=Hashable)
Record = dict[str, Any]


@dataclass(frozen=True)
class Backend:
    """How to run episodes: backend name, parallel workers, torch threads per episode, Ray address."""

    name: str = "inprocess"
    workers: int = 1  # pool processes, or concurrent Ray tasks of a locally started instance
    threads: int = 1  # torch threads of each episode: part of what makes the numbers
    address: str | None = None  # Ray cluster to join ("auto", "ray://host:10001"); None: start locally

    def __post_init__(self) -> None:
        if self.name not in BACKENDS:
            raise ValueError(f"unknown backend {self.name!r}; valid: {', '.join(BACKENDS)}")
        for field in ("workers", "threads"):
            value = getattr(self, field)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"backend {field} must be an int >= 1, got {value!r}")
        if self.address is not None and self.name != "ray":
            raise ValueError(f"--address is for the ray backend, not {self.name!r}")


def _set_threads(threads: int) -> None:
    """Hold an episode to ``threads`` CPU threads: torch's pool and OpenCV's (alignment, warps).

    OpenCV's own pool defaults to every core; left alone, a "1-thread" episode
    used 1.3 cores (6.5 s CPU in 5.6 s wall for four tiny episodes, 4.9 s in
    4.9 s with one OpenCV thread, same records), which starves parallel workers.
    """
    import cv2
    import torch

    os.environ["OMP_NUM_THREADS"] = str(threads)  # for any child this episode starts
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)
    cv2.setNumThreads(threads)


def quiet_v0_notice() -> None:
    """Silence Gymnasium's "LCD-v0 (v1) is out of date" notice: the runner names its protocol on purpose.

    Gymnasium puts its own filter first when imported, so this one goes in after it.
    """
    import warnings

    import gymnasium  # noqa: F401

    warnings.filterwarnings("ignore", message=r".*The environment LCD-(Tiny-|Fast-)?v[01] is out of date")


def _make_env(dataset: str, env_kwargs: dict[str, Any]) -> Any:
    import gymnasium as gym

    import lcd_env  # noqa: F401  (registers the ids)
    from lcd.experiments.datasets import parse_datasets

    quiet_v0_notice()

    ((kind, test_group),) = parse_datasets([dataset])
    kwargs = {k: v for k, v in env_kwargs.items() if k != "id"}
    return gym.make(env_kwargs.get("id", "LCD-v0"), workspace=kind, test_group=test_group, **kwargs)


def _episode(env: Any, agent_name: str, seed: int) -> dict[str, Any]:
    from agents.evaluation.episode import run_episode
    from agents.evaluation.load import load_agent

    agent = load_agent(agent_name, env, seed=seed)  # refuses a model's own training seeds
    return {**run_episode(env, agent, seed).to_json(), "agent": agent_name}


def run_episode_spec(spec: Spec, env_kwargs: dict[str, Any], threads: int) -> dict[str, Any]:
    """Run one (agent, dataset, seed) episode in a fresh env with ``threads`` torch threads; its record."""
    from agents.baselines import episode_env_kwargs

    _set_threads(threads)
    agent, dataset, seed = spec
    env = _make_env(dataset, episode_env_kwargs(agent, env_kwargs))
    try:
        return {**_episode(env, agent, seed), "threads": threads}
    finally:
        env.close()


@dataclass(frozen=True)
class Episodes:
    """A comparison's work: an (agent, dataset, seed) -> its record, in a fresh env (:func:`run_episode_spec`)."""

    env_kwargs: dict[str, Any]
    threads: int

    def __call__(self, spec: Spec) -> dict[str, Any]:
        return run_episode_spec(spec, self.env_kwargs, self.threads)


@dataclass(frozen=True)
class SharedEnvs:
    """The in-process executor of :class:`Episodes`: episodes of one (dataset, seed, env settings) share one env.

    The groups run in the order of their first episode; the drives of a group are simulated once.
    """

    name: str = "inprocess"

    def __call__(self, work: Callable[[U], Record], units: Sequence[U]) -> Iterator[tuple[U, Record]]:
        from agents.baselines import episode_env_kwargs

        if not isinstance(work, Episodes):
            raise TypeError(f"SharedEnvs runs a comparison's Episodes, not {work!r}")
        env_kwargs, threads = work.env_kwargs, work.threads
        _set_threads(threads)
        groups: dict[tuple[str, int, str], list[Any]] = {}  # one env per (dataset, seed, env settings)
        specs: Sequence[Any] = units  # (agent, dataset, seed)
        for spec in specs:
            key = json.dumps(episode_env_kwargs(spec[0], env_kwargs), sort_keys=True, default=str)
            groups.setdefault((spec[1], spec[2], key), []).append(spec)
        for (dataset, seed, _), group in groups.items():
            env = _make_env(dataset, episode_env_kwargs(group[0][0], env_kwargs))
            try:
                for spec in group:
                    yield spec, {**_episode(env, spec[0], seed), "threads": threads}
            finally:
                env.close()


def _apply(work: Callable[[U], Record], unit: U) -> Record:
    return work(unit)


@dataclass(frozen=True)
class RayTasks:
    """One Ray task per unit with ``num_cpus=threads``, at most ``workers`` in flight; ``address``: see above."""

    workers: int
    threads: int
    address: str | None = None
    name: str = "ray"

    def __call__(self, work: Callable[[U], Record], units: Sequence[U]) -> Iterator[tuple[U, Record]]:
        try:
            import ray
        except ImportError:
            raise ImportError("the ray backend needs Ray: pip install 'lcd[ray]'") from None
        started = not ray.is_initialized()
        if started:
            if self.address is None:
                ray.init(num_cpus=self.workers * self.threads, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=self.address, log_to_driver=False)
        pending: dict[ray.ObjectRef[Record], U] = {}
        try:
            task: Any = ray.remote(num_cpus=self.threads, max_retries=0)(_apply)
            queue = list(units)
            while queue or pending:
                while queue and len(pending) < self.workers:  # at most `workers` units in flight
                    unit = queue.pop(0)
                    pending[task.remote(work, unit)] = unit
                (ref,), _ = ray.wait(list(pending), num_returns=1)
                unit = pending.pop(ref)
                yield unit, ray.get(ref)
        finally:
            for ref in pending:  # interrupted: what is still queued or running is not wanted any more
                ray.cancel(ref, force=True)
            if started:
                ray.shutdown()


def executor(backend: Backend) -> Executor:
    """The harness executor of ``backend``: :class:`SharedEnvs`, a forkserver :class:`ProcessPool` or Ray tasks."""
    if backend.name == "pool":
        return ProcessPool(backend.workers, "forkserver")
    if backend.name == "ray":
        return RayTasks(backend.workers, backend.threads, backend.address)
    return SharedEnvs()


def warm_generation1(specs: Sequence[Spec], env_kwargs: dict[str, Any], progress: bool = True) -> int:
    """Train (or find cached) the generation-1 detector of every room in ``specs``, one room at a time.

    A room is a (workspace, seed): both datasets of a workspace share its
    generation 1. Run in this process before parallel workers start, so that
    two workers never train the same room at once, nor two trainings share
    the cores (each already runs at ``lcd.detect.generic.gen1_threads``). Needs the
    ``cache_dir`` the episodes read; returns the number of rooms.
    """
    from tqdm.auto import tqdm

    from lcd.experiments.datasets import parse_datasets

    rooms: dict[tuple[str, int], str] = {}
    for _, dataset, seed in specs:
        ((kind, _),) = parse_datasets([dataset])
        rooms.setdefault((kind, seed), dataset)
    for (_kind, seed), dataset in tqdm(
        list(rooms.items()), desc="generation 1 (rooms)", disable=not progress
    ):
        env = _make_env(dataset, env_kwargs)
        try:
            env.reset(seed=seed)
        finally:
            env.close()
    return len(rooms)
