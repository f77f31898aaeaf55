"""Digests of lifelong runs and env episodes, to check that a change leaves their behaviour bit-identical.

A refactoring of the run engine, the knowledge base or the env must not move
a bit of what an episode learns or reports. Write the digests before the
change, check them after (same machine):

    python bench/run_digests.py --write /tmp/run_digests.json     # before
    python bench/run_digests.py --check /tmp/run_digests.json     # after (exit 1 on a difference)

The episodes (tiny preset, living room LR-1, seed 0, 2 drives, a generation-1
cache of their own under ``--cache``): ``LifelongRun`` under the paper's
one-generation protocol (v0) with the paper's policy, and under the lifelong
protocol (v1) with the paper's policy, the policy without the filter,
``oracle-touch`` and the anti-oracle, one of them with 2 validation drives;
one of them stopped after its first drive and resumed. Each digest covers
every generation's metrics line, every checkpoint's weights
(``state_digest``), every saved filter's bytes and the knowledge base's
entries (kind, source, generation, blob hashes). Then ``LCD-Tiny-v1``
stepped with fixed actions: every observation array, reward, and the info's
numbers.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcd.detect.checkpoint import load_checkpoint, state_digest
from lcd.lifelong import (
    LifelongRun,
    anti_oracle_policy,
    lifelong_config,
    paper_policy,
    paper_policy_without_filter,
    touch_oracle_policy,
)
from lcd.lifelong.config import PROTOCOL_OVERRIDES
from lcd.sim import Workspace

RUNS: dict[str, tuple[str, str, int, bool]] = {  # name: (protocol, policy, validation drives, resumed)
    "v0-paper": ("v0", "paper", 1, False),
    "v1-paper": ("v1", "paper", 1, False),
    "v1-paper-no-filter": ("v1", "paper-no-filter", 1, True),
    "v1-oracle-touch": ("v1", "oracle-touch", 2, False),
    "v1-anti-oracle": ("v1", "anti-oracle", 1, False),
}


def _policy(name: str, run: LifelongRun) -> Any:
    return {"paper": lambda: paper_policy, "paper-no-filter": lambda: paper_policy_without_filter,
            "oracle-touch": lambda: touch_oracle_policy(run.truth),
            "anti-oracle": lambda: anti_oracle_policy(run.truth)}[name]()  # fmt: skip


def _digest_dir(root: Path) -> dict[str, str]:
    out = {"metrics": hashlib.sha256((root / "metrics.jsonl").read_bytes()).hexdigest()}
    for path in sorted((root / "checkpoints").glob("*.pt")):
        model, _, _ = load_checkpoint(path)
        out[f"checkpoint/{path.name}"] = state_digest(model.state_dict())
    for path in sorted((root / "filters").rglob("*")) if (root / "filters").exists() else []:
        if path.is_file():
            out[f"filter/{path.relative_to(root / 'filters')}"] = hashlib.sha256(
                path.read_bytes()
            ).hexdigest()
    return out


def _kb_digest(run: LifelongRun) -> str:
    h = hashlib.sha256()
    for e in run.kb.entries():
        row = {k: v for k, v in vars(e).items() if not k.startswith("_") and not isinstance(v, np.ndarray)}
        h.update(json.dumps(row, sort_keys=True, default=str).encode())
    return h.hexdigest()


def run_digests(cache: str) -> dict[str, dict[str, str]]:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, (protocol, policy, val, resumed) in RUNS.items():
            cfg = lifelong_config("tiny", **PROTOCOL_OVERRIDES[protocol])
            with Workspace("living_room", seed=0, preset="tiny") as ws:
                ds = ws.dataset(1, extra_rounds=1, seen_test=True, validation_drives=val)
            root = Path(tmp) / name
            rounds = [ds.retrain.name, *(r.name for r in ds.extra)]
            if resumed:
                with LifelongRun(root, ds, cfg, seed=0, cache_dir=cache) as run:
                    run.run(_policy(policy, run), rounds[:1])
            with LifelongRun(root, ds, cfg, seed=0, cache_dir=cache) as run:
                run.run(_policy(policy, run), rounds)
                kb = _kb_digest(run)
            out[name] = {**_digest_dir(root), "kb": kb}
            print(f"{name}: {len(out[name])} digests", flush=True)
    return out


def env_digests(cache: str) -> dict[str, str]:
    import gymnasium as gym

    import lcd_env  # noqa: F401  (registers the ids)

    h = hashlib.sha256()
    env = gym.make("LCD-Tiny-v1", cache_dir=cache)
    try:
        obs, info = env.reset(seed=0, options={"workspace": "living_room", "test_group": 1})
        steps = [np.ones(env.action_space.shape, np.int8), np.zeros(env.action_space.shape, np.int8)]
        terminated = truncated = False
        for action in [None, *steps]:
            if action is not None:
                obs, reward, terminated, truncated, info = env.step(action)
                h.update(np.float64(reward).tobytes() + bytes([terminated, truncated]))
            for key in sorted(obs):
                h.update(key.encode() + np.ascontiguousarray(obs[key]).tobytes())
            nums = {k: v for k, v in info.items() if isinstance(v, (int, float, bool))}
            h.update(json.dumps(nums, sort_keys=True).encode())
            if terminated or truncated:
                break
    finally:
        env.close()
    return {"LCD-Tiny-v1": h.hexdigest()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=Path, help="write the digests here")
    g.add_argument(
        "--check", type=Path, help="compare with the digests in this file (exit 1 on a difference)"
    )
    p.add_argument(
        "--cache", default="/tmp/lcd_run_digests_cache", help="generation-1 cache of the tiny room"
    )
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    start = time.time()
    got = {**run_digests(args.cache), "env": env_digests(args.cache)}
    print(f"{sum(len(v) for v in got.values())} digests in {time.time() - start:.0f} s")
    if args.write:
        args.write.write_text(json.dumps(got, indent=1, sort_keys=True))
        print(f"wrote {args.write}")
        return 0
    want = json.loads(args.check.read_text())
    diff = sorted(f"{run}/{k}" for run in set(want) | set(got)
                  for k in set(want.get(run, {})) | set(got.get(run, {}))
                  if want.get(run, {}).get(k) != got.get(run, {}).get(k))  # fmt: skip
    for d in diff:
        print(f"differs: {d}")
    print("identical" if not diff else f"{len(diff)} digest(s) differ")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
