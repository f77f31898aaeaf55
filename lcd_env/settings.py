"""The LCD env's constructor arguments, checked once: every bad value refused with an error naming it."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lcd.data.folder import FolderDataset, read_folder
from lcd.lifelong import LifelongConfig, lifelong_config
from lcd.lifelong.config import PROTOCOL_OVERRIDES
from lcd.presets import PRESET_NAMES, preset_fields
from lcd.sim.config import PRESETS, WORKSPACE_KINDS, check_workspace_kind

__all__ = [
    "BUDGETS",
    "DEFAULT_MAX_CANDIDATES",
    "FAST_BUDGET",
    "LIFELONG_V1",
    "LIFELONG_V2",
    "MAX_ROUNDS",
    "PROTOCOLS",
    "REWARD_MODES",
    "REWARD_SCORES",
    "SCHEDULES",
    "EnvSettings",
    "check_dataset_name",
    "check_group",
    "check_settings",
    "check_workspace",
    "default_cache_dir",
    "workspace_pool",
]

MAX_ROUNDS = 100  # the most drives one episode may learn from (max_episode_steps of the registered ids)
REWARD_MODES = ("delta", "final")
REWARD_SCORES = ("f", "ap")  # validation F at the fixed threshold, or pixel average precision
SCHEDULES = ("retrain", "1", "2", "mixed", "alternate")  # object groups of the drives after the first
FAST_BUDGET: dict[str, Any] = {"retrain_iterations": 50, "filter_epochs": 2, "synthetic_pairs": 64}
"""A retraining budget for agents that need many steps (its test F: docs/results/agents.md)."""
BUDGETS: dict[str, dict[str, Any]] = {"preset": {}, "fast": FAST_BUDGET}
LIFELONG_V1: dict[str, Any] = PROTOCOL_OVERRIDES["v1"]
"""The lifelong protocol's retraining (``protocol="v1"``, ``LCD-v1``): see the env's Version History."""
LIFELONG_V2: dict[str, Any] = PROTOCOL_OVERRIDES["v2"]
"""Its revision (``protocol="v2"``, ``LCD-v2``): see the env's Version History."""
PROTOCOLS: dict[str, dict[str, Any]] = PROTOCOL_OVERRIDES
DEFAULT_MAX_CANDIDATES = {p: int(preset_fields(p, "env")["max_candidates"]) for p in PRESET_NAMES}
RENDER_MODES = ("rgb_array",)


def default_cache_dir() -> str:
    """``$LCD_CACHE_DIR``, else ``~/.cache/lcd``: where generation-1 detectors are cached."""
    return os.environ.get("LCD_CACHE_DIR") or str(Path.home() / ".cache" / "lcd")


@dataclass(frozen=True)
class EnvSettings:
    """Checked constructor arguments of the env (see its docstring for each)."""

    workspace: str
    test_group: int | str
    preset: str
    rounds: int
    max_candidates: int
    reward_mode: str
    reward_score: str
    schedule: str
    seen_test: bool
    validation_drives: int
    protocol: str
    budget: str
    seed_pool: list[int] | None
    render_mode: str | None
    cfg: LifelongConfig
    folder: FolderDataset | None
    dataset_name: str | None
    cache_dir: str


def check_workspace(name: str) -> str:
    """``"random"``, a workspace kind (full name or code) as its full name, or a comma-separated pool of
    two or more distinct kinds (e.g. ``"CS,LR,CR"``: each episode draws one) as their full names."""
    if name == "random":
        return name
    parts = name.split(",") if isinstance(name, str) else [name]
    try:
        kinds = [check_workspace_kind(part.strip()) for part in parts]
    except (ValueError, AttributeError):
        raise ValueError(
            f"unknown workspace {name!r}; valid: random, {', '.join(WORKSPACE_KINDS)} (or CS, CR, LR, COR), "
            "or a comma-separated pool of them"
        ) from None
    if len(set(kinds)) != len(kinds):
        raise ValueError(f"workspace pool {name!r} names a kind twice")
    return ",".join(kinds)


def workspace_pool(workspace: str) -> tuple[str, ...]:
    """The kinds an episode of ``workspace`` (checked by :func:`check_workspace`) may be drawn from."""
    return WORKSPACE_KINDS if workspace == "random" else tuple(workspace.split(","))


def check_group(group: int | str) -> int | str:
    """1, 2 or ``"random"``."""
    if group == "random" or (isinstance(group, int) and not isinstance(group, bool) and group in (1, 2)):
        return group
    raise ValueError(f"test_group must be 1, 2 or 'random', got {group!r}")


def check_dataset_name(folder: FolderDataset, name: str | None) -> None:
    """``name`` picks one dataset of ``folder`` (None only when it holds one)."""
    names = folder.dataset_names
    if (name is None and len(names) != 1) or (name is not None and name not in names):
        raise ValueError(f"{folder.root} holds datasets {names}; pass dataset_name= one of them")


def _check_choices(**named: tuple[Any, tuple[Any, ...] | dict[str, Any]]) -> None:
    for name, (value, valid) in named.items():
        if value not in valid:
            raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(map(str, valid))}")


def _check_int(name: str, value: Any, low: int, high: int | None = None) -> None:
    ok = isinstance(value, int) and not isinstance(value, bool) and value >= low
    if not ok or (high is not None and value > high):
        where = f"in [{low}, {high}]" if high is not None else f">= {low}"
        raise ValueError(f"{name} must be an int {where}, got {value!r}")


def _check_seed_pool(seed_pool: list[int] | None) -> list[int] | None:
    if seed_pool is None:
        return None
    pool = list(seed_pool)
    if not pool or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in pool):
        raise ValueError(f"seed_pool must be a non-empty list of ints >= 0, got {seed_pool!r}")
    return pool


def check_settings(
    *,
    workspace: str,
    test_group: int | str,
    preset: str,
    rounds: int,
    max_candidates: int | None,
    reward_mode: str,
    dataset: str | None,
    dataset_name: str | None,
    cache_dir: str | None,
    lifelong: dict[str, Any] | None,
    seed_pool: list[int] | None,
    render_mode: str | None,
    budget: str,
    reward_score: str,
    schedule: str,
    seen_test: bool,
    protocol: str,
    validation_drives: int,
) -> EnvSettings:
    """Every argument checked in turn (the first bad one raises ``ValueError`` naming it); the folder
    dataset is read and its ``dataset_name`` checked; the lifelong config built from the preset, the
    budget's, the protocol's and ``lifelong``'s overrides, in that order."""
    _check_choices(budget=(budget, BUDGETS), protocol=(protocol, PROTOCOLS), reward_score=(reward_score, REWARD_SCORES),
                   schedule=(schedule, SCHEDULES))  # fmt: skip
    if not isinstance(seen_test, bool):
        raise ValueError(f"seen_test must be a bool, got {seen_test!r}")
    _check_int("validation_drives", validation_drives, 1)
    if dataset is not None and validation_drives > 1:
        raise ValueError(
            f"validation_drives={validation_drives} needs the simulator: a folder dataset has one validation drive"
        )
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; valid presets: {', '.join(PRESETS)}")
    workspace, test_group = check_workspace(workspace), check_group(test_group)
    _check_int("rounds", rounds, 1, MAX_ROUNDS)
    max_candidates = DEFAULT_MAX_CANDIDATES[preset] if max_candidates is None else max_candidates
    _check_int("max_candidates", max_candidates, 1)
    _check_choices(reward_mode=(reward_mode, REWARD_MODES))
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"unknown render_mode {render_mode!r}; valid: rgb_array or None")
    seed_pool = _check_seed_pool(seed_pool)
    if lifelong is not None and (not isinstance(lifelong, dict) or "preset" in lifelong):
        raise ValueError(
            f"lifelong must be a dict of LifelongConfig overrides without 'preset' (pass preset=...), got {lifelong!r}"
        )
    cfg = lifelong_config(preset, **{**BUDGETS[budget], **PROTOCOLS[protocol], **(lifelong or {})})
    folder = None if dataset is None else read_folder(dataset)
    if folder is not None:
        check_dataset_name(folder, dataset_name)
    return EnvSettings(workspace, test_group, preset, rounds, max_candidates, reward_mode, reward_score, schedule,
                       seen_test, validation_drives, protocol, budget, seed_pool, render_mode, cfg, folder,
                       dataset_name, default_cache_dir() if cache_dir is None else cache_dir)  # fmt: skip
