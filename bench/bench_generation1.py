"""Time generation 1 (the detector's first training) at quick: the previous recipe against today's.

Both recipes train on the same room (reference frames of ``Workspace(kind,
seed)`` and the lifelong runs' generic bank, the synthesis of
``lcd.detect.generic.GENERIC_SYNTH``), side by side in one run:

- ``previous``: the recipe before 2026-12-17 (1,000 steps at a constant Adam
  rate 1e-3; autograd's gradient of the correlation loop; batches synthesised
  in the training thread; ``--previous-threads`` torch threads, 1 by default,
  which is how ``lcd compare`` and ``make demo`` ran it at ``--episode-threads 1``);
- ``current``: the quick preset as it is (``lcd.detect.config``), at the
  generation-1 thread count (``lcd.detect.generic.gen1_threads``, 2 by default).

Default mode: each recipe's step time is measured in ``--chunks`` chunks of
``--chunk-steps`` steps, the chunks of the two recipes alternating (a slow
spell of a shared machine lands on both), and a whole training's wall time
is the median step time times its step count (steps of one recipe cost the
same whatever the rate schedule). ``--full`` trains both recipes whole as
well, one after the other, and prints their real wall and CPU seconds.

Usage::

    .venv/bin/python bench/bench_generation1.py                  # ~5 min on 2 cores
    .venv/bin/python bench/bench_generation1.py --previous-threads 2
    .venv/bin/python bench/bench_generation1.py --full           # + both whole trainings (~20 min)
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import statistics
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

import lcd.detect.correlation as correlation_module
import lcd.detect.train as train_module
from lcd.detect.config import DetectorConfig, detector_config
from lcd.detect.generic import GENERIC_SYNTH, gen1_threads, torch_threads
from lcd.detect.train import train_generation1
from lcd.lifelong.config import lifelong_config
from lcd.priors import generic_bank
from lcd.sim.simulator import Workspace
from lcd.synth import make_sampler

PREVIOUS = {"gen1_iterations": 1000, "lr": 1e-3, "gen1_lr": None, "gen1_schedule": "constant",
            "gen1_warmup": 0.0}  # fmt: skip


def _autograd_correlation(f1: torch.Tensor, f2: torch.Tensor, max_displacement: int,
                          stride: int = 1) -> torch.Tensor:  # fmt: skip
    """The correlation as before: the same loop, differentiated by autograd."""
    r = max_displacement // stride * stride
    return correlation_module._forward(f1, F.pad(f2, (r, r, r, r)), r, stride)


class _InlineBatches:
    """Batches made in the training thread, as before the prefetcher."""

    def __init__(self, make: Any, count: int, depth: int = 2) -> None:
        self._make = make

    def __next__(self) -> Any:
        return self._make()

    def close(self) -> None:
        pass


@contextlib.contextmanager
def previous_code() -> Iterator[None]:
    """Run the block with the previous training code (autograd correlation, inline synthesis)."""
    saved = correlation_module.correlation, train_module.BatchPrefetcher
    correlation_module.correlation = _autograd_correlation
    train_module.BatchPrefetcher = _InlineBatches
    try:
        yield
    finally:
        correlation_module.correlation, train_module.BatchPrefetcher = saved


def _train(cfg: DetectorConfig, sampler: Any, seed: int, threads: int, previous: bool,
           steps: int) -> tuple[float, float]:  # fmt: skip
    """(wall s, process CPU s) of a generation-1 training of ``steps`` steps."""
    cfg = dataclasses.replace(cfg, gen1_iterations=steps)
    with torch_threads(threads), previous_code() if previous else contextlib.nullcontext():
        t, c = time.perf_counter(), time.process_time()
        train_generation1(cfg, sampler, seed, progress=False)
        return time.perf_counter() - t, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workspace", default="living_room", help="room kind whose reference frames are used")
    ap.add_argument("--seed", type=int, default=0, help="room and training seed")
    ap.add_argument("--previous-threads", type=int, default=1, help="torch threads of the previous recipe")
    ap.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch threads of the current recipe (default: lcd.detect.generic.gen1_threads())",
    )
    ap.add_argument("--chunks", type=int, default=4, help="timed chunks per recipe, alternating")
    ap.add_argument("--chunk-steps", type=int, default=30, help="training steps per chunk")
    ap.add_argument("--full", action="store_true", help="also train both recipes whole")
    args = ap.parse_args()
    for name in ("previous_threads", "chunks", "chunk_steps"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    threads = gen1_threads() if args.threads is None else args.threads
    if threads < 1:
        ap.error(f"--threads must be >= 1, got {threads}")

    current = detector_config("quick")
    previous = dataclasses.replace(current, **PREVIOUS)
    life = lifelong_config("quick")
    bank = generic_bank(life.bank_per_category, args.seed, size=life.bank_size)
    with Workspace(args.workspace, seed=args.seed, preset="quick") as ws:
        refs = np.stack([f.rgb for f in ws.drive("reference").frames])
    sampler = make_sampler(refs, bank, GENERIC_SYNTH)
    print(
        f"torch {torch.__version__}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; "
        f"{args.workspace} seed {args.seed}: {len(refs)} reference frames, {len(bank)} priors"
    )
    print(
        f"previous: {previous.gen1_iterations} steps, constant lr {previous.lr:g}, autograd correlation, "
        f"inline synthesis, {args.previous_threads} thread(s)"
    )
    rate = current.gen1_lr if current.gen1_lr is not None else current.lr
    print(
        f"current:  {current.gen1_iterations} steps, {current.gen1_schedule} lr (peak {rate:g}, warm-up "
        f"{current.gen1_warmup:g}), written-out correlation gradient, prefetched synthesis, {threads} thread(s)"
    )

    recipes = {"previous": (previous, args.previous_threads, True), "current": (current, threads, False)}
    per_step: dict[str, list[float]] = {name: [] for name in recipes}
    _train(current, sampler, args.seed, threads, False, 2)  # warm-up: oneDNN's kernels, allocator
    order = list(recipes)
    for k in range(args.chunks):
        for name in order if k % 2 == 0 else order[::-1]:
            cfg, n, old = recipes[name]
            wall, _ = _train(cfg, sampler, args.seed, n, old, args.chunk_steps)
            per_step[name].append(wall / args.chunk_steps)
    print(
        f"\n| recipe | threads | steps | ms per step (chunks of {args.chunk_steps}) | median | "
        "whole training, s (median x steps) |\n|---|---|---|---|---|---|"
    )
    whole = {}
    for name, (cfg, n, _) in recipes.items():
        med = statistics.median(per_step[name])
        whole[name] = med * cfg.gen1_iterations
        chunks = ", ".join(f"{1000 * x:.0f}" for x in per_step[name])
        print(f"| {name} | {n} | {cfg.gen1_iterations} | {chunks} | {1000 * med:.0f} | {whole[name]:.0f} |")
    step_ratio = statistics.median(per_step["previous"]) / statistics.median(per_step["current"])
    print(
        f"\nper step: {step_ratio:.2f}x; whole training: {whole['previous'] / whole['current']:.2f}x "
        f"faster wall (target >= 2.5x)"
    )
    if args.full:
        print("\n| recipe | whole training wall s | process CPU s |\n|---|---|---|")
        walls = {}
        for name, (cfg, n, old) in recipes.items():
            walls[name] = _train(cfg, sampler, args.seed, n, old, cfg.gen1_iterations)
            print(f"| {name} | {walls[name][0]:.0f} | {walls[name][1]:.0f} |", flush=True)
        print(f"whole trainings: {walls['previous'][0] / walls['current'][0]:.2f}x faster wall")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
