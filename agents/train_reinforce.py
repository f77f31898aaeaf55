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

``lcd train --agent reinforce --timesteps N --preset quick --out DIR`` runs
:func:`train` and saves ``DIR/model.pt`` (the scorer's ``state_dict``, read back
with ``torch.load(weights_only=True)``) and the sidecar ``DIR/model.json``.
Logged keys (SB3's logger: CSV, TensorBoard): ``charts/`` (episode return,
validation and test F-score), ``train/`` (loss, entropy, admit probability,
baseline), ``eval/`` (mean return on the held-out seeds), ``time/``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.logger import Logger, configure
from tqdm.auto import tqdm

from agents.learned import write_sidecar
from agents.policies import CandidateScorer
from agents.training import CommonArgs, TrainResult, eval_env, train_env


@dataclass(frozen=True)
class Args(CommonArgs):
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


def obs_tensors(obs: dict[str, np.ndarray]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One observation as batch-of-one tensors: (1, K, F), bool (1, K), (1, S)."""
    cand = torch.as_tensor(np.asarray(obs["candidates"], np.float32)).unsqueeze(0)
    valid = torch.as_tensor(np.asarray(obs["valid"]) > 0.5).unsqueeze(0)
    return cand, valid, torch.as_tensor(np.asarray(obs["state"], np.float32)).unsqueeze(0)


class ScorerAgent:
    """A :class:`CandidateScorer` that acts: sampled bits while training, ``p > 0.5`` when deterministic."""

    def __init__(self, scorer: CandidateScorer, seed: int = 0) -> None:
        self.scorer = scorer
        self.generator = torch.Generator().manual_seed(seed)

    def logits(self, obs: dict[str, np.ndarray], learn: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """(K + 1,) logits (admit bits, then filter) and (K + 1,) bool of the bits that count.

        ``learn``: first fold the observation into the scorer's input statistics (training only).
        """
        cand, valid, state = obs_tensors(obs)
        if learn:
            self.scorer.update_norms(cand, valid, state)
        admit, filt = self.scorer(cand, valid, state)
        return torch.cat([admit[0], filt]), torch.cat([valid[0], torch.ones(1, dtype=torch.bool)])

    def act(self, obs: dict[str, np.ndarray], deterministic: bool = True) -> np.ndarray:
        with torch.no_grad():
            logits, live = self.logits(obs)
            if deterministic:
                bits = logits > 0
            else:
                bits = torch.rand(logits.shape, generator=self.generator) < torch.sigmoid(logits)
        return (bits & live).numpy().astype(np.int8)

    def save(self, path: Path) -> None:
        torch.save(self.scorer.state_dict(), path)

    @classmethod
    def load(cls, path: Path, meta: dict[str, Any]) -> ScorerAgent:
        scorer = CandidateScorer(**meta["scorer"])
        scorer.load_state_dict(torch.load(path, weights_only=True, map_location="cpu"))
        scorer.eval()
        return cls(scorer)


def evaluate(agent: ScorerAgent, env: Any, episodes: int) -> float:
    """Mean return of deterministic episodes (``env`` picks the seeds)."""
    total = 0.0
    for _ in range(episodes):
        obs, _ = env.reset()
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.act(obs, deterministic=True))
            total += float(reward)
            done = terminated or truncated
    return total / episodes


def make_logger(args: Args) -> Logger:
    formats = ["csv"] + (["tensorboard"] if args.tensorboard else []) + (["stdout"] if args.verbose else [])
    return configure(str(Path(args.out) / "tb" / f"{args.agent}_1"), formats)


def train(args: Args) -> TrainResult:
    """Train the scorer for ``args.timesteps`` steps; save ``model.pt`` and its sidecar under ``args.out``."""
    if args.agent != "reinforce":
        raise ValueError(f"agent {args.agent!r} is not the REINFORCE agent; see agents.train_ppo")
    args.check_extras()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env_id, env_kwargs = args.env_spec()
    env, evaluator = train_env(env_id, env_kwargs), None
    if args.eval_freq > 0:
        evaluator = eval_env(env_id, env_kwargs, list(args.eval_seeds))
    torch.manual_seed(args.seed)
    k, f = env.observation_space["candidates"].shape  # type: ignore[index]
    agent = ScorerAgent(CandidateScorer(f, env.observation_space["state"].shape[0], args.hidden), args.seed)  # type: ignore[index]
    optimizer = torch.optim.Adam(agent.scorer.parameters(), lr=args.learning_rate)
    logger = make_logger(args)
    baseline: dict[int, float] = {}  # step index -> moving average of the return-to-go
    spread: dict[int, float] = {}  # step index -> moving average of the squared advantage (its scale)
    returns: list[float] = []
    losses: list[torch.Tensor] = []
    group: list[Rollout] = []  # rollouts of one drawn episode (samples_per_seed of them)
    steps, next_eval, next_ckpt, best = 0, args.eval_freq, args.checkpoint_freq, -np.inf
    bar = tqdm(total=args.timesteps, desc=args.agent, disable=not args.progress_bar)
    try:
        while steps < args.timesteps:
            # -- one episode with sampled admissions (a replay of the drawn one after the first) ------
            if group:
                obs, _ = env.reset(options={"repeat": True})
            else:
                obs, _ = env.reset(seed=args.seed if not returns else None)
            roll = Rollout()
            done = False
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
                steps += 1
                bar.update()
                done = terminated or truncated
            returns.append(sum(roll.rewards))
            group.append(roll)
            logger.record_mean("charts/episode_return", returns[-1])
            for key in ("f_score", "test_f_score"):
                if key in info:
                    logger.record_mean(f"charts/{'val_' if key == 'f_score' else ''}{key}", float(info[key]))
            logger.record_mean("train/admit_prob", float(np.mean(roll.admit_p)))
            logger.record_mean("train/entropy", float(torch.stack(roll.entropies).mean().detach()))
            if len(group) < args.samples_per_seed and steps < args.timesteps:
                continue
            # -- REINFORCE: return-to-go minus its baseline ------------------------------------------
            to_go = [returns_to_go(r.rewards, args.gamma) for r in group]
            for i, (roll, g_i) in enumerate(zip(group, to_go)):
                loss = torch.zeros(())
                for t, (g, lp, ent, bound) in enumerate(
                    zip(g_i, roll.log_probs, roll.entropies, roll.bounds)
                ):
                    others = [g_j[t] for j, g_j in enumerate(to_go) if j != i and t < len(g_j)]
                    m = args.baseline_momentum
                    if others:  # leave-one-out: the other rollouts of the same episode
                        raw = float(g) - float(np.mean(others))
                        v = spread.get(t, raw**2)  # the first group is scaled by itself
                    else:  # DVRL's moving average over the episodes seen so far
                        b = baseline.get(t, float(g))
                        raw = float(g) - b
                        baseline[t] = m * b + (1 - m) * float(g)
                        v = spread.get(t, 0.0)
                    advantage = raw / (np.sqrt(v) + 1e-6) if v > 0 else 0.0
                    spread[t] = m * spread.get(t, 0.0) + (1 - m) * raw**2
                    loss = loss - advantage * lp - args.entropy_coef * ent + args.bound_coef * bound
                losses.append(loss / len(roll.rewards))
            group = []
            if len(losses) >= args.episodes_per_update or steps >= args.timesteps:
                optimizer.zero_grad()
                total = torch.stack(losses).mean()
                total.backward()
                optimizer.step()
                logger.record("train/loss", float(total.detach()))
                logger.record("train/baseline", baseline.get(0, 0.0))
                logger.record("time/episodes", len(returns))
                logger.record("time/timesteps", steps)
                logger.dump(steps)
                losses = []
            # -- evaluation on the held-out seeds, checkpoints --------------------------------------
            if evaluator is not None and steps >= next_eval:
                score = evaluate(agent, evaluator, len(args.eval_seeds))
                logger.record("eval/mean_reward", score)
                logger.dump(steps)
                if score > best:
                    best = score
                    (out / "eval").mkdir(exist_ok=True)
                    agent.save(out / "eval" / "best_model.pt")
                next_eval += args.eval_freq
            if args.checkpoint_freq > 0 and steps >= next_ckpt:
                (out / "checkpoints").mkdir(exist_ok=True)
                agent.save(out / "checkpoints" / f"model_{steps}_steps.pt")
                next_ckpt += args.checkpoint_freq
    finally:
        bar.close()
        env.close()
        if evaluator is not None:
            evaluator.close()
        logger.close()
    agent.save(out / "model.pt")
    sidecar = write_sidecar(
        out, args.record("model.pt", int(k), scorer=agent.scorer.config, episodes=len(returns))
    )
    return TrainResult(out / "model.pt", sidecar, returns)
