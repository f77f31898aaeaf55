"""Train PPO or MaskablePPO on LCD-v0 with the set policy (or SB3's flat MLP, the naive reference).

``lcd train --agent ppo-set --timesteps N --preset quick --out DIR`` (or
``python -m agents.ppo --agent ppo-set ...``, the same flags but those of the
other trainers) runs :func:`train`: stable-baselines3's own machinery from end
to end (``learn`` with its progress bar, ``EvalCallback`` on held-out episode
seeds, ``CheckpointCallback``, TensorBoard through SB3's logger), then saves
``DIR/model.zip`` and its sidecar ``DIR/model.json`` (:mod:`agents.common.sidecar`).

Agents: ``ppo-set`` (DeepSets policy, :class:`agents.common.policies.SetPolicy`),
``ppo-attn`` (the same with a self-attention block), ``ppo-mlp`` (SB3's
``MultiInputPolicy`` over the padded vector), ``maskable-ppo-set`` and
``maskable-ppo-mlp`` (sb3-contrib's MaskablePPO, masks from
``env.action_masks()``). Logged keys: SB3's ``rollout/``, ``train/``,
``time/``, ``eval/``, and ``charts/`` (the return, validation and test F-score and,
at v1, test pixel AP at episode end; the admitted share of the candidates).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback
from stable_baselines3.common.monitor import Monitor
from torch import nn

from agents.common import flags, sb3_resume
from agents.common.args import CHART_KEYS, CommonArgs, TrainResult
from agents.common.envs import eval_env, gen1_digests, train_env
from agents.common.policies import SetPolicy
from agents.common.resume import keep_progress_csv
from agents.common.sidecar import LEARNED, TOY_ID, start_clock, write_sidecar

ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}
AGENTS = tuple(name for name, (algo, _) in LEARNED.items() if algo in ("PPO", "MaskablePPO"))


@dataclass(frozen=True)
class Args(CommonArgs):
    """PPO's hyperparameters (SB3 names); the defaults suit short episodes of expensive steps."""

    n_steps: int = 64
    """env steps per rollout (one PPO update each)"""
    batch_size: int = 32
    """minibatch size"""
    n_epochs: int = 10
    """passes over each rollout"""
    learning_rate: float = 1e-3
    """Adam step size (on the toy, 1e-3 learns fastest; 3e-3 collapses)"""
    gamma: float = 1.0
    """episodes are a few drives and the delta reward sums to final minus initial F: no discount"""
    gae_lambda: float = 0.95
    """GAE's lambda: the bias-variance trade-off of the advantage estimate"""
    ent_coef: float = 0.0
    """weight of the entropy bonus in the loss"""
    clip_range: float = 0.2
    """PPO's clipping of the probability ratio"""
    hidden: int = 64
    """width of the set policy's layers"""
    activation: str = ""
    """hidden activation, relu or tanh; '': relu for the set policies, tanh (SB3's default) for ppo-mlp"""
    checkpoint_freq: int = 512
    """timesteps between checkpoints under OUT/checkpoints (0: none); the loop itself is saved there too, at the
    next rollout that ends an episode, and at the end (agents.common.sb3_resume)"""
    resume: bool = False
    """continue from OUT/checkpoints/resume.zip and resume.pt to the weights of a run that never stopped, or
    start afresh where there are none; the same arguments, save a larger --timesteps"""


class EpisodeCharts(BaseCallback):
    """Logs ``charts/`` keys from the env's infos: at episode end its return (Monitor's) and validation and test
    scores (:data:`~agents.common.args.CHART_KEYS`), as the scorer trainers do; the admitted share per step."""

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if info.get("admitted") is not None and info.get("candidates"):
                self.logger.record_mean("charts/admitted_frac", info["admitted"] / info["candidates"])
            if done:
                if "episode" in info:
                    self.logger.record_mean("charts/episode_return", float(info["episode"]["r"]))
                for key, name in CHART_KEYS.items():
                    if key in info:
                        self.logger.record_mean(f"charts/{name}", float(info[key]))
        return True


def algorithm(algo: str) -> tuple[Any, Any]:
    """(the SB3 algorithm class, its set policy) of ``algo``; sb3-contrib is imported for MaskablePPO only."""
    if algo == "MaskablePPO":
        from sb3_contrib import MaskablePPO

        from agents.common.maskable import MaskableSetPolicy

        return MaskablePPO, MaskableSetPolicy
    from stable_baselines3 import PPO

    return PPO, SetPolicy


def make_model(args: Args, env: Any) -> Any:
    """The SB3 model of ``args.agent`` on ``env``."""
    algo, policy = LEARNED[args.agent]
    Algo, set_policy = algorithm(algo)
    activation = args.activation or ("tanh" if policy == "mlp" else "relu")
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {', '.join(ACTIVATIONS)}, got {activation!r}")
    policy_kwargs: dict[str, Any] = {"activation_fn": ACTIVATIONS[activation]}
    if policy == "mlp":
        policy_cls: Any = "MultiInputPolicy"
    else:
        policy_cls = set_policy
        policy_kwargs.update(hidden=args.hidden, attention=policy == "attention")
    tb = str(Path(args.out) / "tb") if args.tensorboard else None
    return Algo(policy_cls, env, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.n_epochs,
                learning_rate=args.learning_rate, gamma=args.gamma, gae_lambda=args.gae_lambda,
                ent_coef=args.ent_coef, clip_range=args.clip_range, policy_kwargs=policy_kwargs,
                tensorboard_log=tb, seed=args.seed, device="cpu", verbose=args.verbose)  # fmt: skip


def callbacks(args: Args) -> list[BaseCallback]:
    """Episode charts, evaluation on the held-out seeds (best model kept), checkpoints."""
    out = Path(args.out)
    env_id, env_kwargs = args.env_spec()
    cbs: list[BaseCallback] = [EpisodeCharts()]
    if args.eval_freq > 0:
        evaluator: Any = EvalCallback
        if LEARNED[args.agent][0] == "MaskablePPO":
            from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback as evaluator
        seeds = list(args.eval_seeds)
        cbs.append(evaluator(Monitor(eval_env(env_id, env_kwargs, seeds)), n_eval_episodes=len(seeds),
                             eval_freq=args.eval_freq, best_model_save_path=str(out / "eval"),
                             log_path=str(out / "eval"), deterministic=True, verbose=args.verbose))  # fmt: skip
    if args.checkpoint_freq > 0:
        cbs.append(CheckpointCallback(args.checkpoint_freq, str(out / "checkpoints"), name_prefix="model"))
    return cbs


def train(args: Args) -> TrainResult:
    """Train ``args.agent`` for ``args.timesteps`` steps; save the model and its sidecar under ``args.out``."""
    start_clock()
    if LEARNED[args.agent][0] not in ("PPO", "MaskablePPO"):
        raise ValueError(f"agent {args.agent!r} is not a PPO agent; see agents.reinforce")
    args.check_extras()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env_id, env_kwargs = args.env_spec()
    env = Monitor(sb3_resume.RecordDraw(train_env(env_id, env_kwargs)))
    try:
        cbs = callbacks(args)
        counted = [cb for cb in cbs if isinstance(cb, (EvalCallback, CheckpointCallback))]
        resumed = sb3_resume.load(args, algorithm(LEARNED[args.agent][0])[0], env, counted)
        model, next_save = resumed if resumed else (make_model(args, env), args.checkpoint_freq)
        if resumed:
            keep_progress_csv(args.out, args.agent, model.num_timesteps)
            print(f"{args.agent}: resuming at step {model.num_timesteps} of {args.timesteps} "
                  f"({sb3_resume.paths(args.out)[1]})", file=sys.stderr)  # fmt: skip
        if args.checkpoint_freq > 0:
            saver = sb3_resume.SaveLoop(args, args.checkpoint_freq, counted)
            saver.next_save = next_save
            cbs.append(saver)
        model.learn(args.timesteps - model.num_timesteps, callback=CallbackList([sb3_resume.RestoreLogger(), *cbs]),
                    tb_log_name=args.agent, reset_num_timesteps=not resumed,
                    progress_bar=args.progress_bar)  # fmt: skip
        model.save(out / "model.zip")
        gen1 = None if env_id == TOY_ID else gen1_digests(model.get_env())  # SB3's VecEnv around env
        returns = [float(r) for r in env.get_episode_rewards()]
        k = int(np.prod(env.observation_space["candidates"].shape[:1]))  # type: ignore[index]
    finally:
        env.close()
    sidecar = write_sidecar(out, args.record("model.zip", k, gen1_sha256=gen1, episodes=len(returns)))
    return TrainResult(out / "model.zip", sidecar, returns)


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.ppo``: :class:`Args`' flags, then :func:`train`; the exit status."""
    return flags.main(Args, train, AGENTS, argv, prog="python -m agents.ppo", description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
