"""Resuming a scorer trainer (REINFORCE, DVRL) where it stopped, to the bytes of a run that never stopped.

With ``--checkpoint-freq N`` (N > 0) the loop writes ``OUT/checkpoints/state.pt`` (atomically) at the first
episode boundary with no loss pending after every N steps: its counters and returns, the network and its
optimiser, the algorithm's baseline, the sampling generator and torch's, the training env's episode draw,
the generation-1 digests of the rooms trained in so far and the wall and CPU seconds spent (the sidecar
counts every part). The evaluation env needs nothing: each evaluation plays its whole seed cycle.
``--resume`` continues from it (or starts afresh, saying so, where there is none): the same arguments, save
``timesteps`` (a larger one trains on) and the display flags, or an error naming what differs. The
TensorBoard logs go on in new event files beside the old (:mod:`agents.curves` merges them); SB3's
``progress.csv`` restarts, the rows before it kept as ``progress.<steps>.csv``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.common import sidecar
from agents.common.scorer import ScorerAgent
from lcd.atomic import save_torch_atomic

STATE_FILE = "state.pt"
FREE = ("timesteps", "resume", "progress_bar", "verbose")
"""Arguments a resumed run may change: how long it trains, and how it shows it."""


def state_path(out: str | Path) -> Path:
    """Where a run folder's loop state is kept."""
    return Path(out) / "checkpoints" / STATE_FILE


def _fixed_args(args: Any) -> dict[str, Any]:
    """The arguments a resumed run must share with the run it continues (JSON-normalised)."""
    return json.loads(json.dumps({k: v for k, v in dataclasses.asdict(args).items() if k not in FREE}))


def save_state(
    args: Any,
    run: Any,
    agent: ScorerAgent,
    optimizer: torch.optim.Optimizer,
    baseline: dict[str, Any],
    env: Any,
) -> Path:
    """Write the loop's state (module docstring); call it only at an episode boundary with no loss pending."""
    state = {
        "args": _fixed_args(args),
        "run": dataclasses.asdict(run),
        "scorer": agent.scorer.state_dict(),
        "optimizer": optimizer.state_dict(),
        "baseline": baseline,
        "generator": agent.generator.get_state(),
        "torch_rng": torch.get_rng_state(),
        "env_rng": env.unwrapped.np_random.bit_generator.state,
        "gen1_sha256": dict(getattr(env, "gen1_sha256", {})),
        "elapsed": sidecar._elapsed(),  # the sidecar's wall and CPU seconds count every part of the run
    }
    return save_torch_atomic(state_path(args.out), state)


def read_state(path: Path, args: Any, key: str, what: str) -> dict[str, Any]:
    """The loop state in ``path`` (read with ``weights_only``: tensors and plain values only), saved by a run
    with ``args``' fixed arguments; ``ValueError`` naming the file when it is unreadable, has no ``args`` or
    ``key`` (it is not ``what``), or names the arguments that differ."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 (a damaged file, whatever torch raises)
        raise ValueError(f"{path}: not a readable loop state ({type(exc).__name__}: {exc})") from None
    if not isinstance(state, dict) or "args" not in state or key not in state:
        raise ValueError(f"{path}: not {what}")
    want, have = state["args"], _fixed_args(args)
    if want != have:
        keys = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
        diff = "; ".join(f"{k}: {have.get(k)!r} here, {want.get(k)!r} there" for k in keys)
        raise ValueError(
            f"{path} was saved by a run with other arguments ({diff}); resume with the same ones"
        )
    return state


def load_state(args: Any) -> dict[str, Any] | None:
    """The state to resume from: None without ``args.resume`` or where none was saved (said on stderr).

    ``ValueError`` naming the file when it is not a loop state, or naming the arguments that differ.
    """
    path = state_path(args.out)
    if not args.resume:
        return None
    if not path.is_file():
        print(f"--resume: no {path} yet (saved every --checkpoint-freq steps): training from the start",
              file=sys.stderr)  # fmt: skip
        return None
    state = read_state(path, args, "run", "a loop state (no args or run)")
    if state["run"]["steps"] > args.timesteps:
        raise ValueError(
            f"{path} is at step {state['run']['steps']}, past --timesteps {args.timesteps}: resume with at least that many"
        )
    return state


def restore(
    state: dict[str, Any], run: Any, agent: ScorerAgent, optimizer: torch.optim.Optimizer, env: Any
) -> dict[str, Any]:
    """Put ``state`` back into the loop's objects; the baseline's saved fields (the algorithm restores them)."""
    for key, value in state["run"].items():
        setattr(run, key, value)
    agent.scorer.load_state_dict(state["scorer"])
    optimizer.load_state_dict(state["optimizer"])
    agent.generator.set_state(state["generator"])
    torch.set_rng_state(state["torch_rng"])
    rng = np.random.default_rng()
    rng.bit_generator.state = state["env_rng"]
    env.unwrapped.np_random = rng
    if hasattr(env, "gen1_sha256"):
        env.gen1_sha256.update(state["gen1_sha256"])
    spent = state.get("elapsed") or {}
    sidecar.credit_clock(spent.get("wall_seconds", 0.0), spent.get("cpu_seconds", 0.0))
    return dict(state["baseline"])


def keep_progress_csv(out: str | Path, agent: str, steps: int) -> None:
    """Before a resumed run's logger truncates ``progress.csv``: keep its rows as ``progress.<steps>.csv``
    (``progress.<steps>.<k>.csv`` where a resumption at that step kept one before)."""
    csv = Path(out) / "tb" / f"{agent}_1" / "progress.csv"
    if not csv.is_file():
        return
    kept, k = csv.with_name(f"progress.{steps}.csv"), 0
    while kept.exists():  # resumed at this step before: keep both parts
        k += 1
        kept = csv.with_name(f"progress.{steps}.{k}.csv")
    csv.replace(kept)
