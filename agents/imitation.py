"""Train a per-candidate admission scorer by imitating the oracle on the training rooms (behaviour cloning).

The oracle admits exactly the candidates that overlap real change; its labels
come from the simulator's ground truth (``env.unwrapped.candidate_truth()``),
which exists for the training rooms and is never part of the observation
(``target="oracle-touch"`` imitates every candidate with a real pixel,
``candidate_overlap() > 0``, the lifelong benchmark's best control). This
agent fits the REINFORCE agent's network (:class:`~agents.common.networks.CandidateScorer`)
to those labels with a class-weighted binary cross-entropy, so that on rooms
it has never seen it admits what it judges real from the candidate features
alone. It needs no reward: the drives it learns from are the first drive of
every training episode (``rounds`` 1: one ``reset`` each, no retraining) or
every drive, stepped with the target's action (``rounds`` > 1; by default the
env id's, 5 at ``LCD-v1``: a retraining per drive after the first), and no
learning loop through the env, which is why it is the cheapest learned agent.

``lcd train --agent imitation --preset quick --workspace random --train-seeds 1,2 --out DIR``
(or ``python -m agents.imitation ...``) visits every (training seed, workspace kind, group) once (``--timesteps``
bounds the drives collected) and saves ``DIR/model.pt`` and ``DIR/model.json``
as the REINFORCE agent does; ``lcd run`` and the comparison load it the same way.
"""

from __future__ import annotations

import dataclasses
import itertools
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from agents.common import flags
from agents.common.args import CommonArgs, TrainResult, make_logger
from agents.common.drives import (
    Collected,
    EpisodeParts,
    collection_spec,
    drives_file,
    file_sha256,
    load_drives,
    save_drives,
)
from agents.common.envs import GEN1, add_gen1, make_env, room_key
from agents.common.networks import CandidateScorer
from agents.common.scorer import ScorerAgent
from agents.common.sidecar import code_commit, start_clock, write_sidecar
from lcd.candidates import FEATURES

TARGETS = ("oracle", "oracle-touch")
FEATURE_NAMES = tuple(f.name for f in FEATURES)


def target_labels(env: Any, target: str) -> np.ndarray:
    """(K,) bool: the slots ``target`` admits, from the env's evaluation-only ground truth."""
    if target == "oracle-touch":
        return np.asarray(env.unwrapped.candidate_overlap()) > 0.0
    return np.asarray(env.unwrapped.candidate_truth(), bool)


@dataclass(frozen=True)
class Args(CommonArgs):
    """Behaviour cloning's hyperparameters."""

    agent: str = "imitation"
    out: str = "runs/agents/imitation"
    timesteps: int = 1000
    """at most this many drives are collected (each training episode's drives, in a fixed order)"""
    epochs: int = 300
    """at most this many full-batch Adam steps; the number is chosen by leaving one training seed out at a time"""
    learning_rate: float = 3e-3
    """Adam step size"""
    weight_decay: float = 1e-4
    """Adam (L2) weight decay"""
    hidden: int = 64
    """width of the scorer"""
    target: str = "oracle"
    """the control imitated: oracle (candidates mostly on real change) or oracle-touch (any real pixel)"""
    leave_one_kind_out: bool = False
    """collect the drives of every kind of --workspace once, then fit one fold per kind on the other kinds:
    OUT/<kind>/ (a set of folds; each fold's sidecar names the kinds it trained on)"""
    marginal_feature: str = ""
    """'' (REINFORCE's scorer), or a candidate feature: fit DVRL's value estimator, that feature's marginal an
    input as in `lcd train --agent dvrl --marginal-feature`, so that the model can start a dvrl run (--init-from)"""
    drives: str = ""
    """fit from the drives a collection saved (OUT/drives.npz of an earlier run, same env id, target, rounds, slots
    and lifelong overrides) instead of collecting: the drives of this run's seeds x kinds; '' collects and saves them"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.target not in TARGETS:
            raise ValueError(f"unknown imitation target {self.target!r}; valid: {', '.join(TARGETS)}")
        if self.marginal_feature and self.marginal_feature not in FEATURE_NAMES:
            raise ValueError(
                f"unknown marginal_feature {self.marginal_feature!r}; valid: '', {', '.join(FEATURE_NAMES)}"
            )
        if self.epochs < 1:
            raise ValueError(f"epochs must be >= 1, got {self.epochs}")
        if self.leave_one_kind_out and len(self.train_workspaces()) < 2:
            raise ValueError(
                f"leave_one_kind_out needs a --workspace of two or more kinds ('random' or a pool), got {self.workspace!r}"
            )


def episodes(args: Args) -> list[tuple[int, dict[str, Any]]]:
    """(seed, reset options) of every training episode: each training seed x workspace kind x group."""

    kinds = args.train_workspaces()
    return [(s, {"workspace": k, "test_group": g})
            for s, k, g in itertools.product(args.train_seeds, kinds, (1, 2))]  # fmt: skip


def collect(args: Args, parts: EpisodeParts | None = None, log: dict[str, Any] | None = None) -> Collected:
    """Observations of the training drives, the oracle's admission of each (valid slots), their seeds and
    workspace kinds, and the generation-1 digest of every room reset (by ``"<seed>/<kind>"``: the sidecar's
    ``gen1_sha256``). With ``parts``, an episode saved there is read back instead of run, and every episode
    run to its end is saved there; ``log`` gets ``commits`` (the code commit of every episode, read back or run) and
    ``drives_per_episode``."""
    env_id, env_kwargs = args.env_spec()
    env = make_env(env_id, {k: v for k, v in env_kwargs.items() if k != "seed_pool"})
    commit = code_commit()
    observations: list[dict[str, np.ndarray]] = []
    labels: list[np.ndarray] = []
    seeds: list[int] = []
    kinds: list[str] = []
    gen1: dict[str, str] = {}
    plan = episodes(args)
    drives = args.rounds or int(env.unwrapped.rounds)  # type: ignore[attr-defined]  # the env id's, by default
    commits: list[str] = []
    if log is not None:
        log.update(commits=commits, drives_per_episode=drives)
    bar = tqdm(total=min(args.timesteps, len(plan) * drives), desc="imitation: drives",
               disable=not args.progress_bar)  # fmt: skip
    try:
        for seed, options in plan:
            room = len(observations)
            if room >= args.timesteps:
                break
            key = (seed, options["workspace"], options["test_group"])
            saved = parts.load(key) if parts is not None and room + drives <= args.timesteps else None
            if parts is not None and saved is not None and len(saved[0]) != drives:
                raise ValueError(f"{parts.path(*key)}: {len(saved[0])} drives, this run collects {drives} an "
                                 f"episode; remove {parts.folder} to collect afresh")  # fmt: skip
            if saved is not None:
                observations += saved[0]
                labels += saved[1]
                add_gen1(gen1, f"{seed}/{options['workspace']}", saved[2])
                commits.append(saved[3])
            else:
                obs, info = env.reset(seed=seed, options=options)
                add_gen1(gen1, room_key(env), info[GEN1])
                for i in range(min(drives, args.timesteps - room)):
                    truth = target_labels(env, args.target) & (obs["valid"] > 0.5)
                    observations.append(obs)
                    labels.append(truth)
                    if i + 1 < drives:  # on to the next drive, admitting as the target does (filter on)
                        obs, *_ = env.step(np.concatenate([truth, [True]]).astype(np.int8))
                if parts is not None and len(observations) - room == drives:
                    parts.save(key, observations[room:], labels[room:], info[GEN1], commit)
                commits.append(commit)
            seeds += [seed] * (len(observations) - room)
            kinds += [options["workspace"]] * (len(observations) - room)
            bar.update(len(observations) - room)
    finally:
        bar.close()
        env.close()
    return observations, labels, np.array(seeds), np.array(kinds), dict(sorted(gen1.items()))


Drives = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]  # candidates, valid, state, labels


def new_scorer(args: Args, n_features: int, n_state: int) -> CandidateScorer:
    """The network fitted: REINFORCE's scorer, or DVRL's value estimator with ``args.marginal_feature``."""
    column = FEATURE_NAMES.index(args.marginal_feature) if args.marginal_feature else None
    return CandidateScorer(n_features, n_state, args.hidden, marginal=column)


def as_tensors(observations: list[dict[str, np.ndarray]], labels: list[np.ndarray]) -> Drives:
    """(N, K, F) candidates, bool (N, K) valid, (N, S) state, (N, K) float labels."""
    cand = torch.as_tensor(np.stack([o["candidates"] for o in observations]), dtype=torch.float32)
    valid = torch.as_tensor(np.stack([o["valid"] for o in observations]) > 0.5)
    state = torch.as_tensor(np.stack([o["state"] for o in observations]), dtype=torch.float32)
    return cand, valid, state, torch.as_tensor(np.stack(labels), dtype=torch.float32)


def _loss(scorer: CandidateScorer, drives: Drives, pos_weight: torch.Tensor) -> torch.Tensor:
    cand, valid, state, target = drives
    admit, filt = scorer(cand, valid, state)
    bce = torch.nn.functional.binary_cross_entropy_with_logits(
        admit[valid], target[valid], pos_weight=pos_weight
    )
    return bce + torch.nn.functional.binary_cross_entropy_with_logits(filt, torch.ones_like(filt))


def fit(scorer: CandidateScorer, drives: Drives, args: Args, epochs: int, logger: Any = None,
        held_out: Drives | None = None) -> tuple[list[float], list[float]]:  # fmt: skip
    """Class-weighted BCE on the valid slots (the filter bit learns the oracle's 1): per-epoch training losses,
    and the loss on ``held_out`` after each epoch (empty without it)."""
    cand, valid, state, target = drives
    scorer.update_norms(cand, valid, state)
    n_pos = float(target[valid].sum())
    n_neg = float(valid.sum()) - n_pos
    if n_pos == 0 or n_neg == 0:
        raise ValueError(
            f"imitation needs real and false candidates in its drives; got {n_pos:.0f} real, {n_neg:.0f} false"
        )
    pos_weight = torch.tensor(n_neg / n_pos)  # real and false candidates weigh alike
    optimizer = torch.optim.Adam(scorer.parameters(), lr=args.learning_rate, weight_decay=args.weight_decay)
    losses, held = [], []
    for epoch in range(epochs):
        loss = _loss(scorer, drives, pos_weight)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
        if held_out is not None:
            with torch.no_grad():
                held.append(float(_loss(scorer, held_out, pos_weight)))
        if logger is not None:
            logger.record("train/loss", losses[-1])
            logger.record("time/epochs", epoch + 1)
            logger.dump(epoch + 1)
    return losses, held


def select_epochs(drives: Drives, groups: np.ndarray, args: Args) -> tuple[int, list[float]]:
    """Epochs with the lowest mean held-out loss, leaving out one training seed at a time.

    Drives of one room are alike, so the held-out part is a whole training seed;
    with a single training seed there is nothing to hold out and ``args.epochs``
    is returned. Also returns the mean held-out loss per epoch.
    """
    seeds = sorted(set(groups.tolist()))
    if len(seeds) < 2:
        return args.epochs, []
    curves = []
    for i, s in enumerate(seeds):
        inside = torch.as_tensor(groups != s)
        part = tuple(t[inside] for t in drives)
        rest = tuple(t[~inside] for t in drives)
        torch.manual_seed(args.seed + 1 + i)
        scorer = new_scorer(args, drives[0].shape[2], drives[2].shape[1])
        curves.append(fit(scorer, part, args, args.epochs, held_out=rest)[1])  # type: ignore[arg-type]
    mean = np.mean(curves, axis=0)
    return int(np.argmin(mean)) + 1, [float(x) for x in mean]


def train(args: Args) -> TrainResult:
    """Collect the training drives, fit the scorer; save ``model.pt`` and its sidecar under ``args.out``
    (with ``leave_one_kind_out``: one fold per kind under ``args.out/<kind>/``; the last fold's result)."""
    start_clock()
    if args.agent != "imitation":
        raise ValueError(f"agent {args.agent!r} is not the imitation agent")
    if args.env != "lcd":
        raise ValueError("the imitation agent trains on an LCD env (it reads candidate_truth() of its rooms)")
    args.check_extras()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    torch.manual_seed(args.seed)
    observations, labels, groups, kinds, gen1 = training_drives(args)
    if not observations:
        raise ValueError("imitation: no training drives collected (timesteps or train_seeds empty?)")
    if not args.leave_one_kind_out:
        return _fit_and_save(args, observations, labels, groups, gen1)
    per_room = Counter(zip(groups.tolist(), kinds.tolist(), strict=True))
    rooms = {(s, k) for s in args.train_seeds for k in args.train_workspaces()}
    if set(per_room) != rooms or len(set(per_room.values())) > 1:
        raise ValueError(f"leave_one_kind_out: timesteps {args.timesteps} cut the collection short; raise it")
    return fit_folds(args, observations, labels, groups, kinds, gen1)[-1]


def training_drives(args: Args) -> Collected:
    """The drives ``args`` fits: loaded from ``args.drives``, or collected and saved as ``args.out/drives.npz``."""
    env_id, env_kwargs = args.env_spec()
    spec = collection_spec(env_id, env_kwargs, args.target)
    if args.drives:
        return load_drives(args.drives, spec, args.train_seeds, args.train_workspaces())
    log: dict[str, Any] = {}
    collected = collect(args, EpisodeParts(Path(args.out) / "drives.parts", spec), log)
    if collected[0]:
        save_drives(Path(args.out), collected, spec, log["commits"], 2 * log["drives_per_episode"])
    return collected


def fit_folds(args: Args, observations: list[dict[str, np.ndarray]], labels: list[np.ndarray], groups: np.ndarray,
              kinds: np.ndarray, gen1: dict[str, str] | None = None) -> list[TrainResult]:  # fmt: skip
    """One fold per kind of ``args``' workspace pool, fitted on the drives of the other kinds and saved under
    ``args.out/<kind>/`` with the sidecar of the run that trains it alone (``--workspace`` the other kinds; its
    ``gen1_sha256`` the rooms of ``gen1`` of those kinds)."""
    pool = args.train_workspaces()
    results = []
    for held in pool:
        keep = [i for i, k in enumerate(kinds) if k != held]
        fold = dataclasses.replace(args, workspace=",".join(k for k in pool if k != held),
                                   out=str(Path(args.out) / held), leave_one_kind_out=False)  # fmt: skip
        Path(fold.out).mkdir(parents=True, exist_ok=True)
        rooms = None if gen1 is None else {r: d for r, d in gen1.items() if r.split("/", 1)[1] != held}
        results.append(_fit_and_save(fold, [observations[i] for i in keep], [labels[i] for i in keep],
                                     groups[keep], rooms))  # fmt: skip
    return results


def _fit_and_save(args: Args, observations: list[dict[str, np.ndarray]], labels: list[np.ndarray],
                  groups: np.ndarray, gen1: dict[str, str] | None = None) -> TrainResult:  # fmt: skip
    """Fit the scorer to ``observations``' labels (epochs chosen by leaving a seed out); save it and its sidecar."""
    out = Path(args.out)
    k, f = observations[0]["candidates"].shape
    drives = as_tensors(observations, labels)
    epochs, held_curve = select_epochs(drives, groups, args)
    torch.manual_seed(args.seed)
    scorer = new_scorer(args, f, observations[0]["state"].shape[0])
    logger = make_logger(args)
    try:
        losses, _ = fit(scorer, drives, args, epochs, logger)
    finally:
        logger.close()
    scorer.eval()
    agent = ScorerAgent(scorer, args.seed)
    agent.save(out / "model.pt")
    n_valid = sum(int((o["valid"] > 0.5).sum()) for o in observations)
    real = sum(int(lab.sum()) for lab in labels) / max(n_valid, 1)
    source = drives_file(args.drives) if args.drives else None
    drives_from = {"path": str(source), "sha256": file_sha256(source)} if source is not None else None
    sidecar = write_sidecar(out, args.record("model.pt", int(k), gen1_sha256=gen1, drives_from=drives_from,
                                             scorer=scorer.config,
                                             drives=len(observations), candidates=n_valid, real_share=real,
                                             final_loss=losses[-1], epochs_selected=epochs,
                                             held_out_loss=held_curve))  # fmt: skip
    return TrainResult(out / "model.pt", sidecar, [])


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.imitation``: :class:`Args`' flags, then :func:`train`; the exit status."""
    return flags.main(
        Args, train, ("imitation",), argv, prog="python -m agents.imitation", description=__doc__
    )


if __name__ == "__main__":
    sys.exit(main())
