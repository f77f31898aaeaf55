"""What the two trainers share: their common arguments, the envs they train and evaluate on, `lcd train`'s flags.

``CommonArgs`` is the base of ``train_ppo.Args`` and ``train_reinforce.Args``
(cleanrl's dataclass of arguments, a docstring under every field); every field
of either is a flag of ``lcd train`` (:func:`add_train_arguments`), and
:meth:`CommonArgs.command` writes the flags back as the command that repeats
a run. Training envs draw their episodes from ``train_seeds`` only
(:class:`PoolSeeds`); evaluation envs cycle through ``eval_seeds``
(:class:`SeedCycle`).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.learned import LEARNED, TOY_ID


@dataclass(frozen=True)
class CommonArgs:
    """What every ``lcd train`` run takes, whatever the algorithm."""

    agent: str = "ppo-set"
    """one of ``LEARNED``: ppo-set, ppo-attn, ppo-mlp, maskable-ppo-set, maskable-ppo-mlp, reinforce, imitation"""
    timesteps: int = 2048
    """environment steps (drives) to train for"""
    preset: str = "quick"
    """quick -> LCD-v0 (LCD-v1), tiny -> LCD-Tiny-v0 (LCD-Tiny-v1)"""
    protocol: str = "v0"
    """v0: the paper's one-generation protocol; v1: the lifelong benchmark (never trained on its evaluation seeds)"""
    out: str = "runs/agents/ppo-set"
    """run folder: model, sidecar model.json, TensorBoard logs, checkpoints, evaluations"""
    env: str = "lcd"
    """'lcd' (the registered id of the preset) or 'toy' (agents.toy, seconds to train)"""
    workspace: str = "living_room"
    """workspace kind of every training and evaluation episode, or 'random'"""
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
        if self.protocol not in ("v0", "v1"):
            raise ValueError(f"protocol must be 'v0' or 'v1', got {self.protocol!r}")
        if self.protocol == "v1":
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

    def record(self, model_file: str, max_candidates: int, **extra: Any) -> dict[str, Any]:
        """The sidecar's fields of this run (see :func:`write_sidecar`)."""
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
            "eval_seeds": list(self.eval_seeds),
            "timesteps": self.timesteps,
            "seed": self.seed,
            "command": self.command(),
            "argv": list(sys.argv),
            "args": {f.name: getattr(self, f.name) for f in dataclasses.fields(self)},
            **extra,
        }


class PoolSeeds(gym.Wrapper[Any, Any, Any, Any]):
    """Episode seeds always come from the env's ``seed_pool``: a seeded reset only seeds the draw.

    stable-baselines3 resets its envs with the model's seed; without this
    wrapper the first episode would run on that seed, a room outside the
    recorded training seeds.
    """

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """A drawn episode; ``options={"repeat": True}`` replays the last one (same seed, workspace, group).

        A replay leaves the draw's generator where it was, so the episodes drawn
        afterwards are those a run without replays would draw.
        """
        options = dict(options or {})
        if options.pop("repeat", False):
            inner = self.env.unwrapped
            if inner.episode_seed is None:  # type: ignore[attr-defined]
                raise RuntimeError("PoolSeeds: nothing to repeat before the first reset")
            state = copy.deepcopy(inner.np_random)
            try:
                return self.env.reset(seed=inner.episode_seed, options={**inner.episode_options, **options})  # type: ignore[attr-defined]
            finally:
                inner.np_random = state
        if seed is not None:
            self.env.unwrapped.np_random = np.random.default_rng(seed)
        return self.env.reset(seed=None, options=options or None)


class SeedCycle(gym.Wrapper[Any, Any, Any, Any]):
    """Every seedless reset takes the next of ``seeds``, round robin: evaluation on fixed held-out seeds."""

    def __init__(self, env: gym.Env[Any, Any], seeds: list[int]) -> None:
        super().__init__(env)
        self.seeds, self._i = list(seeds), 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        seed, self._i = self.seeds[self._i % len(self.seeds)], self._i + 1
        return self.env.reset(seed=seed, options=options)


def make_env(env_id: str, env_kwargs: dict[str, Any]) -> gym.Env[Any, Any]:
    """The env of a sidecar: a registered LCD id, or :data:`TOY_ID` for the toy."""
    if env_id == TOY_ID:
        from agents.toy import ToyAdmissionEnv

        return ToyAdmissionEnv(**env_kwargs)
    import lcd_env  # noqa: F401  (registers the ids)

    return gym.make(env_id, **env_kwargs)


def train_env(env_id: str, env_kwargs: dict[str, Any]) -> gym.Env[Any, Any]:
    """A training env: episode seeds from ``seed_pool`` only (see :class:`PoolSeeds`)."""
    env = make_env(env_id, env_kwargs)
    return env if env_id == TOY_ID else PoolSeeds(env)


def eval_env(env_id: str, env_kwargs: dict[str, Any], seeds: list[int]) -> gym.Env[Any, Any]:
    """An evaluation env cycling through ``seeds`` (held out from training)."""
    kwargs = {k: v for k, v in env_kwargs.items() if k != "seed_pool"}
    return SeedCycle(make_env(env_id, kwargs), seeds)


@dataclass
class TrainResult:
    """What a training run left: the model file, its sidecar, the training episodes' returns."""

    model: Path
    sidecar: Path
    episode_returns: list[float]


# -- the `lcd train` command line: one flag per field of the trainers' Args -------------------------
def _trainer(agent: str) -> Any:
    if agent == "reinforce":
        from agents import train_reinforce

        return train_reinforce
    if agent == "imitation":
        from agents import train_imitation

        return train_imitation
    from agents import train_ppo

    return train_ppo


_SCALARS: dict[str, type] = {"int": int, "float": float, "str": str}


def _parse(kind: str, text: str) -> Any:
    """The value of a flag for a field annotated ``kind`` (a string: ``from __future__ import annotations``).

    ``X | None`` parses as ``X`` (a flag that is given is not None); ``ValueError`` for a type with no parser.
    """
    base = kind.removesuffix(" | None").removeprefix("None | ")
    if base.startswith("tuple"):
        return tuple(int(x) for x in text.split(",") if x.strip())
    if base.startswith("dict"):
        value = json.loads(text)
        if not isinstance(value, dict):
            raise ValueError(f"expected a JSON object, got {text!r}")
        return value
    if base not in _SCALARS:
        raise ValueError(f"no parser for a field of type {kind!r}")
    return _SCALARS[base](text)


def _trainer_classes() -> tuple[type, ...]:
    from agents import train_imitation, train_ppo, train_reinforce

    return train_ppo.Args, train_reinforce.Args, train_imitation.Args


def _train_fields(classes: tuple[type, ...] | None = None) -> dict[str, dataclasses.Field[Any]]:
    out: dict[str, dataclasses.Field[Any]] = {}
    for cls in classes or _trainer_classes():
        for f in dataclasses.fields(cls):
            out.setdefault(f.name, f)
    return out


def field_docs(cls: type) -> dict[str, str]:
    """The docstrings under a dataclass's fields (cleanrl's convention), read from its source and its bases'."""
    import ast
    import inspect
    import textwrap

    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__[:-1]):
        body = ast.parse(textwrap.dedent(inspect.getsource(klass))).body[0].body  # type: ignore[attr-defined]
        for node, after in zip(body, body[1:]):
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                if isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant):
                    docs[node.target.id] = " ".join(str(after.value.value).split())
    return docs


def add_train_arguments(parser: Any, classes: tuple[type, ...] | None = None) -> None:
    """One flag per field of the trainers' ``Args`` (``--n-steps``, ``--no-tensorboard``), or of ``classes``."""
    import argparse

    classes = classes or _trainer_classes()
    docs: dict[str, str] = {}
    for cls in classes:
        docs = {**field_docs(cls), **docs}
    defaults: dict[str, set[str]] = {}
    for cls in classes:
        for f in dataclasses.fields(cls):
            if f.default is not dataclasses.MISSING and f.default is not None:
                value = ",".join(map(str, f.default)) if isinstance(f.default, tuple) else str(f.default)
                defaults.setdefault(f.name, set()).add(value)
    for name, f in _train_fields(classes).items():
        flag = "--" + name.replace("_", "-")
        kind = str(f.type)
        values = defaults.get(name, set())
        shown = (
            f" (default {next(iter(values))})"
            if len(values) == 1
            else " (default per agent)"
            if values
            else ""
        )
        text = docs.get(name, "") + ("" if name == "agent" else shown)
        base = kind.removesuffix(" | None").removeprefix("None | ")
        if base == "bool":
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=None, help=text)
        else:
            metavar = (
                "INTS" if base.startswith("tuple") else "JSON" if base.startswith("dict") else base.upper()
            )
            parser.add_argument(flag, default=None, required=name == "agent", metavar=metavar, help=text)


def args_from_namespace(ns: Any) -> Any:
    """The agent's ``Args`` from the flags that were given; ``ValueError`` naming the flag for a bad value."""
    module = _trainer(ns.agent)
    fields = {f.name: f for f in dataclasses.fields(module.Args)}
    given = {name: getattr(ns, name) for name in _train_fields() if getattr(ns, name, None) is not None}
    foreign = sorted(set(given) - set(fields))
    if foreign:
        flags = ", ".join("--" + n.replace("_", "-") for n in foreign)
        raise ValueError(f"{flags}: not an option of agent {ns.agent}")
    kwargs: dict[str, Any] = {}
    for name, value in given.items():
        try:
            kwargs[name] = value if isinstance(value, bool) else _parse(str(fields[name].type), value)
        except ValueError as exc:
            raise ValueError(f"--{name.replace('_', '-')} {value}: {exc}") from None
    if "out" not in kwargs:
        kwargs["out"] = f"runs/agents/{ns.agent}"
    return module.Args(**kwargs)


def train(args: Any) -> Any:
    """Train with ``args`` (an ``Args`` of the agent's trainer); returns its ``TrainResult``."""
    return _trainer(args.agent).train(args)


def train_from_args(ns: Any) -> Any:
    """Build the agent's ``Args`` from the flags that were given and train; returns its ``TrainResult``."""
    return train(args_from_namespace(ns))
