"""``--init-from MODEL``: a scorer trainer (:mod:`agents.reinforce`, :mod:`agents.dvrl`) starts from saved weights.

MODEL is a saved scorer (its folder, ``model.pt`` or ``model.json``, as
:func:`~agents.common.sidecar.read_sidecar` reads them: ``reinforce``,
``dvrl`` or ``imitation``), or a set of leave-one-kind-out folds, of which the
one fold trained on exactly the run's workspace kinds is taken
(:func:`resolve`). Its network must be the one the run builds: a
:class:`~agents.common.networks.CandidateScorer` of the same config (input
features, state size, hidden width, DVRL's marginal input), else
:func:`load_into` refuses it naming both (and a model file ``torch.load``
cannot read, naming it and what is wrong). Its ``state_dict`` (the weights and
the input statistics of its ``RunningNorm`` layers) then replaces the seeded
initialisation and nothing else: the network is still built after
``torch.manual_seed(seed)``, and the sampling generator and the episode draws
are seeded as without the option.

The held-out rule carries over (:func:`merge`): the new sidecar's
``train_seeds`` and ``train_workspaces`` are the union of the run's and the
source's, so :func:`~agents.common.sidecar.check_held_out` and
:func:`~agents.common.sidecar.model_for_seed` refuse every seed and kind either
model trained on, and ``gen1_sha256`` names the rooms of both (a room the two
saw with different detectors raises); ``init_from`` names the source (its
model file, the set it was picked from, agent, commit, the sha256 of the
model file, its seeds, kinds and ``gen1_sha256``, null when its sidecar has
none).
"""

from __future__ import annotations

import hashlib
import pickle
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from agents.common.envs import GEN1, merge_gen1
from agents.common.networks import CandidateScorer
from agents.common.sidecar import LEARNED, fold_models, read_sidecar


@dataclass(frozen=True)
class Source:
    """The saved scorer a run starts from: its model file, its sidecar, the set of folds it was picked from."""

    model: Path
    meta: dict[str, Any]
    from_set: Path | None = None

    def record(self) -> dict[str, Any]:
        """The new sidecar's ``init_from``."""
        return {
            "path": str(self.model),
            "set": None if self.from_set is None else str(self.from_set),
            "agent": self.meta["agent"],
            "commit": self.meta.get("commit"),  # absent from sidecars written before the field existed
            "sha256": hashlib.sha256(self.model.read_bytes()).hexdigest(),
            "train_seeds": self.meta.get("train_seeds"),
            "train_workspaces": self.meta.get("train_workspaces"),
            GEN1: self.meta.get(GEN1),  # null: a toy model, or a sidecar written before the field existed
        }


def resolve(path: str | Path, pool: Sequence[str]) -> tuple[Path, Path | None]:
    """(the saved model ``path`` names, the set of folds it was picked from or None).

    A set of folds is accepted when exactly one fold's ``train_workspaces`` are
    the kinds of ``pool`` (the run's ``--workspace``); else ``ValueError`` naming
    every fold and its kinds.
    """
    folds = fold_models(path)
    if folds is None:
        return Path(path), None
    kinds = {f.name: read_sidecar(f)[0].get("train_workspaces") for f in folds}
    match = [f for f in folds if sorted(kinds[f.name] or []) == sorted(pool)]
    if len(match) != 1:
        what = "no fold" if not match else f"{len(match)} folds ({', '.join(f.name for f in match)})"
        raise ValueError(
            f"--init-from {path}: a set of folds, and {what} trained on exactly the kinds of --workspace "
            f"({', '.join(pool)}); its folds' train_workspaces: {kinds}; give --workspace as one fold's kinds, "
            "or name that fold's folder"
        )
    return match[0], Path(path)


def source(path: str | Path, pool: Sequence[str]) -> Source:
    """The saved scorer ``--init-from path`` names (:func:`resolve`); ``ValueError`` for a model that is no scorer."""
    folder, from_set = resolve(path, pool)
    meta, model = read_sidecar(folder)
    algo, policy = LEARNED[meta["agent"]]
    if policy != "scorer":
        raise ValueError(
            f"--init-from {model}: agent {meta['agent']} is a {algo} model with the {policy} policy, not a "
            "CandidateScorer; a scorer trainer starts only from a saved reinforce, dvrl or imitation model"
        )
    for key, kind in (("train_seeds", int), ("train_workspaces", str)):
        value = meta.get(key)
        if value is not None and not (isinstance(value, list) and all(type(v) is kind for v in value)):
            raise ValueError(
                f"--init-from {model}: its sidecar's {key} is {value!r}, not a list of {kind.__name__}"
            )
    gen1 = meta.get(GEN1)
    if gen1 is not None and not (isinstance(gen1, dict) and all(type(v) is str for v in gen1.values())):
        raise ValueError(
            f"--init-from {model}: its sidecar's {GEN1} is {gen1!r}, not an object of room -> digest strings"
        )
    return Source(model, meta, from_set)


def check_seeds(src: Source, eval_seeds: Sequence[int], protocol: str) -> None:
    """``ValueError`` when the source trained on the run's evaluation seeds (or, at v1 and v2, the benchmark's)."""
    seen = set(src.meta.get("train_seeds") or [])
    if seen & set(eval_seeds):
        raise ValueError(
            f"--init-from {src.model}: it trained on episode seeds {sorted(seen & set(eval_seeds))}, which this "
            f"run's --eval-seeds ({', '.join(map(str, eval_seeds))}) hold out; pick other evaluation seeds"
        )
    if protocol != "v0":
        from lcd_env.benchmark import EVALUATION_SEEDS

        if seen & set(EVALUATION_SEEDS):
            raise ValueError(
                f"--init-from {src.model}: it trained on the benchmark's evaluation seeds "
                f"{sorted(seen & set(EVALUATION_SEEDS))} (lcd_env/benchmark.py); nothing is trained on them"
            )


def load_into(scorer: CandidateScorer, src: Source) -> None:
    """Replace ``scorer``'s weights and input statistics by the source's; ``ValueError`` unless its config matches."""
    theirs, ours = src.meta.get("scorer"), scorer.config
    if theirs != ours:
        have = theirs if isinstance(theirs, dict) else {}
        diff = [f"{k} {have.get(k, 'absent')} vs {ours.get(k, 'absent')}"
                for k in sorted(set(have) | set(ours)) if have.get(k) != ours.get(k)]  # fmt: skip
        hint = (" (marginal: DVRL's value estimator has the marginal input; imitation fits that shape with "
                "--marginal-feature)") if any(d.startswith("marginal") for d in diff) else ""  # fmt: skip
        raise ValueError(
            f"--init-from {src.model}: its network does not match this run's: CandidateScorer {theirs} (source) "
            f"vs CandidateScorer {ours} (this run); differing: {', '.join(diff) or 'the sidecar has no scorer'}"
            f"{hint}"
        )
    try:
        state = torch.load(src.model, weights_only=True, map_location="cpu")
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError) as exc:
        raise ValueError(
            f"--init-from {src.model}: not a saved state_dict ({unloadable(exc)}); a scorer is saved by `lcd train`"
        ) from None
    try:
        scorer.load_state_dict(state)
    except (RuntimeError, TypeError) as exc:  # TypeError: a file of tensors that is no dict
        raise ValueError(
            f"--init-from {src.model}: its weights do not fit its sidecar's network ({exc})"
        ) from None


def unloadable(exc: BaseException) -> str:
    """Why ``torch.load`` refused a file, in a few words (torch's own messages run to paragraphs)."""
    if isinstance(exc, EOFError):
        return "the file ends early"
    if isinstance(exc, OSError):  # a truncated archive: a bare EINVAL
        return f"{exc.strerror or exc}: a truncated file?"
    text = " ".join(str(exc).split())
    if isinstance(exc, pickle.UnpicklingError):  # weights_only's: its reason, not its advice
        reason = text.partition("WeightsUnpickler error: ")[2].partition(" Check the documentation")[0]
        return f"not a file of tensors: {reason or 'unpickling failed'}"
    # its first sentence: "PytorchStreamReader failed reading zip archive: not a ZIP archive"
    return text.partition(". ")[0]


def union(own: list[Any] | None, theirs: list[Any] | None) -> list[Any] | None:
    """``own`` then the values of ``theirs`` it lacks; None when both are None (a toy run from a toy model)."""
    if own is None and theirs is None:
        return None
    return list(dict.fromkeys([*(own or []), *(theirs or [])]))


def merge(record: dict[str, Any], src: Source) -> dict[str, Any]:
    """The new sidecar's fields: ``train_seeds`` and ``train_workspaces`` the union of both models', ``gen1_sha256``
    the digests of both models' rooms (:func:`~agents.common.envs.merge_gen1`; ``ValueError`` naming a room the
    two saw with different detectors; null when neither has any), ``init_from``."""
    own, theirs = record.get(GEN1), src.meta.get(GEN1)
    try:
        gen1 = None if own is None and theirs is None else merge_gen1([own or {}, theirs or {}])
    except ValueError as exc:
        raise ValueError(
            f"--init-from {src.model}: this run's {GEN1} (first) and the source's disagree: {exc}"
        ) from None
    return {
        **record,
        "train_seeds": union(record["train_seeds"], src.meta.get("train_seeds")),
        "train_workspaces": union(record["train_workspaces"], src.meta.get("train_workspaces")),
        GEN1: gen1,
        "init_from": src.record(),
    }
