"""Benchmark the change detector on this machine's CPU (or GPU): a script, not a test.

Measures, in one run:

1. the machine's fp32 matrix-multiply FLOP rate (1024 x 1024 x 1024 matmuls);
2. inference pairs per second (``predict``) at each preset (random weights);
3. generation-1 training throughput at the quick preset: model FLOPs per
   iteration (conv + matmul FLOPs of forward + backward, counted by
   ``torch.utils.flop_counter.FlopCounterMode``; the parameter-free correlation
   layer is not counted) over measured seconds per iteration, as a fraction of (1);
4. decoder retraining with the feature cache against the naive path (encoder
   run every step), side by side from one generation-1 model trained on toy
   rectangles, with both F-scores on held-out toy pairs: single steps
   interleaved, and whole retrainings (cache building included) repeated in
   alternating order, with the median ratio.

Usage::

    .venv/bin/python bench/bench_detector.py              # tiny + quick, ~5 min on 2 cores
    .venv/bin/python bench/bench_detector.py --paper      # adds paper-preset inference
    .venv/bin/python bench/bench_detector.py --skip-retrain --threads 1
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from lcd.detect.batching import images_to_tensor, masks_to_tensor
from lcd.detect.cache import FeatureCache
from lcd.detect.config import DetectorConfig, detector_config
from lcd.detect.losses import change_loss
from lcd.detect.toy import toy_pairs, toy_sampler
from lcd.detect.train import build_detector, predict, retrain_decoder, train_generation1
from lcd.metrics import pooled_scores
from lcd.seeding import child_rng


def matmul_gflops(n: int = 1024, reps: int = 20) -> float:
    """Best-of-3 fp32 matmul rate in GFLOP/s."""
    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(n, n, generator=g), torch.randn(n, n, generator=g)
    for _ in range(3):
        a @ b
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        for _ in range(reps):
            a @ b
        best = min(best, time.perf_counter() - t)
    return 2 * n**3 * reps / best / 1e9


def inference_pairs_per_s(cfg: DetectorConfig, n: int, batch: int, device: str) -> float:
    """Median of 3 timed ``predict`` calls over ``n`` random pairs (after a warm-up)."""
    model = build_detector(cfg, 0, device)
    rng = child_rng(0, "bench", "infer")
    ref = rng.integers(0, 256, (n, cfg.height, cfg.width, 3), dtype=np.uint8)
    live = rng.integers(0, 256, (n, cfg.height, cfg.width, 3), dtype=np.uint8)
    predict(model, ref[:batch], live[:batch], batch)
    times = []
    for _ in range(3):
        t = time.perf_counter()
        predict(model, ref, live, batch)
        times.append(time.perf_counter() - t)
    return n / statistics.median(times)


def train_step_flops_and_time(cfg: DetectorConfig, device: str, steps: int) -> tuple[float, float]:
    """(FLOPs, median seconds) of one whole-network training step on a toy batch."""
    model = build_detector(cfg, 0, device).train()
    dev = next(model.parameters()).device
    batch = toy_pairs(child_rng(0, "bench", "step"), cfg.batch_size, cfg.height, cfg.width)
    ref, live = images_to_tensor(batch.ref, dev), images_to_tensor(batch.live, dev)
    change, valid = masks_to_tensor(batch.change, dev), masks_to_tensor(batch.valid, dev)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)

    def step() -> None:
        loss = change_loss(cfg, model(ref, live), change, valid)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    counter = FlopCounterMode(display=False)
    with counter:
        step()
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    return float(counter.get_total_flops()), statistics.median(times)


def f_score(model: torch.nn.Module, pairs) -> float:
    prob = predict(model, pairs.ref, pairs.live)
    return pooled_scores(prob > 0.5, pairs.change, pairs.valid).f_score


def retrain_comparison(args: argparse.Namespace) -> dict[str, list[float] | float]:
    """Whole retrainings, cached and naive, ``args.retrain_rounds`` times each in alternating order.

    Round k runs the cached path first when k is even and the naive path first
    when it is odd, so a slow spell of a shared machine lands on both paths.
    Every round of a path gives the same weights (fixed seed), so its F-score
    is computed once.
    """
    base = detector_config("quick")
    cfg = dataclasses.replace(base, gen1_iterations=args.gen1_iters, retrain_iterations=args.retrain_iters)
    h, w = cfg.height, cfg.width
    t = time.perf_counter()
    model = train_generation1(cfg, toy_sampler(h, w), args.seed, progress=args.progress, device=args.device)
    out: dict[str, list[float] | float] = {"gen1_s": time.perf_counter() - t}
    # A fixed retraining set and a held-out test set, both toy pairs.
    train = toy_pairs(child_rng(args.seed, "bench", "retrain"), args.retrain_pairs, h, w)
    test = toy_pairs(child_rng(args.seed, "bench", "test"), args.test_pairs, h, w)
    out["f_gen1"] = f_score(model, test)
    paths = [(True, "cached"), (False, "naive")]
    for k in range(args.retrain_rounds):
        for use_cache, name in paths if k % 2 == 0 else paths[::-1]:
            t, c = time.perf_counter(), time.process_time()
            new = retrain_decoder(model, cfg, train, args.seed, use_cache=use_cache, progress=args.progress)
            out.setdefault(f"{name}_s", []).append(time.perf_counter() - t)
            out.setdefault(f"{name}_cpu", []).append(time.process_time() - c)
            if k == 0:
                out[f"f_{name}"] = f_score(new, test)
    return out


def interleaved_step_times(cfg: DetectorConfig, device: str, steps: int) -> tuple[float, float]:
    """Median seconds of one cached and one naive retraining step, timed alternately.

    Alternating single steps makes the ratio robust to other load on a shared
    machine (a burst slows both paths, not one).
    """
    model = build_detector(cfg, 0, device).freeze_encoder().train()
    dev = next(model.parameters()).device
    pairs = toy_pairs(child_rng(0, "bench", "interleave"), 4 * cfg.batch_size, cfg.height, cfg.width)
    cache = FeatureCache.build(model, pairs, cfg.batch_size, cfg.cache_dtype)
    change, valid = masks_to_tensor(pairs.change, dev), masks_to_tensor(pairs.valid, dev)
    opt = torch.optim.Adam(model.decoder.parameters(), lr=cfg.lr)
    rng = child_rng(0, "bench", "interleave", "idx")
    size = (cfg.height, cfg.width)

    def step(use_cache: bool) -> float:
        idx = rng.choice(len(pairs), cfg.batch_size, replace=False)
        t = time.perf_counter()
        if use_cache:
            feats = cache.gather(idx)
        else:
            with torch.no_grad():
                feats = model.encode(
                    images_to_tensor(pairs.ref[idx], dev), images_to_tensor(pairs.live[idx], dev)
                )
        ti = torch.as_tensor(idx)
        loss = change_loss(cfg, model.decode(feats, size), change[ti], valid[ti])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return time.perf_counter() - t

    step(True), step(False)
    cached, naive = [], []
    for _ in range(steps):
        cached.append(step(True))
        naive.append(step(False))
    return statistics.median(cached), statistics.median(naive)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    ap.add_argument("--device", default="auto", help="auto, cpu or cuda")
    ap.add_argument("--paper", action="store_true", help="also time paper-preset inference")
    ap.add_argument("--pairs", type=int, default=128, help="pairs per inference timing")
    ap.add_argument("--batch", type=int, default=32, help="predict batch size")
    ap.add_argument("--gen1-iters", type=int, default=300, help="quick gen-1 steps before retrain")
    ap.add_argument("--retrain-iters", type=int, default=300, help="retraining steps (each path)")
    ap.add_argument("--retrain-pairs", type=int, default=128, help="fixed retraining pair set")
    ap.add_argument("--test-pairs", type=int, default=128, help="held-out toy pairs for F")
    ap.add_argument("--train-steps", type=int, default=5, help="timed steps for FLOP rate")
    ap.add_argument("--interleaved-steps", type=int, default=15, help="alternating step pairs")
    ap.add_argument(
        "--retrain-rounds", type=int, default=3, help="whole retrainings per path, in alternating order"
    )
    ap.add_argument("--skip-retrain", action="store_true", help="skip the full retraining runs")
    ap.add_argument("--progress", action="store_true", help="tqdm bars")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    peak = matmul_gflops()
    print(
        f"threads {args.threads}, torch {torch.__version__}, device {args.device}, "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )
    print(f"matmul fp32: {peak:.1f} GFLOP/s\n")

    presets = ["tiny", "quick"] + (["paper"] if args.paper else [])
    print("| preset | input | inference pairs/s |\n|---|---|---|")
    for name in presets:
        cfg = detector_config(name)
        n, b = (8, 4) if name == "paper" else (args.pairs, args.batch)
        rate = inference_pairs_per_s(cfg, n, b, args.device)
        print(f"| {name} | {cfg.width}x{cfg.height} | {rate:.1f} |", flush=True)

    cfg = detector_config("quick")
    flops, sec = train_step_flops_and_time(cfg, args.device, args.train_steps)
    rate = flops / sec / 1e9
    print(
        f"\nquick gen-1 training step (batch {cfg.batch_size}): {flops / 1e9:.2f} GFLOP, "
        f"{sec * 1000:.0f} ms -> {rate:.1f} GFLOP/s = {100 * rate / peak:.1f} % of matmul rate"
    )

    c, n = interleaved_step_times(cfg, args.device, args.interleaved_steps)
    print(
        f"\nquick retraining step, interleaved medians of {args.interleaved_steps}: cached "
        f"{c * 1000:.0f} ms, naive {n * 1000:.0f} ms -> {n / c:.1f}x"
    )

    if not args.skip_retrain:
        r = retrain_comparison(args)
        print(
            f"\nquick retraining, {args.retrain_iters} steps on {args.retrain_pairs} pairs "
            f"(gen-1: {args.gen1_iters} steps, {r['gen1_s']:.0f} s, F {100 * r['f_gen1']:.1f}), "
            f"{args.retrain_rounds} rounds in alternating order"
        )
        print(
            "| path | wall s per round | median wall s | median process CPU s | F (held-out, points) |"
            "\n|---|---|---|---|---|"
        )
        for name, label in (("cached", "cached (incl. building it)"), ("naive", "naive")):
            walls = ", ".join(f"{x:.1f}" for x in r[f"{name}_s"])
            print(
                f"| {label} | {walls} | {statistics.median(r[f'{name}_s']):.1f} "
                f"| {statistics.median(r[f'{name}_cpu']):.1f} | {100 * r[f'f_{name}']:.1f} |"
            )
        ratios = [n / c for n, c in zip(r["naive_s"], r["cached_s"], strict=True)]
        cpu = statistics.median(r["naive_cpu"]) / statistics.median(r["cached_cpu"])
        print(
            f"speed-up per round {', '.join(f'{x:.2f}x' for x in ratios)}: median "
            f"{statistics.median(ratios):.2f}x wall, {cpu:.2f}x CPU (medians); "
            f"|dF| {100 * abs(r['f_cached'] - r['f_naive']):.2f} points"
        )
    print(f"load average at the end: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
