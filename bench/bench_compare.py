"""Comparison-runner throughput: episodes per minute with 1 and 2 workers, local process pool and Ray.

    python bench/bench_compare.py                       # 32 tiny episodes of 300 retraining steps, 2 rounds
    python bench/bench_compare.py --retrain-iterations 30 --repeats 3   # the tiny preset's own, short episodes
    python bench/bench_compare.py --episodes 16 --backends pool

One grid of (agent, dataset, seed) episodes on LCD-Tiny-v0, one torch thread
per episode. The generation-1 detectors are trained into a fresh cache first
(in-process, untimed), so every timed configuration does the same work:
simulate, retrain, evaluate. Each configuration writes to its own folder
(nothing is read back) and its records are checked equal to the in-process
ones. The configurations run in interleaved rounds (``--repeats``) and the
medians are reported: episodes per minute and the 2-worker / 1-worker ratio
per backend (target: at least 1.8x). Ray's start-up is timed apart and left
out. Each episode holds one torch and one OpenCV thread
(``agents.evaluation.backends._set_threads``).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import tempfile
import time
from pathlib import Path

from agents.evaluation.backends import Backend
from agents.evaluation.compare import EpisodeSpec, run_specs

FAST = {"threshold": 0.2}


def grid(n: int) -> list[EpisodeSpec]:
    """``n`` episodes: agents x (LR-1, LR-2) x workspace seeds 0, 1, ... (8 episodes per seed)."""
    agents = ("paper", "random:0.5", "generic-only", "confidence")
    seeds = range((n + 7) // 8)
    return [EpisodeSpec(a, d, s) for s in seeds for d in ("LR-1", "LR-2") for a in agents][:n]


def _busy(_: int) -> float:
    """A fixed single-threaded CPU load (Python loop and small numpy matmuls); its seconds."""
    import numpy as np

    t = time.perf_counter()
    x = 0
    for i in range(4_000_000):
        x += i * i
    a = np.random.default_rng(0).random((200, 200))
    for _ in range(40):
        a = np.sin(a) @ a.T / 200
    return time.perf_counter() - t


def machine_scaling(pool) -> float:
    """Throughput of 2 copies of a fixed load at once over 1 copy: what 2 workers can reach on this machine."""
    t = time.perf_counter()
    pool.map(_busy, [0])
    one = time.perf_counter() - t
    t = time.perf_counter()
    pool.map(_busy, [0, 1])
    return 2 * one / (time.perf_counter() - t)


def timed(specs, out: Path, kw: dict, backend: Backend) -> tuple[float, list[dict]]:
    t = time.perf_counter()
    records = run_specs(specs, out, kw, progress=False, backend=backend)
    return time.perf_counter() - t, records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=32, help="more amortise the workers' start-up")
    ap.add_argument("--backends", nargs="+", default=["pool", "ray"], choices=("pool", "ray"))
    ap.add_argument("--repeats", type=int, default=2, help="interleaved rounds; the medians are reported")
    ap.add_argument("--retrain-iterations", type=int, default=300,
                    help="decoder steps per retraining: 300 (a quick generation's count) gives 3-4 s episodes, "
                         "mostly compute as a quick episode is; 30 (the tiny preset's) gives ~1.3 s episodes that "
                         "the per-episode set-up dominates")  # fmt: skip
    args = ap.parse_args()
    specs = grid(args.episodes)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        lifelong = {**FAST, "retrain_iterations": args.retrain_iterations}
        kw = {"id": "LCD-Tiny-v0", "cache_dir": str(root / "cache"), "rounds": 1, "lifelong": lifelong}
        t0 = time.perf_counter()
        warm = {(s.dataset, s.seed): EpisodeSpec("generic-only", s.dataset, s.seed) for s in specs}
        run_specs(list(warm.values()), root / "warm", kw, progress=False)
        print(f"generation-1 cache warmed: {time.perf_counter() - t0:.1f} s ({len(warm)} episodes)")
        base_s, base = timed(specs, root / "inprocess", kw, Backend("inprocess"))
        print(f"{len(specs)} episodes, LCD-Tiny-v0 (lifelong {lifelong}), 1 torch and OpenCV thread each; "
              f"{args.repeats} interleaved rounds")  # fmt: skip
        print(f"inprocess   1 worker : {base_s:6.1f} s  {60 * len(specs) / base_s:6.2f} episodes/min")
        if "ray" in args.backends:
            import ray

            t = time.perf_counter()
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
            print(f"ray start-up: {time.perf_counter() - t:.1f} s (not counted)")
        per_min: dict[tuple[str, int], list[float]] = {}
        scaling: list[float] = []
        ctx = multiprocessing.get_context("spawn")
        saved = {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
        os.environ.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")  # single-threaded copies
        busy = ctx.Pool(2)
        busy.map(_busy, [0, 0])  # the workers start before the clock
        for k, v in saved.items():  # the episodes' workers start with this process's settings
            if v is None:
                del os.environ[k]
            else:
                os.environ[k] = v
        try:
            for r in range(
                args.repeats
            ):  # pool 1, pool 2, ray 1, ray 2, then again: load bursts hit all alike
                scaling.append(machine_scaling(busy))
                print(f"round {r + 1}: the machine's own 2-process scaling: {scaling[-1]:.2f}x")
                for name in args.backends:
                    for workers in (1, 2):
                        out = root / f"{name}{workers}-{r}"
                        secs, recs = timed(specs, out, kw, Backend(name, workers=workers))
                        assert recs == base, f"{name} with {workers} workers gave other numbers"
                        per_min.setdefault((name, workers), []).append(60 * len(specs) / secs)
                        print(f"round {r + 1}: {name:<5} {workers} worker{'s' if workers > 1 else ' '}: "
                              f"{secs:6.1f} s  {per_min[name, workers][-1]:6.2f} episodes/min")  # fmt: skip
        finally:
            busy.terminate()
            if "ray" in args.backends:
                ray.shutdown()
        print(f"machine: a fixed CPU load, 2 copies at once / 1 copy = {statistics.median(scaling):.2f}x "
              f"(median; {', '.join(f'{x:.2f}' for x in scaling)}): the ceiling of any 2-worker ratio here")  # fmt: skip
        for name in args.backends:
            one, two = (statistics.median(per_min[name, w]) for w in (1, 2))
            print(f"{name}: median {one:.2f} -> {two:.2f} episodes/min, 2 workers / 1 worker = {two / one:.2f}x"
                  f"  (target >= 1.8x)")  # fmt: skip


if __name__ == "__main__":
    main()
