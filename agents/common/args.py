"""What every trainer takes and leaves: :class:`CommonArgs`, :class:`TrainResult`, the run's logger.

``CommonArgs`` is the base of each algorithm's ``Args`` (:mod:`agents.ppo`,
:mod:`agents.reinforce`, :mod:`agents.imitation`): cleanrl's dataclass of
arguments, a docstring under every field, each field a flag of ``lcd train``
and of ``python -m agents.<name>`` (:mod:`agents.common.flags`).
:meth:`CommonArgs.command` writes the flags back as the command that repeats
a run, :meth:`CommonArgs.record` the sidecar's fields.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.common.sidecar import LEARNED, TOY_ID


@dataclass(frozen=True)
class CommonArgs:
    """What every ``lcd train`` run takes, whatever the algorithm."""

    agent: str = "ppo-set"
    """one of ``LEARNED``: ppo-set, ppo-attn, ppo-mlp, maskable-ppo-set, maskable-ppo-mlp, reinforce, dvrl, imitation"""
    timesteps: int = 2048
    """environment steps (drives) to train for"""
    preset: str = "quick"
    """quick -> LCD-v0 (LCD-v1, LCD-v2), tiny -> LCD-Tiny-v0 (LCD-Tiny-v1, LCD-Tiny-v2)"""
    protocol: str = "v0"
    """v0: the paper's one-generation protocol; v1, v2: the lifelong benchmark (never trained on its evaluation seeds)"""
    out: str = "runs/agents/ppo-set"
    """run folder: model, sidecar model.json, TensorBoard logs, checkpoints, evaluations"""
    env: str = "lcd"
    """'lcd' (the registered id of the preset) or 'toy' (agents.common.toy, seconds to train)"""
    workspace: str = "living_room"
    """workspace kind of every training and evaluation episode, 'random', or a comma-separated pool of kinds
    (e.g. CS,LR,CR: a leave-one-kind-out fold; recorded in the sidecar as train_workspaces)"""
    train_seeds: tuple[int, ...] = (0, 1, 2, 3)
    """episode seeds trained on (the env's seed_pool), recorded in the sidecar"""
    eval_seeds: tuple[int, ...] = (100,)
    """held-out episode seeds of the periodic evaluation (must not overlap train_seeds)"""
    seed: int = 0
    """seed of the agent: network init, sampling, the draw of training episodes"""
    rounds: int | None = None
    """drives per episode (default: the env id's)"""
    max_candidates: int | None = None
    """candidate slots K (default: the env id's, 64 at tiny, 256 at quick)"""
    lifelong: dict[str, Any] = field(default_factory=dict)
    """LifelongConfig overrides, on top of the env id's"""
    cache_dir: str = "runs/cache"
    """generation-1 detector cache"""
    eval_freq: int = 256
    """timesteps between evaluations on eval_seeds (0: none)"""
    progress_bar: bool = True
    """a progress bar over the timesteps"""
    tensorboard: bool = True
    """TensorBoard logs under OUT/tb (needs the tensorboard package)"""
    verbose: int = 0
    """1: print SB3's logger tables"""

    def __post_init__(self) -> None:
        if self.agent not in LEARNED:
            raise ValueError(f"unknown learned agent {self.agent!r}; valid: {', '.join(LEARNED)}")
        if self.timesteps < 1:
            raise ValueError(f"timesteps must be >= 1, got {self.timesteps}")
        if self.env not in ("lcd", TOY_ID):
            raise ValueError(f"env must be 'lcd' or 'toy', got {self.env!r}")
        if not self.train_seeds or not self.eval_seeds:
            raise ValueError("train_seeds and eval_seeds must be non-empty")
        overlap = sorted(set(self.train_seeds) & set(self.eval_seeds))
        if overlap:
            raise ValueError(f"eval_seeds must be held out from train_seeds; both hold {overlap}")
        if self.protocol not in ("v0", "v1", "v2"):
            raise ValueError(f"protocol must be 'v0', 'v1' or 'v2', got {self.protocol!r}")
        if self.protocol != "v0":
            from lcd_env.benchmark import EVALUATION_SEEDS

            used = sorted((set(self.train_seeds) | set(self.eval_seeds)) & set(EVALUATION_SEEDS))
            if used:
                raise ValueError(
                    f"seeds {used} are the benchmark's evaluation seeds (lcd_env/benchmark.py): nothing is trained "
                    "or tuned on them; pick train_seeds and eval_seeds outside them"
                )

    def check_extras(self) -> None:
        """``ValueError`` naming the extra to install when the progress bar or TensorBoard lacks its package."""
        import importlib.util

        needs = {"rich": self.progress_bar, "tqdm": self.progress_bar, "tensorboard": self.tensorboard}
        missing = sorted(
            name for name, needed in needs.items() if needed and importlib.util.find_spec(name) is None
        )
        if missing:
            raise ValueError(
                f"{', '.join(missing)} not installed: pip install -e '.[rl]', "
                "or train with --no-progress-bar / --no-tensorboard"
            )

    def train_workspaces(self) -> tuple[str, ...]:
        """The workspace kinds training episodes are drawn from (``ValueError`` naming a bad one)."""
        from lcd_env.settings import check_workspace, workspace_pool

        return workspace_pool(check_workspace(self.workspace))

    def env_spec(self) -> tuple[str, dict[str, Any]]:
        """(env id, kwargs) of the training env; the seed pool is ``train_seeds``."""
        if self.env == TOY_ID:
            return TOY_ID, {"rounds": self.rounds or 2, "max_candidates": self.max_candidates or 64}
        import lcd_env  # noqa: F401  (registers the ids)

        env_id = f"LCD-Tiny-{self.protocol}" if self.preset == "tiny" else f"LCD-{self.protocol}"
        spec = gym.spec(env_id)
        if spec.kwargs.get("preset") != self.preset:
            raise ValueError(f"no registered LCD id for preset {self.preset!r}; use tiny or quick")
        kwargs: dict[str, Any] = {
            "workspace": self.workspace,
            "cache_dir": self.cache_dir,
            "seed_pool": list(self.train_seeds),
            "lifelong": {**spec.kwargs.get("lifelong", {}), **self.lifelong},  # gym.make replaces, not merges
        }
        if self.rounds is not None:
            kwargs["rounds"] = self.rounds
        if self.max_candidates is not None:
            kwargs["max_candidates"] = self.max_candidates
        return env_id, kwargs

    def command(self) -> str:
        """The ``lcd train`` command that repeats this run, every option spelled out."""
        parts = ["lcd", "train"]
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            flag = "--" + f.name.replace("_", "-")
            if isinstance(value, bool):
                parts.append(flag if value else "--no-" + f.name.replace("_", "-"))
            elif value is None:
                continue
            elif isinstance(value, tuple):
                parts += [flag, ",".join(map(str, value))]
            elif isinstance(value, dict):
                parts += [flag, json.dumps(value, sort_keys=True)]
            else:
                parts += [flag, str(value)]
        return shlex.join(parts)

    def record(
        self, model_file: str, max_candidates: int, *, gen1_sha256: dict[str, str] | None = None, **extra: Any
    ) -> dict[str, Any]:
        """The sidecar's fields of this run (see :func:`agents.common.sidecar.write_sidecar`).

        ``gen1_sha256``: the generation-1 digest of every room trained in, by ``"<seed>/<workspace kind>"``
        (:func:`agents.common.envs.gen1_digests`); None on the toy, which has no detector.
        """
        env_id, env_kwargs = self.env_spec()
        algo, policy = LEARNED[self.agent]
        return {
            "agent": self.agent,
            "algorithm": algo,
            "policy": policy,
            "model_file": model_file,
            "env_id": env_id,
            "env_kwargs": env_kwargs,
            "max_candidates": max_candidates,
            "train_seeds": None if env_id == TOY_ID else list(self.train_seeds),
            "train_workspaces": None if env_id == TOY_ID else list(self.train_workspaces()),
            "gen1_sha256": None if env_id == TOY_ID else gen1_sha256,
            "eval_seeds": list(self.eval_seeds),
            "timesteps": self.timesteps,
            "seed": self.seed,
            "command": self.command(),
            "argv": list(sys.argv),
            "args": {f.name: getattr(self, f.name) for f in dataclasses.fields(self)},
            **extra,
        }


@dataclass
class TrainResult:
    """What a training run left: the model file, its sidecar, the training episodes' returns."""

    model: Path
    sidecar: Path
    episode_returns: list[float]


CHART_KEYS = {"f_score": "val_f_score", "test_f_score": "test_f_score",
              "test_average_precision": "test_average_precision"}  # fmt: skip
"""The keys of an episode's last ``info`` every trainer logs as ``charts/<name>`` (beside ``charts/episode_return``):
validation F, test F, test pixel AP (LCD-v1's; the toy has validation F only)."""


def make_logger(args: CommonArgs) -> Any:
    """SB3's logger for a hand-written training loop: CSV (and TensorBoard, and stdout) under ``OUT/tb/<agent>_1``."""
    from stable_baselines3.common.logger import configure

    formats = ["csv"] + (["tensorboard"] if args.tensorboard else []) + (["stdout"] if args.verbose else [])
    return configure(str(Path(args.out) / "tb" / f"{args.agent}_1"), formats)
