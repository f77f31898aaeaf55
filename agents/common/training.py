"""The hand-written training loop's shared parts, for the trainers of a scorer (:mod:`agents.reinforce`,
:mod:`agents.dvrl`): the run around the loop, periodic evaluation and checkpoints, the episode charts.

:func:`train_scorer` builds the training and evaluation envs, the network
(seeded by ``args.seed``; with ``--init-from MODEL`` then given a saved
scorer's weights, :mod:`agents.common.init_from`) and its
:class:`~agents.common.scorer.ScorerAgent`, runs the algorithm's ``learn`` and
saves ``OUT/model.pt`` with its sidecar. :class:`ScorerArgs` are the arguments
the scorer trainers add to every trainer's.
:func:`periodic` is what SB3's ``EvalCallback`` and ``CheckpointCallback`` do
for PPO: evaluate on the held-out seeds every ``eval_freq`` steps (the best
model kept under ``OUT/eval``) and checkpoint every ``checkpoint_freq``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.common import init_from, resume
from agents.common.args import CHART_KEYS, CommonArgs, TrainResult, make_logger
from agents.common.envs import eval_env, gen1_digests, train_env
from agents.common.networks import CandidateScorer
from agents.common.scorer import ScorerAgent
from agents.common.sidecar import TOY_ID, start_clock, write_sidecar


@dataclass(frozen=True)
class ScorerArgs(CommonArgs):
    """What the scorer trainers (REINFORCE, DVRL) take beyond every trainer's arguments."""

    resume: bool = False
    """continue from OUT/checkpoints/state.pt (saved every --checkpoint-freq steps) to the bytes of a run that
    never stopped, or start afresh where there is none; the same arguments, save a larger --timesteps
    (agents.common.resume)"""
    init_from: str | None = None
    """start from a saved scorer's weights instead of the seeded initialisation: its folder or model.pt, or a set
    of leave-one-kind-out folds (the fold trained on exactly the kinds of --workspace); its network must match
    (input features, hidden width, marginal input); the sidecar's train_seeds / train_workspaces add its own"""


@dataclass
class Progress:
    """The loop's counters: steps taken, the next evaluation and checkpoint, the best evaluation, returns."""

    next_eval: int
    next_ckpt: int
    next_state: int = 0  # the loop state's next save (agents.common.resume), at an episode boundary
    steps: int = 0
    best: float = -np.inf
    returns: list[float] = field(default_factory=list)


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


def log_charts(logger: Any, episode_return: float, info: dict[str, Any]) -> None:
    """``charts/``: the episode's return, and the validation and test scores of its last step's ``info``."""
    logger.record_mean("charts/episode_return", episode_return)
    for key, name in CHART_KEYS.items():
        if key in info:
            logger.record_mean(f"charts/{name}", float(info[key]))


def periodic(
    agent: ScorerAgent, evaluator: Any, args: CommonArgs, checkpoint_freq: int, logger: Any, run: Progress
) -> None:
    """Evaluate on the held-out seeds (the best model kept under OUT/eval) and checkpoint, when they are due."""
    out = Path(args.out)
    if evaluator is not None and run.steps >= run.next_eval:
        score = evaluate(agent, evaluator, len(args.eval_seeds))
        logger.record("eval/mean_reward", score)
        logger.dump(run.steps)
        if score > run.best:
            run.best = score
            (out / "eval").mkdir(exist_ok=True)
            agent.save(out / "eval" / "best_model.pt")
        run.next_eval += args.eval_freq
    if checkpoint_freq > 0 and run.steps >= run.next_ckpt:
        (out / "checkpoints").mkdir(exist_ok=True)
        agent.save(out / "checkpoints" / f"model_{run.steps}_steps.pt")
        run.next_ckpt += checkpoint_freq


def start_loop(
    args: Any, agent: ScorerAgent, optimizer: torch.optim.Optimizer, env: Any
) -> tuple[Progress, dict[str, Any] | None, Any]:
    """The loop's counters, the baseline's saved fields (None for a fresh start) and its logger: a fresh
    :class:`Progress`, or the one ``--resume`` restores with everything else (:mod:`agents.common.resume`)."""
    run = Progress(next_eval=args.eval_freq, next_ckpt=args.checkpoint_freq, next_state=args.checkpoint_freq)
    state, baseline = resume.load_state(args), None
    if state is not None:
        baseline = resume.restore(state, run, agent, optimizer, env)
        resume.keep_progress_csv(args.out, args.agent, run.steps)
        print(f"{args.agent}: resuming at step {run.steps} of {args.timesteps} ({resume.state_path(args.out)})",
              file=sys.stderr)  # fmt: skip
    return run, baseline, make_logger(args)


def at_boundary(
    args: Any,
    run: Progress,
    agent: ScorerAgent,
    optimizer: torch.optim.Optimizer,
    baseline: dict[str, Any],
    env: Any,
) -> None:
    """At an episode boundary with no loss pending: save the loop state when one is due (``checkpoint_freq``)."""
    if args.checkpoint_freq > 0 and run.steps >= run.next_state:
        run.next_state = (run.steps // args.checkpoint_freq + 1) * args.checkpoint_freq
        resume.save_state(args, run, agent, optimizer, baseline, env)


def train_scorer(
    args: ScorerArgs,
    network: Callable[[int, int], CandidateScorer],
    learn: Callable[[ScorerAgent, Any, Any, Any], Progress],
) -> TrainResult:
    """Train ``network(n_features, n_state)`` with ``learn(agent, env, evaluator, args)``; save it and its sidecar.

    The network is built after ``torch.manual_seed(args.seed)``; ``evaluator``
    is None when ``args.eval_freq`` is 0. Saves ``OUT/model.pt`` (the
    ``state_dict``) and ``OUT/model.json`` (its ``scorer`` field: the
    network's config, from which :meth:`ScorerAgent.load` rebuilds it; its
    ``gen1_sha256``: the training rooms' generation-1 digests, None on the toy). With ``args.init_from`` the
    seeded network is given that model's ``state_dict`` (:func:`agents.common.init_from.load_into`) and the
    sidecar names it (``init_from``; :func:`agents.common.init_from.merge`).
    """
    start_clock()
    args.check_extras()
    src = None
    if args.init_from is not None:
        src = init_from.source(args.init_from, args.train_workspaces())
        init_from.check_seeds(src, args.eval_seeds, args.protocol)
    out = Path(args.out)
    env_id, env_kwargs = args.env_spec()
    env, evaluator = train_env(env_id, env_kwargs), None
    if args.eval_freq > 0:
        evaluator = eval_env(env_id, env_kwargs, list(args.eval_seeds))
    try:
        torch.manual_seed(args.seed)
        k, f = env.observation_space["candidates"].shape  # type: ignore[index]
        n_state = env.observation_space["state"].shape[0]  # type: ignore[index]
        scorer = network(f, n_state)
        if src is not None:
            init_from.load_into(scorer, src)
        agent = ScorerAgent(scorer, args.seed)
        out.mkdir(parents=True, exist_ok=True)  # after the checks: a refused start leaves nothing
        run = learn(agent, env, evaluator, args)
        gen1 = None if env_id == TOY_ID else gen1_digests(env)
    finally:
        env.close()
        if evaluator is not None:
            evaluator.close()
    agent.save(out / "model.pt")
    record = args.record(
        "model.pt", int(k), gen1_sha256=gen1, scorer=agent.scorer.config, episodes=len(run.returns)
    )
    sidecar = write_sidecar(out, record if src is None else init_from.merge(record, src))
    return TrainResult(out / "model.pt", sidecar, run.returns)
