"""Where a comparison's episodes run: in this process, a local process pool, or Ray.

Every backend runs the same function, :func:`run_episode_spec`, on one
(agent, dataset, seed) episode with a fixed torch and OpenCV thread count, so the same
seeds give the same numbers on every backend (the generation-1 cache key holds
the thread count too). Results come back to the driver, which writes each one
as it arrives (:mod:`agents.evaluation.compare`): an interrupted comparison resumes.

- ``inprocess``: one episode after the other; episodes of one (dataset, seed)
  and env settings share one env, so its drives are simulated once.

An agent may bring env settings of its own (``noise-floor``'s retraining
seed, :func:`agents.baselines.episode_env_kwargs`); they are merged into the
comparison's for its episodes on every backend.
- ``pool``: ``workers`` processes of a ``forkserver`` pool on this machine
  (forked children of a process that ran torch hang in their first torch call).
- ``ray``: one Ray task per episode with ``num_cpus=threads``, at most
  ``workers`` of them in flight; ``address`` joins a running cluster (``ray start --head`` on one machine, ``--address``
  on the others; every node needs this project installed), else a local Ray
  instance with ``workers * threads`` CPUs is started and stopped again.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

__all__ = ["BACKENDS", "Backend", "run_episode_spec", "warm_generation1"]

BACKENDS = ("inprocess", "pool", "ray")

Spec = tuple[str, str, int]  # (agent, dataset, seed)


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
    """Silence Gymnasium's "LCD-v0 is out of date" notice: the runner names its protocol on purpose.

    Gymnasium puts its own filter first when imported, so this one goes in after it.
    """
    import warnings

    import gymnasium  # noqa: F401

    warnings.filterwarnings("ignore", message=r".*The environment LCD-(Tiny-|Fast-)?v0 is out of date")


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


def _inprocess(
    specs: Sequence[Spec], env_kwargs: dict[str, Any], threads: int
) -> Iterator[tuple[Spec, dict]]:
    import json

    from agents.baselines import episode_env_kwargs

    _set_threads(threads)
    groups: dict[tuple[str, int, str], list[Spec]] = {}  # one env per (dataset, seed, env settings)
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


def _pool(specs: Sequence[Spec], env_kwargs: dict[str, Any], b: Backend) -> Iterator[tuple[Spec, dict]]:
    ctx = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=b.workers, mp_context=ctx) as pool:
        pending = {pool.submit(run_episode_spec, s, env_kwargs, b.threads): s for s in specs}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield pending.pop(fut), fut.result()
        finally:
            for fut in pending:
                fut.cancel()


def _ray(specs: Sequence[Spec], env_kwargs: dict[str, Any], b: Backend) -> Iterator[tuple[Spec, dict]]:
    try:
        import ray
    except ImportError:
        raise ImportError("the ray backend needs Ray: pip install 'lcd[ray]'") from None
    started = not ray.is_initialized()
    if started:
        if b.address is None:
            ray.init(num_cpus=b.workers * b.threads, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=b.address, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=b.threads, max_retries=0)(run_episode_spec)
        queue = list(specs)
        pending: dict[ray.ObjectRef[dict], Spec] = {}
        while queue or pending:
            while queue and len(pending) < b.workers:  # at most `workers` episodes in flight
                spec = queue.pop(0)
                pending[task.remote(spec, env_kwargs, b.threads)] = spec
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            spec = pending.pop(ref)
            yield spec, ray.get(ref)
    finally:
        for ref in pending:  # interrupted: what is still queued or running is not wanted any more
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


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


def run_backend(
    specs: Sequence[Spec], env_kwargs: dict[str, Any], backend: Backend
) -> Iterator[tuple[Spec, dict[str, Any]]]:
    """(spec, record) of every episode in ``specs``, in the order they finish."""
    if backend.name == "pool":
        yield from _pool(specs, env_kwargs, backend)
    elif backend.name == "ray":
        yield from _ray(specs, env_kwargs, backend)
    else:
        yield from _inprocess(specs, env_kwargs, backend.threads)
