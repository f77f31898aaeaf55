"""How well the observation tells real candidates from false alarms, on rooms a scorer never saw.

    python bench/admission_probe.py --seeds 0 --cache runs/cache --out runs/admission_probe.json
    python bench/admission_probe.py --env-id LCD-Tiny-v1 --kinds living_room,conference_room --cache /tmp/c  # smoke

For every (development seed, workspace kind, object group) it resets
``LCD-v1`` (generation 1 from the cache, trained otherwise) and keeps the
first drive's candidates: their observed features (``obs["candidates"]``,
what an agent sees) and the ``oracle-touch`` label (any pixel on real change,
from the env's evaluation-only ``candidate_overlap``). Then, leaving one
workspace kind out at a time, a class-balanced logistic regression fitted on
the three other kinds scores the held-out kind. Printed per held-out kind:
candidates, the share that is real (the paper's policy's admission
precision, at recall 1), the scorer's ROC AUC, and its admission precision
and recall at probability 0.5; beside it the best single feature's AUC on the
same kind (its sign chosen on the training kinds). It is the upper bound of
what a per-candidate learned agent on the first drive can do, at no
retraining cost. Evaluation seeds are refused.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import lcd_env  # noqa: F401  (registers the ids)
from lcd.candidates import FEATURE_NAMES
from lcd.sim.config import WORKSPACE_KINDS
from lcd_env.benchmark import EVALUATION_SEEDS


def collect(env_id: str, seeds: list[int], kinds: list[str], cache: str) -> list[dict]:
    rows = []
    env = gym.make(env_id, cache_dir=cache)
    try:
        for seed in seeds:
            for kind in kinds:
                for group in (1, 2):
                    obs, _ = env.reset(seed=seed, options={"workspace": kind, "test_group": group})
                    valid = obs["valid"] > 0.5
                    real = env.unwrapped.candidate_overlap() > 0.0
                    rows.append({"seed": seed, "kind": kind, "group": group,
                                 "x": obs["candidates"][valid].astype(np.float64), "y": real[valid]})  # fmt: skip
                    print(f"{kind} seed {seed} group {group}: {int(valid.sum())} candidates, "
                          f"{int(real[valid].sum())} real", flush=True)  # fmt: skip
    finally:
        env.close()
    return rows


def auc(score: np.ndarray, y: np.ndarray) -> float:
    """ROC AUC by the rank-sum formula (ties count half); nan when one class is absent."""
    pos, neg = score[y], score[~y]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    greater = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    return float(greater / (len(pos) * len(neg)))


def fit_logistic(
    x: np.ndarray, y: np.ndarray, seed: int, steps: int = 500
) -> tuple[np.ndarray, np.ndarray, torch.nn.Linear]:
    mean, sd = x.mean(0), x.std(0) + 1e-6
    torch.manual_seed(seed)
    lin = torch.nn.Linear(x.shape[1], 1, dtype=torch.float64)
    xt, yt = torch.as_tensor((x - mean) / sd), torch.as_tensor(y, dtype=torch.float64)
    pos_weight = torch.tensor((len(y) - y.sum()) / max(y.sum(), 1))
    opt = torch.optim.Adam(lin.parameters(), lr=0.05, weight_decay=1e-3)
    for _ in range(steps):
        loss = torch.nn.functional.binary_cross_entropy_with_logits(lin(xt)[:, 0], yt, pos_weight=pos_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return mean, sd, lin


def probe(rows: list[dict], seed: int) -> list[dict]:
    out = []
    for held in sorted({r["kind"] for r in rows}):
        train = [r for r in rows if r["kind"] != held]
        test = [r for r in rows if r["kind"] == held]
        xtr, ytr = np.concatenate([r["x"] for r in train]), np.concatenate([r["y"] for r in train])
        xte, yte = np.concatenate([r["x"] for r in test]), np.concatenate([r["y"] for r in test])
        if ytr.all() or not ytr.any() or len(yte) == 0:
            raise ValueError(f"leaving {held} out: {len(ytr)} training candidates ({int(ytr.sum())} real) and "
                             f"{len(yte)} held-out ones; the probe needs both classes to train and some to score")  # fmt: skip
        mean, sd, lin = fit_logistic(xtr, ytr, seed)
        with torch.no_grad():
            p = torch.sigmoid(lin(torch.as_tensor((xte - mean) / sd))[:, 0]).numpy()
        admit = p >= 0.5
        signs = [1.0 if auc(xtr[:, j], ytr) >= 0.5 else -1.0 for j in range(xtr.shape[1])]
        best_train = int(np.nanargmax([abs(auc(xtr[:, j], ytr) - 0.5) for j in range(xtr.shape[1])]))
        out.append({
            "held_out": held, "candidates": int(len(yte)), "real_share": float(yte.mean()),
            "auc": auc(p, yte), "precision": float(yte[admit].mean()) if admit.any() else float("nan"),
            "recall": float(admit[yte].mean()) if yte.any() else float("nan"), "admitted": int(admit.sum()),
            "best_feature": FEATURE_NAMES[best_train] if len(FEATURE_NAMES) == xtr.shape[1] else str(best_train),
            "best_feature_auc": auc(signs[best_train] * xte[:, best_train], yte),
        })  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", default="0", help="development seeds (comma-separated)")
    p.add_argument("--kinds", default=",".join(WORKSPACE_KINDS), help="workspace kinds (at least two)")
    p.add_argument(
        "--env-id", default="LCD-v1", help="LCD-v1 (quick preset) or LCD-Tiny-v1 (for a smoke run)"
    )
    p.add_argument("--cache", default="runs/cache")
    p.add_argument("--out", type=Path, default=None, help="write the rows and the probe as JSON here")
    p.add_argument("--seed", type=int, default=0, help="the scorer's initialisation")
    args = p.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    kinds = args.kinds.split(",")
    if set(seeds) & set(EVALUATION_SEEDS):
        p.error(
            f"seeds {sorted(set(seeds) & set(EVALUATION_SEEDS))} are evaluation seeds; probe on development seeds"
        )
    if len(kinds) < 2 or set(kinds) - set(WORKSPACE_KINDS):
        p.error(f"--kinds: at least two of {', '.join(WORKSPACE_KINDS)}, got {args.kinds!r}")
    os.environ.setdefault("LCD_GEN1_THREADS", "1")  # the evaluation's generation-1 cache key
    torch.set_num_threads(1)
    rows = collect(args.env_id, seeds, kinds, args.cache)
    try:
        result = probe(rows, args.seed)
    except ValueError as exc:
        print(f"admission_probe.py: error: {exc}", file=sys.stderr)
        return 1
    print(
        "| held-out kind | candidates | real (paper's precision) | AUC | precision at 0.5 | recall at 0.5 | best feature (AUC) |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in result:
        print(f"| {r['held_out']} | {r['candidates']} | {100 * r['real_share']:.0f} % | {r['auc']:.2f} | "
              f"{100 * r['precision']:.0f} % | {100 * r['recall']:.0f} % | {r['best_feature']} ({r['best_feature_auc']:.2f}) |")  # fmt: skip
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"command": " ".join(["python bench/admission_probe.py", *sys.argv[1:]]),
                                        "probe": result}, indent=1))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
