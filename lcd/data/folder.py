"""The folder dataset format: PNG images and masks, one JSON manifest.

Layout (``ROOT`` is the dataset folder; every path in the manifest is relative to it)::

    ROOT/manifest.json
    ROOT/<round>/rgb/000000.png        8-bit RGB
    ROOT/<round>/mask/000000.png       8-bit, 0 = no change, 255 (or 1) = change   (optional)
    ROOT/<round>/instances/000000.png  16-bit, 0 = none, k = object k             (optional)
    ROOT/<round>/depth/000000.png      16-bit, millimetres, 0 = no measurement    (optional)

The manifest (``format: "lcd-dataset"``, ``version: 1``) holds the workspace
name, free-form ``meta``, every round (its groups, placed objects, meta,
default intrinsics and frames: file paths, 4x4 camera-to-world pose,
reference index) and the named datasets (``{"LR-1": {"reference": ...,
"retrain": ..., "validation": ..., "test": ..., "extra": [...]}}``).
Real recordings use the same layout: masks, instances and depth may be
left out (``null``); reading them yields ``None`` in the frame.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from lcd.data.manifest import get, int_list, intrinsics, load_json, placed_object, safe_path
from lcd.data.png import DatasetError, png_size, read_png, write_png
from lcd.data.types import ROLES, CameraIntrinsics, Dataset, Frame, Round

FORMAT = "lcd-dataset"
VERSION = 1
MANIFEST = "manifest.json"
_FILES = ("rgb", "mask", "instances", "depth")


# -- writing -----------------------------------------------------------------------
def write_folder(
    root: str | os.PathLike[str],
    rounds: list[Round],
    datasets: dict[str, dict[str, Any]],
    workspace: str,
    meta: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> Path:
    """Write ``rounds`` and the ``datasets`` that name them under ``root``; the manifest goes last.

    ``datasets`` maps a name to ``{"reference": round, "retrain": round,
    "validation": round, "test": round, "extra": [rounds]}`` (round names).
    """
    root = Path(root)
    if (root / MANIFEST).exists() and not overwrite:
        raise FileExistsError(f"{root} already holds a dataset (pass overwrite=True to replace it)")
    names = [r.name for r in rounds]
    if len(set(names)) != len(names):
        raise ValueError(f"round names must be unique, got {names}")
    for dname, split in datasets.items():
        for role, rname in _split_rounds(split):
            if rname not in names:
                raise ValueError(f"dataset {dname!r}: {role} round {rname!r} is not among the rounds {names}")
    manifest = {
        "format": FORMAT,
        "version": VERSION,
        "workspace": workspace,
        "meta": meta or {},
        "rounds": {r.name: _write_round(root, r) for r in rounds},
        "datasets": datasets,
    }
    tmp = root / (MANIFEST + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(manifest, fh, indent=1)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, root / MANIFEST)
    return root


def write_dataset(
    root: str | os.PathLike[str],
    dataset: Dataset,
    meta: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> Path:
    """Write one ``Dataset`` (its rounds and its split) under ``root``."""
    rounds = list(dataset.rounds().values())
    split = {
        "reference": dataset.reference.name,
        "retrain": dataset.retrain.name,
        "validation": dataset.validation.name,
        "test": dataset.test.name,
        "extra": [r.name for r in dataset.extra],
    }
    return write_folder(root, rounds, {dataset.name: split}, dataset.workspace, meta, overwrite)


def _write_round(root: Path, rnd: Round) -> dict[str, Any]:
    if not rnd.frames:
        raise ValueError(f"round {rnd.name!r} has no frames")
    k0 = rnd.frames[0].intrinsics
    frames = []
    for f in rnd.frames:
        stem = f"{f.index:06d}.png"
        entry: dict[str, Any] = {
            "index": f.index,
            "pose": f.pose.tolist(),
            "reference_index": f.reference_index,
        }
        arrays = {
            "rgb": f.rgb,
            "mask": None if f.change_mask is None else f.change_mask.astype(np.uint8) * 255,
            "instances": None if f.instance_ids is None else _to_uint16(f.instance_ids, "instance ids"),
            "depth": None if f.depth is None else _to_uint16(np.rint(f.depth * 1000.0), "depth (mm)"),
        }
        for key, arr in arrays.items():
            if arr is None:
                entry[key] = None
                continue
            rel = f"{rnd.name}/{key}/{stem}"
            write_png(root / rel, arr)
            entry[key] = rel
        if f.intrinsics != k0:
            entry["intrinsics"] = f.intrinsics.to_dict()
        frames.append(entry)
    return {
        "groups": list(rnd.groups),
        "objects": [o.to_dict() for o in rnd.objects],
        "meta": rnd.meta,
        "intrinsics": k0.to_dict(),
        "frames": frames,
    }


def _to_uint16(arr: np.ndarray, what: str) -> np.ndarray:
    if arr.size and (arr.min() < 0 or arr.max() > 65535):
        raise ValueError(f"{what} out of the 16-bit PNG range 0..65535: [{arr.min()}, {arr.max()}]")
    return arr.astype(np.uint16)


def _split_rounds(split: dict[str, Any]) -> list[tuple[str, str]]:
    out = [(role, split[role]) for role in ROLES if role in split]
    out += [("extra", r) for r in split.get("extra", [])]
    return out


# -- reading -----------------------------------------------------------------------
class FolderDataset:
    """A dataset folder read and checked: its rounds and the named datasets over them."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        self.manifest = _load_manifest(self.root)
        self.workspace: str = get(self.manifest, "workspace", str, "manifest")
        self.meta: dict[str, Any] = get(self.manifest, "meta", dict, "manifest", default={})
        self._rounds: dict[str, dict[str, Any]] = get(self.manifest, "rounds", dict, "manifest")
        self._datasets: dict[str, dict[str, Any]] = get(
            self.manifest, "datasets", dict, "manifest", default={}
        )
        self._check_datasets()

    @property
    def round_names(self) -> list[str]:
        return list(self._rounds)

    @property
    def dataset_names(self) -> list[str]:
        return list(self._datasets)

    def round(self, name: str) -> Round:
        """Read round ``name`` (every file decoded and checked)."""
        if name not in self._rounds:
            raise DatasetError(
                f"{self.root / MANIFEST}: no round {name!r}; rounds: {', '.join(self._rounds)}"
            )
        return _read_round(self.root, name, self._rounds[name])

    def dataset(self, name: str | None = None) -> Dataset:
        """The named dataset (the only one when ``name`` is None)."""
        if name is None:
            if len(self._datasets) != 1:
                raise DatasetError(f"{self.root}: holds datasets {self.dataset_names}; name one")
            name = self.dataset_names[0]
        if name not in self._datasets:
            raise DatasetError(
                f"{self.root}: no dataset {name!r}; datasets: {', '.join(self._datasets) or 'none'}"
            )
        split = self._datasets[name]
        rounds = {r: self.round(r) for _, r in _split_rounds(split)}
        ds = Dataset(
            name=name,
            workspace=self.workspace,
            reference=rounds[split["reference"]],
            retrain=rounds[split["retrain"]],
            validation=rounds[split["validation"]],
            test=rounds[split["test"]],
            extra=tuple(rounds[r] for r in split.get("extra", [])),
        )
        n_ref = len(ds.reference)
        for rnd in (ds.retrain, ds.validation, ds.test, *ds.extra):
            for f in rnd.frames:
                if f.reference_index is None or not 0 <= f.reference_index < n_ref:
                    raise DatasetError(
                        f"{self.root / MANIFEST}: round {rnd.name!r} frame {f.index}: reference_index "
                        f"{f.reference_index} is not a frame of the reference round {ds.reference.name!r} (0..{n_ref - 1})"
                    )
        return ds

    def _check_datasets(self) -> None:
        where = self.root / MANIFEST
        for dname, split in self._datasets.items():
            if not isinstance(split, dict):
                raise DatasetError(f"{where}: datasets.{dname} must be an object, got {type(split).__name__}")
            for role in ROLES:
                if role not in split:
                    raise DatasetError(f"{where}: datasets.{dname} lacks the {role!r} round")
            if not isinstance(split.get("extra", []), list):
                raise DatasetError(f"{where}: datasets.{dname}.extra must be a list of round names")
            for role, rname in _split_rounds(split):
                if not isinstance(rname, str):
                    raise DatasetError(
                        f"{where}: datasets.{dname}.{role} must be a round name (a string), got {rname!r}"
                    )
                if rname not in self._rounds:
                    raise DatasetError(
                        f"{where}: datasets.{dname}.{role} names round {rname!r}, which the manifest lacks"
                    )


def read_folder(root: str | os.PathLike[str]) -> FolderDataset:
    """Open and check the dataset folder ``root``."""
    return FolderDataset(root)


def read_dataset(root: str | os.PathLike[str], name: str | None = None) -> Dataset:
    """The dataset ``name`` of the folder ``root`` (the only one when None)."""
    return FolderDataset(root).dataset(name)


def _load_manifest(root: Path) -> dict[str, Any]:
    path = root / MANIFEST
    if not root.is_dir():
        raise DatasetError(f"{root}: not a directory")
    if not path.is_file():
        raise DatasetError(f"{root}: no {MANIFEST} (not a dataset folder)")
    safe_path(root, MANIFEST, str(root))  # not a symlink out of the folder
    manifest = load_json(path)
    if not isinstance(manifest, dict):
        raise DatasetError(f"{path}: the manifest must be a JSON object")
    if manifest.get("format") != FORMAT:
        raise DatasetError(f"{path}: format is {manifest.get('format')!r}, expected {FORMAT!r}")
    version = manifest.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise DatasetError(f"{path}: version must be a positive integer, got {version!r}")
    if version > VERSION:
        raise DatasetError(f"{path}: version {version} is newer than this lcd reads ({VERSION}); upgrade lcd")
    return manifest


def _read_round(root: Path, name: str, entry: Any) -> Round:
    where = f"{root / MANIFEST}: round {name!r}"
    if not isinstance(entry, dict):
        raise DatasetError(f"{where} must be an object")
    k0 = intrinsics(get(entry, "intrinsics", dict, where), where)
    frames_in = get(entry, "frames", list, where)
    if not frames_in:
        raise DatasetError(f"{where} has no frames")
    frames = [_read_frame(root, fe, k0, f"{where} frame {i}") for i, fe in enumerate(frames_in)]
    objects = [
        placed_object(o, f"{where} object {i}")
        for i, o in enumerate(get(entry, "objects", list, where, default=[]))
    ]
    groups = int_list(get(entry, "groups", list, where, default=[]), f"{where}: 'groups'")
    return Round(
        name=name,
        frames=tuple(frames),
        groups=groups,
        objects=tuple(objects),
        meta=get(entry, "meta", dict, where, default={}),
    )


def _read_frame(root: Path, fe: Any, k0: CameraIntrinsics, where: str) -> Frame:
    if not isinstance(fe, dict):
        raise DatasetError(f"{where} must be an object")
    k = intrinsics(fe["intrinsics"], where) if "intrinsics" in fe else k0
    pose = np.asarray(get(fe, "pose", list, where), dtype=object)
    try:
        pose = np.asarray(pose.tolist(), dtype=np.float64)
    except (TypeError, ValueError):
        raise DatasetError(f"{where}: pose must be a 4x4 array of numbers") from None
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise DatasetError(f"{where}: pose must be a finite 4x4 array, got shape {pose.shape}")
    ref = fe.get("reference_index")
    if ref is not None and (not isinstance(ref, int) or isinstance(ref, bool)):
        raise DatasetError(f"{where}: reference_index must be an integer or null, got {ref!r}")
    if fe.get("rgb") is None:
        raise DatasetError(f"{where}: missing key 'rgb' (every frame needs an image)")
    rgb_path = safe_path(root, fe["rgb"], f"{where} rgb")
    paths: dict[str, Path | None] = {"rgb": rgb_path}
    for key in _FILES[1:]:  # the files besides "rgb"
        rel = fe.get(key)
        paths[key] = None if rel is None else safe_path(root, rel, f"{where} {key}")
    size = png_size(rgb_path)
    if size != (k.width, k.height):
        raise DatasetError(
            f"{rgb_path}: image is {size[0]}x{size[1]} but the intrinsics say {k.width}x{k.height}"
        )
    for key in ("mask", "instances", "depth"):
        path = paths[key]
        if path is not None and png_size(path) != size:
            other = png_size(path)
            raise DatasetError(f"{path}: {key} is {other[0]}x{other[1]} but its image is {size[0]}x{size[1]}")
    rgb = read_png(rgb_path, "rgb")
    mask = None
    if paths["mask"] is not None:
        raw = read_png(paths["mask"], "gray8")
        values = np.unique(raw)
        if not (set(values.tolist()) <= {0, 255} or set(values.tolist()) <= {0, 1}):
            raise DatasetError(
                f"{paths['mask']}: mask is not binary (values {values[:8].tolist()}...; expected 0/255 or 0/1)"
            )
        mask = raw > 0
    inst = None if paths["instances"] is None else read_png(paths["instances"], "gray16").astype(np.int32)
    depth = None
    if paths["depth"] is not None:
        depth = read_png(paths["depth"], "gray16").astype(np.float32) / np.float32(1000.0)
    index = get(fe, "index", int, where)
    return Frame(
        index=index,
        rgb=rgb,
        pose=pose,
        intrinsics=k,
        reference_index=ref,
        change_mask=mask,
        instance_ids=inst,
        depth=depth,
    )
