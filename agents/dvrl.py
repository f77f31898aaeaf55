"""Data valuation by reinforcement learning (DVRL) over a drive's candidates: each drive a one-step bandit.

DVRL (Yoon, Arik and Pfister, "Data Valuation using Reinforcement Learning",
ICML 2020) trains a *data value estimator*: a network that gives every
training sample a selection probability from the sample and its "marginal"
(how it stands against the rest). A selection is sampled from those
probabilities, the predictor is retrained on the selected samples, and the
estimator is moved by REINFORCE on the validation performance that selection
bought, minus ``delta``, a moving average of that performance. A regulariser
keeps the mean selection probability inside ``[1 - threshold, threshold]``.

Here a sample is a drive's candidate and the retraining is the env's step:

- **Reward.** Each drive is its own bandit round: the selection's reward is
  the step's reward (100 x the validation F change its retraining caused),
  against ``delta``, the moving average of the rewards of earlier drives at
  the same drive index (with one drive per episode, DVRL's single delta).
  Nothing is credited with later drives, unlike :mod:`agents.reinforce`,
  whose advantage is the episode's return-to-go.
- **Value estimator.** :class:`~agents.common.networks.CandidateScorer` with
  ``marginal`` set: each candidate's input is its observed features plus
  :func:`~agents.common.networks.marginal`, its detector confidence
  (``--marginal-feature``, ``prob_mean``) minus the drive's mean over the
  valid slots. Computed from the observation alone, so the saved model acts
  wherever it is loaded.
- **Loss** of a drive with selection ``a``, selection probabilities ``p``
  over its ``n`` valid slots and reward ``r``::

      L = -(r - delta) * log pi(a) + reg_coef * (max(0, mean(p) - threshold) + max(0, epsilon - mean(p)))

  ``log pi(a)``: the sum of the Bernoulli log-probabilities of the valid
  slots' bits and of the filter bit. The filter bit is handled as
  :mod:`agents.reinforce` handles it: one Bernoulli per drive from the
  scorer's filter logit (the state and the mean candidate embedding),
  credited with the same reward; it is not a candidate, so it is not in
  ``mean(p)``. Losses of ``drives_per_update`` drives are averaged into one
  Adam step.

``lcd train --agent dvrl --timesteps N --preset quick --out DIR`` (or
``python -m agents.dvrl ...``) saves ``DIR/model.pt`` (the estimator's
``state_dict``, :mod:`agents.common.scorer`) and the sidecar ``DIR/model.json``.
Logged keys (SB3's logger): ``charts/`` (episode return, validation and test
F), ``train/`` (loss, selection probability, advantage, delta, penalty),
``eval/``, ``time/``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from agents.common import flags, training
from agents.common.args import TrainResult
from agents.common.networks import CandidateScorer
from agents.common.scorer import ScorerAgent
from agents.common.training import Progress, ScorerArgs, log_charts, periodic, train_scorer
from lcd.candidates import FEATURES

FEATURE_NAMES = tuple(f.name for f in FEATURES)


@dataclass(frozen=True)
class Args(ScorerArgs):
    """DVRL's hyperparameters."""

    agent: str = "dvrl"
    out: str = "runs/agents/dvrl"
    learning_rate: float = 3e-3
    """Adam step size of the value estimator"""
    drives_per_update: int = 4
    """drives (bandit rounds) whose losses are averaged into one gradient step"""
    delta_momentum: float = 0.9
    """DVRL's delta, the moving average of the reward per drive index: delta <- m delta + (1 - m) r"""
    epsilon: float = 0.1
    """floor of a drive's mean selection probability: below it the regulariser pulls it up"""
    threshold: float = 0.9
    """ceiling of a drive's mean selection probability (DVRL's threshold): above it the regulariser pulls it down"""
    reg_coef: float = 100.0
    """weight of the selection-rate regulariser, against advantages in points"""
    marginal_feature: str = "prob_mean"
    """candidate feature whose deviation from the drive's mean (valid slots) is the estimator's marginal input"""
    hidden: int = 64
    """width of the value estimator"""
    checkpoint_freq: int = 512
    """timesteps between checkpoints under OUT/checkpoints (0: none)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.drives_per_update < 1:
            raise ValueError(f"drives_per_update must be >= 1, got {self.drives_per_update}")
        if not 0.0 <= self.epsilon < self.threshold <= 1.0:
            raise ValueError(
                f"want 0 <= epsilon < threshold <= 1, got epsilon {self.epsilon}, threshold {self.threshold}"
            )
        if not 0.0 <= self.delta_momentum < 1.0:
            raise ValueError(f"delta_momentum must be in [0, 1), got {self.delta_momentum}")
        if self.marginal_feature not in FEATURE_NAMES:
            raise ValueError(
                f"unknown marginal_feature {self.marginal_feature!r}; valid: {', '.join(FEATURE_NAMES)}"
            )


def selection_penalty(mean_p: torch.Tensor, epsilon: float, threshold: float) -> torch.Tensor:
    """DVRL's regulariser on a drive's mean selection probability: 0 inside [epsilon, threshold], linear outside."""
    return torch.relu(mean_p - threshold) + torch.relu(epsilon - mean_p)


def drive_loss(log_prob: torch.Tensor, advantage: float, mean_p: torch.Tensor, args: Args) -> torch.Tensor:
    """One drive's loss: ``-(r - delta) log pi(a) + reg_coef * penalty(mean(p))``."""
    penalty = selection_penalty(mean_p, args.epsilon, args.threshold)
    return -advantage * log_prob + args.reg_coef * penalty


class Delta:
    """DVRL's baseline: per drive index, the moving average of the reward."""

    def __init__(self, momentum: float) -> None:
        self.momentum = momentum
        self.mean: dict[int, float] = {}  # drive index in the episode -> moving average of its reward

    def advantage(self, t: int, reward: float) -> float:
        """``reward - delta_t`` (0 for the first reward at index ``t``), then ``delta_t`` moves towards it."""
        delta = self.mean.get(t, reward)
        self.mean[t] = self.momentum * delta + (1 - self.momentum) * reward
        return reward - delta


@dataclass
class Selection:
    """One drive's sampled selection: the bits, their log-probability, the mean selection probability."""

    bits: np.ndarray  # (K + 1,) int8: admit bits, then the filter bit
    log_prob: torch.Tensor  # (): sum over the valid slots and the filter bit
    mean_p: torch.Tensor  # (): over the valid slots (0.5 for a drive without candidates: no penalty)


def select(agent: ScorerAgent, obs: dict[str, np.ndarray]) -> Selection:
    """Sample the admit and filter bits of one drive from the estimator (its input statistics updated first)."""
    logits, live = agent.logits(obs, learn=True)
    dist = torch.distributions.Bernoulli(logits=logits)
    bits = (torch.rand(logits.shape, generator=agent.generator) < dist.probs).float()
    slots = live[:-1]
    mean_p = dist.probs[:-1][slots].mean() if slots.any() else torch.tensor(0.5)
    log_prob = (dist.log_prob(bits) * live).sum()
    return Selection((bits.bool() & live).numpy().astype(np.int8), log_prob, mean_p)


def update(optimizer: torch.optim.Optimizer, losses: list[torch.Tensor], logger: Any) -> None:
    """One Adam step on the mean of ``losses``."""
    optimizer.zero_grad()
    total = torch.stack(losses).mean()
    total.backward()
    optimizer.step()
    logger.record("train/loss", float(total.detach()))


def learn(agent: ScorerAgent, env: Any, evaluator: Any, args: Args) -> Progress:
    """DVRL for ``args.timesteps`` drives (whole episodes); the loop's counters."""
    optimizer = torch.optim.Adam(agent.scorer.parameters(), lr=args.learning_rate)
    delta = Delta(args.delta_momentum)
    run, saved, logger = training.start_loop(args, agent, optimizer, env)
    if saved is not None:
        delta.mean = saved["mean"]
    losses: list[torch.Tensor] = []
    bar = tqdm(total=args.timesteps, initial=run.steps, desc=args.agent, disable=not args.progress_bar)
    try:
        while run.steps < args.timesteps:
            obs, _ = env.reset(seed=args.seed if not run.returns else None)
            done, t, episode_return, info = False, 0, 0.0, {}
            while not done:
                sel = select(agent, obs)
                obs, reward, terminated, truncated, info = env.step(sel.bits)
                advantage = delta.advantage(t, float(reward))
                losses.append(drive_loss(sel.log_prob, advantage, sel.mean_p, args))
                logger.record_mean("train/selection_prob", float(sel.mean_p.detach()))
                logger.record_mean("train/advantage", advantage)
                done, t, episode_return = terminated or truncated, t + 1, episode_return + float(reward)
                if len(losses) >= args.drives_per_update:
                    update(optimizer, losses, logger)
                    losses = []
            run.steps += t
            bar.update(t)
            run.returns.append(episode_return)
            log_charts(logger, episode_return, info)
            if losses and run.steps >= args.timesteps:
                update(optimizer, losses, logger)
            logger.record("train/delta", delta.mean.get(0, 0.0))
            logger.record("time/episodes", len(run.returns))
            logger.record("time/timesteps", run.steps)
            logger.dump(run.steps)
            periodic(agent, evaluator, args, args.checkpoint_freq, logger, run)
            if not losses:  # no drive waits for its update: a boundary to resume from
                training.at_boundary(args, run, agent, optimizer, {"mean": delta.mean}, env)
    finally:
        bar.close()
        logger.close()
    return run


def estimator(args: Args) -> Any:
    """The value estimator's constructor: ``(n_features, n_state) -> CandidateScorer`` with the marginal input."""
    column = FEATURE_NAMES.index(args.marginal_feature)
    return lambda n_features, n_state: CandidateScorer(n_features, n_state, args.hidden, marginal=column)


def train(args: Args) -> TrainResult:
    """Train the value estimator for ``args.timesteps`` drives; save ``model.pt`` and its sidecar under ``args.out``."""
    if args.agent != "dvrl":
        raise ValueError(f"agent {args.agent!r} is not the DVRL agent; see agents.ppo, agents.reinforce")
    return train_scorer(args, estimator(args), learn)


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.dvrl``: :class:`Args`' flags, then :func:`train`; the exit status."""
    return flags.main(Args, train, ("dvrl",), argv, prog="python -m agents.dvrl", description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
