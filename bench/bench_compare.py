"""Comparison-runner throughput: episodes per minute with 1 and 2 workers, local process pool and Ray.

    python bench/bench_compare.py                       # tiny preset, 32 episodes per configuration
    python bench/bench_compare.py --episodes 16 --backends pool

One grid of (agent, dataset, seed) episodes on LCD-Tiny-v0, one torch thread
per episode. The generation-1 detectors are trained into a fresh cache first
(in-process, untimed), so every timed configuration does the same work:
simulate, retrain, evaluate. Each configuration writes to its own folder
(nothing is read back) and its records are checked equal to the in-process
ones. Prints episodes per minute and the 2-worker / 1-worker ratio per
backend (target: at least 1.8x). Ray's start-up is timed apart and left out.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from agents.backends import Backend
from agents.compare import EpisodeSpec, run_specs

FAST = {"threshold": 0.2}


def grid(n: int) -> list[EpisodeSpec]:
    """``n`` episodes: agents x (LR-1, LR-2) x workspace seeds 0, 1, ... (8 episodes per seed)."""
    agents = ("paper", "random:0.5", "generic-only", "confidence")
    seeds = range((n + 7) // 8)
    return [EpisodeSpec(a, d, s) for s in seeds for d in ("LR-1", "LR-2") for a in agents][:n]


def timed(specs, out: Path, kw: dict, backend: Backend) -> tuple[float, list[dict]]:
    t = time.perf_counter()
    records = run_specs(specs, out, kw, progress=False, backend=backend)
    return time.perf_counter() - t, records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=32, help="more amortise the workers' start-up")
    ap.add_argument("--backends", nargs="+", default=["pool", "ray"], choices=("pool", "ray"))
    args = ap.parse_args()
    specs = grid(args.episodes)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        kw = {"id": "LCD-Tiny-v0", "cache_dir": str(root / "cache"), "rounds": 1, "lifelong": FAST}
        t0 = time.perf_counter()
        warm = {(s.dataset, s.seed): EpisodeSpec("generic-only", s.dataset, s.seed) for s in specs}
        run_specs(list(warm.values()), root / "warm", kw, progress=False)
        print(f"generation-1 cache warmed: {time.perf_counter() - t0:.1f} s ({len(warm)} episodes)")
        base_s, base = timed(specs, root / "inprocess", kw, Backend("inprocess"))
        print(f"{len(specs)} episodes, LCD-Tiny-v0, 1 torch thread each")
        print(f"inprocess   1 worker : {base_s:6.1f} s  {60 * len(specs) / base_s:6.2f} episodes/min")
        for name in args.backends:
            per_min = {}
            if name == "ray":
                import ray

                t = time.perf_counter()
                ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
                print(f"ray start-up: {time.perf_counter() - t:.1f} s (not counted)")
            try:
                for workers in (1, 2):
                    secs, recs = timed(specs, root / f"{name}{workers}", kw, Backend(name, workers=workers))
                    assert recs == base, f"{name} with {workers} workers gave other numbers"
                    per_min[workers] = 60 * len(specs) / secs
                    print(f"{name:<10}{workers} worker{'s' if workers > 1 else ' '}: {secs:6.1f} s  "
                          f"{per_min[workers]:6.2f} episodes/min")  # fmt: skip
            finally:
                if name == "ray":
                    ray.shutdown()
            print(f"{name}: 2 workers / 1 worker = {per_min[2] / per_min[1]:.2f}x  (target >= 1.8x)")


if __name__ == "__main__":
    main()
