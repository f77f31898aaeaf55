"""Train a per-candidate admission scorer with REINFORCE on the episode reward, as DVRL learns data values.

DVRL (Yoon, Arik and Pfister, "Data Valuation using Reinforcement Learning",
ICML 2020) scores every training sample with a small network, samples a
selection from the scores, and moves the scores by REINFORCE on the
validation performance minus its moving average. Here the samples are a
drive's candidates, the selection is the admit bits (plus the filter bit), and
the performance is the episode's validation F-score change: the return-to-go
of each step minus a moving average of it (per step index). Every candidate's
score gets a gradient each step, which is why this agent needs far fewer
environment steps than PPO.

``lcd train --agent reinforce --timesteps N --preset quick --out DIR`` (or
``python -m agents.reinforce ...``) runs :func:`train` and saves
``DIR/model.pt`` (the scorer's ``state_dict``, :mod:`agents.common.scorer`)
and the sidecar ``DIR/model.json``. The loop, in plain sight in :func:`learn`:
sample an episode (:func:`sample_episode`), replay it ``samples_per_seed``
times, weigh each step's log-probability by its advantage (:class:`Baseline`,
:func:`group_losses`), step Adam every ``episodes_per_update`` episodes,
evaluate and checkpoint (:func:`agents.common.training.periodic`).
Logged keys (SB3's logger: CSV, TensorBoard): ``charts/`` (episode return,
validation and test F-score), ``train/`` (loss, entropy, admit probability,
baseline), ``eval/`` (mean return on the held-out seeds), ``time/``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from agents.common import flags, training
from agents.common.args import TrainResult
from agents.common.networks import CandidateScorer
from agents.common.scorer import ScorerAgent
from agents.common.training import Progress, ScorerArgs, log_charts, periodic, train_scorer


@dataclass(frozen=True)
class Args(ScorerArgs):
    """REINFORCE's hyperparameters."""

    agent: str = "reinforce"
    out: str = "runs/agents/reinforce"
    learning_rate: float = 3e-3
    """Adam step size"""
    gamma: float = 1.0
    """discount of the return-to-go each step's admission is credited with (1: the rest of the episode)"""
    episodes_per_update: int = 4
    """episodes whose losses are averaged into one gradient step"""
    samples_per_seed: int = 1
    """rollouts of each drawn episode (same seed, workspace, group); with 2 or more each one's baseline is
    the mean return of the others (leave-one-out, Kool et al. 2019), which cancels the room-to-room spread"""
    baseline_momentum: float = 0.9
    """moving average of the return-to-go (DVRL's baseline): b <- m b + (1 - m) G"""
    entropy_coef: float = 0.01
    """bonus on the mean Bernoulli entropy of the valid slots (keeps exploring)"""
    prob_bound: float = 0.9
    """DVRL's threshold: the mean admit probability of a drive is kept in [1 - bound, bound]"""
    bound_coef: float = 10.0
    """weight of that penalty (it keeps the scores off saturation, where REINFORCE's gradient vanishes)"""
    hidden: int = 64
    """width of the scorer"""
    checkpoint_freq: int = 512
    """timesteps between checkpoints under OUT/checkpoints (0: none)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("episodes_per_update", "samples_per_seed"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")


@dataclass
class Rollout:
    """One sampled episode: per step the log-probability of the bits, entropy, bound penalty, reward."""

    log_probs: list[torch.Tensor] = field(default_factory=list)
    entropies: list[torch.Tensor] = field(default_factory=list)
    bounds: list[torch.Tensor] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    admit_p: list[float] = field(default_factory=list)


def returns_to_go(rewards: list[float], gamma: float) -> np.ndarray:
    """G_t = r_t + gamma G_{t+1}, per step of an episode."""
    out = np.zeros(len(rewards))
    for t in reversed(range(len(rewards))):
        out[t] = rewards[t] + (gamma * out[t + 1] if t + 1 < len(rewards) else 0.0)
    return out


def sample_episode(
    env: Any, agent: ScorerAgent, args: Args, obs: dict[str, np.ndarray]
) -> tuple[Rollout, Any]:
    """One episode from ``obs`` with sampled admissions; the rollout and the last step's info."""
    roll, done, info = Rollout(), False, {}
    while not done:
        logits, live = agent.logits(obs, learn=True)
        dist = torch.distributions.Bernoulli(logits=logits)
        bits = (torch.rand(logits.shape, generator=agent.generator) < dist.probs).float()
        roll.log_probs.append((dist.log_prob(bits) * live).sum())  # every candidate gets a gradient
        roll.entropies.append(dist.entropy()[live].mean())
        p = dist.probs[:-1][live[:-1]].mean() if live[:-1].any() else torch.tensor(0.5)
        roll.bounds.append(torch.relu(p - args.prob_bound) + torch.relu(1 - args.prob_bound - p))
        roll.admit_p.append(float(p.detach()))
        obs, reward, terminated, truncated, info = env.step(bits.numpy().astype(np.int8))
        roll.rewards.append(float(reward))
        done = terminated or truncated
    return roll, info


def log_episode(logger: Any, roll: Rollout, info: dict[str, Any]) -> None:
    """``charts/`` (return, validation and test F at the episode's end) and ``train/`` (admit probability, entropy)."""
    log_charts(logger, sum(roll.rewards), info)
    logger.record_mean("train/admit_prob", float(np.mean(roll.admit_p)))
    logger.record_mean("train/entropy", float(torch.stack(roll.entropies).mean().detach()))


class Baseline:
    """Per step index, the moving averages of the return-to-go (DVRL's baseline) and of the squared advantage."""

    def __init__(self, momentum: float) -> None:
        self.momentum = momentum
        self.mean: dict[int, float] = {}  # step index -> moving average of the return-to-go
        self.spread: dict[
            int, float
        ] = {}  # step index -> moving average of the squared advantage (its scale)

    def advantage(self, t: int, g: float, others: list[float]) -> float:
        """Step ``t``'s return-to-go ``g`` minus its baseline, over the advantage's moving scale.

        With ``others`` (the other rollouts' returns-to-go of the same episode) the
        baseline is their mean (leave-one-out), else the moving average.
        """
        m = self.momentum
        if others:  # leave-one-out: the other rollouts of the same episode
            raw = g - float(np.mean(others))
            v = self.spread.get(t, raw**2)  # the first group is scaled by itself
        else:  # DVRL's moving average over the episodes seen so far
            b = self.mean.get(t, g)
            raw = g - b
            self.mean[t] = m * b + (1 - m) * g
            v = self.spread.get(t, 0.0)
        self.spread[t] = m * self.spread.get(t, 0.0) + (1 - m) * raw**2
        return raw / (np.sqrt(v) + 1e-6) if v > 0 else 0.0


def group_losses(group: list[Rollout], args: Args, baseline: Baseline) -> list[torch.Tensor]:
    """REINFORCE's loss of each rollout of one drawn episode: advantage-weighted log-probabilities, per step."""
    to_go = [returns_to_go(r.rewards, args.gamma) for r in group]
    losses = []
    for i, (roll, g_i) in enumerate(zip(group, to_go)):
        loss = torch.zeros(())
        for t, (g, lp, ent, bound) in enumerate(zip(g_i, roll.log_probs, roll.entropies, roll.bounds)):
            others = [g_j[t] for j, g_j in enumerate(to_go) if j != i and t < len(g_j)]
            advantage = baseline.advantage(t, float(g), [float(x) for x in others])
            loss = loss - advantage * lp - args.entropy_coef * ent + args.bound_coef * bound
        losses.append(loss / len(roll.rewards))
    return losses


def learn(agent: ScorerAgent, env: Any, evaluator: Any, args: Args) -> Progress:
    """REINFORCE for ``args.timesteps`` steps; the loop's counters (the training episodes' returns among them)."""
    optimizer = torch.optim.Adam(agent.scorer.parameters(), lr=args.learning_rate)
    baseline = Baseline(args.baseline_momentum)
    run, saved, logger = training.start_loop(args, agent, optimizer, env)
    if saved is not None:
        baseline.mean, baseline.spread = saved["mean"], saved["spread"]
    losses: list[torch.Tensor] = []
    group: list[Rollout] = []  # rollouts of one drawn episode (samples_per_seed of them)
    bar = tqdm(total=args.timesteps, initial=run.steps, desc=args.agent, disable=not args.progress_bar)
    try:
        while run.steps < args.timesteps:
            if group:  # a replay of the drawn episode
                obs, _ = env.reset(options={"repeat": True})
            else:
                obs, _ = env.reset(seed=args.seed if not run.returns else None)
            roll, info = sample_episode(env, agent, args, obs)
            run.steps += len(roll.rewards)
            bar.update(len(roll.rewards))
            run.returns.append(sum(roll.rewards))
            group.append(roll)
            log_episode(logger, roll, info)
            if len(group) < args.samples_per_seed and run.steps < args.timesteps:
                continue
            losses += group_losses(group, args, baseline)
            group = []
            if len(losses) >= args.episodes_per_update or run.steps >= args.timesteps:
                optimizer.zero_grad()
                total = torch.stack(losses).mean()
                total.backward()
                optimizer.step()
                logger.record("train/loss", float(total.detach()))
                logger.record("train/baseline", baseline.mean.get(0, 0.0))
                logger.record("time/episodes", len(run.returns))
                logger.record("time/timesteps", run.steps)
                logger.dump(run.steps)
                losses = []
            periodic(agent, evaluator, args, args.checkpoint_freq, logger, run)
            if not losses:  # an update just ran (the group is empty here): a boundary to resume from
                training.at_boundary(
                    args, run, agent, optimizer, {"mean": baseline.mean, "spread": baseline.spread}, env
                )
    finally:
        bar.close()
        logger.close()
    return run


def train(args: Args) -> TrainResult:
    """Train the scorer for ``args.timesteps`` steps; save ``model.pt`` and its sidecar under ``args.out``."""
    if args.agent != "reinforce":
        raise ValueError(f"agent {args.agent!r} is not the REINFORCE agent; see agents.ppo")
    return train_scorer(args, lambda f, n_state: CandidateScorer(f, n_state, args.hidden), learn)


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.reinforce``: :class:`Args`' flags, then :func:`train`; the exit status."""
    return flags.main(
        Args, train, ("reinforce",), argv, prog="python -m agents.reinforce", description=__doc__
    )


if __name__ == "__main__":
    sys.exit(main())
