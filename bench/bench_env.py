"""LCD env timings: median ``reset`` (generation 1 from the cache) and ``step``, and where a step's time goes.

    python bench/bench_env.py --preset quick --cache runs/cache --steps 6

Prints the median reset and step times, the share of a step spent outside
detector training and inference (decoder retraining, ``predict`` for the
observation and the validation score), and the env's own overhead: the part
of a step outside ``LifelongRun`` (action decoding, observation encoding,
state vector, info). Targets at the quick preset on 2 CPU cores: step median
under 3 s, env overhead under 10 %. The first reset of a workspace and seed
trains generation 1 unless ``--cache`` holds it (minutes at quick); it is
reported apart and left out of the reset median.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import lcd.lifelong.evaluation as evaluation_mod
import lcd.lifelong.generation as generation_mod
import lcd.lifelong.observe as observe_mod
import lcd.lifelong.run as run_mod
import lcd_env  # noqa: F401  (registers the ids)
from lcd.detect.generic import gen1_threads

TIMERS: dict[str, float] = defaultdict(float)


_DEPTH: dict[str, int] = defaultdict(int)


def _timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` adding its time to ``TIMERS[name]``; nested calls of the same timer count once."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        _DEPTH[name] += 1
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            _DEPTH[name] -= 1
            if _DEPTH[name] == 0:
                TIMERS[name] += time.perf_counter() - t0

    return wrapper


@contextlib.contextmanager
def instrumented() -> Iterator[None]:
    """Time detector training, detector inference and the lifelong run's methods the env calls."""
    saved = [(generation_mod, "retrain_decoder"), (evaluation_mod, "predict"), (observe_mod, "predict")]
    originals = [getattr(m, n) for m, n in saved]
    generation_mod.retrain_decoder = _timed("detector_training", generation_mod.retrain_decoder)
    evaluation_mod.predict = _timed("detector_inference", evaluation_mod.predict)
    observe_mod.predict = _timed("detector_inference", observe_mod.predict)
    cls = run_mod.LifelongRun
    methods = ["apply", "observe", "evaluate", "context", "truth"]
    orig_methods = {m: getattr(cls, m) for m in methods}
    for m in methods:
        setattr(cls, m, _timed("lifelong_run", orig_methods[m]))
    try:
        yield
    finally:
        for (mod, name), fn in zip(saved, originals):
            setattr(mod, name, fn)
        for m, fn in orig_methods.items():
            setattr(cls, m, fn)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="quick", choices=("tiny", "quick", "paper"))
    ap.add_argument("--workspace", default="living_room")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cache", default="runs/cache")
    ap.add_argument("--resets", type=int, default=3, help="timed resets after the first")
    ap.add_argument("--steps", type=int, default=6, help="timed steps (episodes of --rounds drives)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument(
        "--protocol",
        default="v0",
        choices=("v0", "v1"),
        help="v0: LCD-v0 (the paper's); v1: LCD-v1 (the lifelong benchmark's retraining)",
    )
    ap.add_argument(
        "--budget",
        default="preset",
        choices=("preset", "fast"),
        help="the env's retraining budget (fast: LCD-Fast-v0's)",
    )
    ap.add_argument(
        "--lifelong",
        default=None,
        metavar="JSON",
        help="LifelongConfig overrides, e.g. '{\"retrain_iterations\": 60}' (default: the preset's)",
    )
    ap.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch threads (default: torch's choice); the cached generation 1 must match",
    )
    ap.add_argument(
        "--gen1-threads",
        type=int,
        default=None,
        help="torch threads of generation-1 training (sets LCD_GEN1_THREADS; default: its "
        "value or 2), so that a generation 1 cached at that count is used",
    )
    args = ap.parse_args()
    if args.resets < 0 or args.steps < 1 or args.rounds < 1:
        ap.error(
            f"need --resets >= 0, --steps >= 1, --rounds >= 1; got {args.resets}, {args.steps}, {args.rounds}"
        )
    if args.gen1_threads is not None:
        if args.gen1_threads < 1:
            ap.error(f"--gen1-threads must be >= 1, got {args.gen1_threads}")
        os.environ["LCD_GEN1_THREADS"] = str(args.gen1_threads)
    step_threads = args.threads if args.threads is not None else torch.get_num_threads()
    torch.set_num_threads(step_threads)

    def reset() -> None:
        env.reset(seed=args.seed)

    version = args.protocol[1:]
    env_id = f"LCD-Tiny-v{version}" if args.preset == "tiny" else f"LCD-v{version}"
    kwargs: dict[str, Any] = {
        "workspace": args.workspace,
        "test_group": 1,
        "rounds": args.rounds,
        "cache_dir": args.cache,
        "budget": args.budget,
    }
    if args.preset == "paper":
        kwargs["preset"] = "paper"
    if args.lifelong is not None:
        kwargs["lifelong"] = json.loads(args.lifelong)
    env = gym.make(env_id, **kwargs)
    t0 = time.perf_counter()
    reset()
    first = time.perf_counter() - t0
    cached = env.unwrapped.gen1_cached
    resets = []
    for _ in range(args.resets):
        t0 = time.perf_counter()
        reset()
        resets.append(time.perf_counter() - t0)

    steps, shares, overheads, training, inference = [], [], [], [], []
    reset()
    action = np.ones(env.action_space.n, np.int8)  # the paper's policy
    with instrumented():
        while len(steps) < args.steps:
            TIMERS.clear()
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            total = time.perf_counter() - t0
            steps.append(total)
            training.append(TIMERS["detector_training"])
            inference.append(TIMERS["detector_inference"])
            shares.append(1.0 - (TIMERS["detector_training"] + TIMERS["detector_inference"]) / total)
            overheads.append(1.0 - TIMERS["lifelong_run"] / total)
            if terminated or truncated:
                reset()
    env.close()

    med = statistics.median
    print(
        f"{env_id} preset={args.preset} workspace={args.workspace} seed={args.seed} rounds={args.rounds} "
        f"threads={step_threads} (generation 1: {gen1_threads()}) budget={args.budget} lifelong={kwargs.get('lifelong', {})}"
    )
    print(f"first reset: {first:.2f} s (generation 1 {'from the cache' if cached else 'trained'})")
    if resets:
        print(
            f"reset median over {len(resets)}: {med(resets):.2f} s  (all: {', '.join(f'{x:.2f}' for x in resets)})"
        )
    else:
        print("reset median: not measured (--resets 0)")
    print(
        f"step median over {len(steps)}: {med(steps):.2f} s  (all: {', '.join(f'{x:.2f}' for x in steps)})  target < 3 s"
    )
    print(
        f"of a step: detector training median {med(training):.2f} s, detector inference "
        f"{med(inference):.2f} s, the rest {med(s - a - b for s, a, b in zip(steps, training, inference)):.2f} s"
    )
    print(f"share of a step outside detector training and inference: median {100 * med(shares):.1f} %")
    print(f"env's own overhead (outside LifelongRun): median {100 * med(overheads):.2f} %  target < 10 %")


if __name__ == "__main__":
    main()
