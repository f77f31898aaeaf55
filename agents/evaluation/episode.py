"""Run one agent for one episode of an LCD env and tabulate it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from agents.common.agent import Agent

ROW_KEYS = ("generation", "round", "candidates", "truncated", "admitted", "admitted_real", "filtered",
            "generic_kept", "precision", "recall", "f_score")  # fmt: skip


@dataclass
class Episode:
    """One episode: the reset info, one row per step, the return and the test scores."""

    agent: str
    seed: int
    dataset: str
    initial: dict[str, Any]
    steps: list[dict[str, Any]] = field(default_factory=list)
    episode_return: float = 0.0
    test: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"agent": self.agent, "seed": self.seed, "dataset": self.dataset, "initial": self.initial,
                "steps": self.steps, "return": self.episode_return, "test": self.test}  # fmt: skip


def _plain(info: dict[str, Any]) -> dict[str, Any]:
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in info.items()}


def admission_truth(env: gym.Env[Any, Any], obs: dict[str, Any], action: np.ndarray) -> dict[str, int]:
    """How ``action`` admits against ground truth (evaluation only, never seen by the agent): the valid
    slots that touch real change (``real_candidates``), the admitted ones (``admitted_slots``) and the
    admitted ones that touch real change (``admitted_touching``); empty off an LCD env or on an unlabelled drive.

    Admission precision is ``admitted_touching / admitted_slots``, recall ``admitted_touching / real_candidates``.
    """
    overlap_of = getattr(env.unwrapped, "candidate_overlap", None)
    if overlap_of is None:
        return {}
    try:
        touch = np.asarray(overlap_of()) > 0.0
    except ValueError:  # an unlabelled drive: no ground truth
        return {}
    valid = np.asarray(obs["valid"]) > 0.5
    admit = (np.asarray(action)[: len(valid)] > 0) & valid
    return {"real_candidates": int((touch & valid).sum()), "admitted_slots": int(admit.sum()),
            "admitted_touching": int((touch & admit).sum())}  # fmt: skip


def run_episode(
    env: gym.Env[Any, Any], agent: Agent, seed: int, options: dict[str, Any] | None = None
) -> Episode:
    """Reset ``env`` with ``seed``, let ``agent`` act until the episode ends."""
    obs, info = env.reset(seed=seed, options=options)
    agent.reset(seed)
    ep = Episode(agent.name, seed, str(info["dataset"]), _plain(info))
    done = False
    while not done:
        action = agent.act(obs)
        truth = admission_truth(env, obs, action)
        obs, reward, terminated, truncated, info = env.step(action)
        row = _plain(info)
        row["reward"] = float(reward)
        row.update(truth)
        ep.steps.append(row)
        ep.episode_return += float(reward)
        done = terminated or truncated
    ep.test = {k[5:]: float(v) for k, v in info.items() if k.startswith("test_")}
    return ep


def episode_table(ep: Episode) -> str:
    """A markdown table of the episode: generation 1, then one row per drive, then the test scores."""
    head = "| gen | drive | cand | trunc | admitted | real % | filter | generic kept | P | R | F | reward |"
    lines = [f"{ep.agent} on {ep.dataset}, seed {ep.seed}", "", head, "|" + "---|" * 12]
    i = ep.initial
    lines.append(
        f"| 1 | - | - | - | - | - | - | - | {i['precision']:.1f} | {i['recall']:.1f} | {i['f_score']:.1f} | - |"
    )
    for r in ep.steps:
        real = "-" if r["admitted_real"] is None else f"{100 * r['admitted_real']:.0f}"
        lines.append(
            f"| {r['generation']} | {r['round']} | {r['candidates']} | "
            f"{r['truncated']} | {r['admitted']} | {real} | {'on' if r['filtered'] else 'off'} | "
            f"{r['generic_kept']} | {r['precision']:.1f} | {r['recall']:.1f} | {r['f_score']:.1f} | {r['reward']:+.2f} |"
        )
    lines += ["", f"return {ep.episode_return:+.2f} points; test drive: "
              + (f"P {ep.test['precision']:.1f}  R {ep.test['recall']:.1f}  F {ep.test['f_score']:.1f}" if ep.test else "-")]  # fmt: skip
    return "\n".join(lines)
