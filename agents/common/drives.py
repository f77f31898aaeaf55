"""Collected training drives on disk: imitation's observations and labels, kept so that a fit needs no env.

Collecting drives is the costly part of behaviour cloning at ``LCD-v1`` (each
drive after the first is a retraining); fitting is seconds. ``save_drives``
writes ``drives.npz`` (the arrays) and ``drives.json`` (what they were
collected from: env id, target, drives per episode, candidate slots, the
lifelong overrides, every room's generation-1 digest, the commit);
``load_drives`` reads them back for a run whose collection spec matches, keeping
the drives of the rooms that run trains on, so a pooled model, a
leave-one-kind-out set or a one-seed model all fit from one collection.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lcd.atomic import write_bytes_atomic, write_text_atomic

DRIVES_FORMAT = "lcd.drives/1"
KEYS = ("candidates", "valid", "state")  # the observation's arrays a fit reads

Collected = tuple[list[dict[str, np.ndarray]], list[np.ndarray], np.ndarray, np.ndarray, dict[str, str]]
"""observations, labels (valid slots), training seed and workspace kind per drive, gen1 digest per room"""


def _stacked(observations: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The observations' arrays a fit reads, stacked over drives."""
    return {k: np.stack([o[k] for o in observations]) for k in KEYS}


def _save_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``arrays`` as a compressed npz at ``path``, written atomically (whole or not at all)."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]
    write_bytes_atomic(path, buffer.getvalue())


def drives_file(path: str | Path) -> Path:
    """The drives.npz that ``path`` names: the file itself, or the one in a folder."""
    return Path(path) / "drives.npz" if Path(path).is_dir() else Path(path)


def collection_spec(env_id: str, env_kwargs: dict[str, Any], target: str) -> dict[str, Any]:
    """What decides the drives of a room: the env id, the target imitated, drives and slots, the lifelong overrides."""
    return {
        "env_id": env_id,
        "target": target,
        "rounds": env_kwargs.get("rounds"),
        "max_candidates": env_kwargs.get("max_candidates"),
        "lifelong": env_kwargs.get("lifelong", {}),
    }


def save_drives(
    out: Path, collected: Collected, spec: dict[str, Any], commits: Sequence[str], per_room: int
) -> Path:
    """``out/drives.npz`` and ``out/drives.json`` (``commits``: the code's commits the episodes were collected
    at, more than one when a collection resumed under other code; ``per_room``: the drives of a room's complete
    collection, its two test groups' episodes); returns the npz's path."""
    observations, labels, seeds, kinds, gen1 = collected
    out.mkdir(parents=True, exist_ok=True)
    path = out / "drives.npz"
    _save_npz(path, {**_stacked(observations), "labels": np.stack(labels), "seeds": np.asarray(seeds),
                     "kinds": np.asarray(kinds).astype(str)})  # fmt: skip
    meta = {"format": DRIVES_FORMAT, "spec": spec, "drives": len(observations), "gen1_sha256": gen1,
            "commits": sorted(set(commits)), "per_room": per_room, "sha256": file_sha256(path)}  # fmt: skip
    write_text_atomic(out / "drives.json", json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return path


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_drives(
    path: str | Path, spec: dict[str, Any], seeds: Sequence[int], kinds: Sequence[str]
) -> Collected:
    """The drives of ``path`` (a folder holding drives.npz, or the file) of the rooms ``seeds`` x ``kinds``.

    ``ValueError`` naming what is wrong when the file is not a drives file, was
    changed since it was written, was collected under another spec, or lacks a
    room the run trains on.
    """
    npz = drives_file(path)
    side = npz.with_suffix(".json")
    if not npz.is_file() or not side.is_file():
        raise ValueError(f"{path}: no drives.npz with its drives.json (written by imitation's collection)")
    try:
        meta = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{side}: unreadable ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != DRIVES_FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ValueError(f"{side}: not a drives record (format {got!r}, want {DRIVES_FORMAT!r})")
    if meta.get("sha256") != file_sha256(npz):
        raise ValueError(
            f"{npz}: its bytes do not match the sha256 in {side.name} (changed since it was written)"
        )
    if meta.get("spec") != spec:
        diff = sorted(k for k in set(spec) | set(meta.get("spec", {})) if spec.get(k) != meta["spec"].get(k))
        raise ValueError(f"{npz}: collected under another spec (differs in {', '.join(diff)}); "
                         f"recorded {meta['spec']}, this run {spec}")  # fmt: skip
    with np.load(npz, allow_pickle=False) as data:
        arrays = {k: data[k] for k in (*KEYS, "labels", "seeds", "kinds")}
    rooms_of = list(zip(arrays["seeds"].tolist(), arrays["kinds"].tolist(), strict=True))  # each drive's room
    per_room = Counter(rooms_of)
    missing = [f"{s}/{k}" for s in seeds for k in kinds if (s, k) not in per_room]
    if missing:
        raise ValueError(f"{npz}: no drives of room(s) {', '.join(missing)} (it holds {len(per_room)} rooms)")
    whole = int(meta.get("per_room") or max(per_room.values()))
    short = [f"{s}/{k} ({per_room[(s, k)]})" for s in seeds for k in kinds if per_room[(s, k)] < whole]
    if short:
        raise ValueError(f"{npz}: room(s) {', '.join(short)} hold fewer drives than a whole room's "
                         f"{whole}: the collection was cut short (--timesteps)")  # fmt: skip
    # the run's plan order (seeds, then kinds, as it lists them; a room's drives as collected): the bits of a fit
    # depend on the order of its drives
    rank = {(s, k): i for i, (s, k) in enumerate((s, k) for s in seeds for k in kinds)}
    keep = sorted((i for i, r in enumerate(rooms_of) if r in rank), key=lambda i: (rank[rooms_of[i]], i))
    observations = [{k: arrays[k][i] for k in KEYS} for i in keep]
    labels = [arrays["labels"][i] for i in keep]
    gen1 = {r: d for r, d in meta.get("gen1_sha256", {}).items()
            if (int(r.split("/", 1)[0]), r.split("/", 1)[1]) in rank}  # fmt: skip
    return observations, labels, arrays["seeds"][keep], arrays["kinds"][keep].astype(str), gen1


class EpisodeParts:
    """One file per collected episode under ``folder`` (``OUT/drives.parts``): an interrupted collection resumes.

    ``spec.json`` holds the collection spec the parts were collected under; a
    folder of another spec is refused by name (remove it to collect afresh).
    """

    def __init__(self, folder: Path, spec: dict[str, Any]) -> None:
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        side = folder / "spec.json"
        if side.is_file():
            try:
                recorded = json.loads(side.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ValueError(f"{side}: unreadable ({exc}); remove {folder} to collect afresh") from None
            if recorded != spec:
                raise ValueError(f"{folder}: episodes collected under another spec ({recorded}, this run {spec}); "
                                 f"remove it to collect afresh")  # fmt: skip
        else:
            write_text_atomic(side, json.dumps(spec, indent=1, sort_keys=True) + "\n")

    def path(self, seed: int, kind: str, group: int) -> Path:
        """The part of the episode (seed, kind, group)."""
        return self.folder / f"seed{seed}-{kind}-group{group}.npz"

    def save(self, key: tuple[int, str, int], observations: list[dict[str, np.ndarray]], labels: list[np.ndarray],
             gen1: str, commit: str) -> None:  # fmt: skip
        """Write one complete episode's drives (atomically: a part exists whole or not at all)."""
        _save_npz(self.path(*key), {**_stacked(observations), "labels": np.stack(labels), "gen1": np.array(gen1),
                                    "commit": np.array(commit)})  # fmt: skip

    def load(
        self, key: tuple[int, str, int]
    ) -> tuple[list[dict[str, np.ndarray]], list[np.ndarray], str, str] | None:
        """(observations, labels, generation-1 digest, commit) of a saved episode, None if it was not saved."""
        path = self.path(*key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in (*KEYS, "labels", "gen1", "commit")}
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(
                f"{path}: unreadable episode part ({exc}); remove it to collect it again"
            ) from None
        obs = [{k: arrays[k][i] for k in KEYS} for i in range(len(arrays["labels"]))]
        return obs, list(arrays["labels"]), str(arrays["gen1"]), str(arrays["commit"])
