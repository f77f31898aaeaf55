"""Entries to database rows plus blobs, and rows plus decoded blobs back to entries."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from lcd.kb.blobs import blob_name, encode_blob
from lcd.kb.types import DETECTED_SOURCES, DetectedEntry, Entry, PriorEntry, ReferenceEntry, RejectedEntry

__all__ = ["BLOB_COLUMNS", "COLUMNS", "Blob", "dumps", "encode_entries", "entry_row", "row_entry"]

# entries columns, in insertion order (``id`` is assigned by SQLite)
COLUMNS = (
    "generation", "kind", "source", "category", "round", "frame_id", "rgb", "mask", "frame_rgb",
    "frame_mask", "bbox", "confidence", "filter_score", "kept", "policy", "features", "meta",
)  # fmt: skip
ENCODE_WORKERS = 4  # threads encoding a commit's PNGs
BLOB_COLUMNS = {"rgb": "rgb", "mask": "mask", "frame_rgb": "rgb", "frame_mask": "mask"}  # column -> blob kind


@dataclass(frozen=True)
class Blob:
    """One encoded PNG to store: its name (sha256 of ``data``), kind and size."""

    sha256: str
    kind: str  # "rgb" or "mask"
    height: int  # pixels
    width: int  # pixels
    data: bytes


def dumps(value: Any) -> str:
    """Canonical JSON: sorted keys, no spaces, no NaN (so equal values give equal text)."""
    return json.dumps(value, sort_keys=True, allow_nan=False, separators=(",", ":"))


def _blob(arr: np.ndarray, kind: str) -> Blob:
    data = encode_blob(arr, kind)
    return Blob(blob_name(data), kind, int(arr.shape[0]), int(arr.shape[1]), data)


def entry_row(entry: Entry, generation: int) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The row (column -> value; blob columns still None) for ``entry`` at ``generation``, and its arrays by column."""
    arrays: dict[str, np.ndarray] = {"rgb": entry.rgb}
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(generation=generation, kind=entry.kind, source=entry.source, meta=dumps(entry.meta))
    if isinstance(entry, ReferenceEntry):
        row.update(round=entry.round, frame_id=entry.frame_id)
    elif isinstance(entry, PriorEntry):
        arrays["mask"] = entry.mask
        kept = None if entry.kept is None else int(entry.kept)
        row.update(category=entry.category, filter_score=entry.filter_score, kept=kept)
    elif isinstance(entry, DetectedEntry):
        arrays.update(mask=entry.mask, frame_rgb=entry.frame_rgb, frame_mask=entry.frame_mask)
        row.update(
            category=entry.category,
            round=entry.round,
            frame_id=entry.frame_id,
            bbox=None if entry.bbox is None else dumps(list(entry.bbox)),
            confidence=entry.confidence,
            filter_score=entry.filter_score,
            policy=entry.policy,
            features=None if entry.features is None else dumps(entry.features),
        )
    else:
        raise TypeError(f"not a knowledge base entry: {type(entry).__name__}")
    return row, arrays


def encode_entries(
    entries: list[Entry], generation: int, workers: int = ENCODE_WORKERS
) -> tuple[list[dict[str, Any]], dict[str, Blob]]:
    """The rows of ``entries`` (blob columns filled in) and the blobs they name, by sha256.

    Each distinct array object is encoded once (several detections share
    their frame), in ``workers`` threads (OpenCV's PNG encoder releases the GIL).
    """
    pairs = [entry_row(e, generation) for e in entries]
    unique: dict[tuple[int, str], np.ndarray] = {}
    for _, arrays in pairs:
        for column, arr in arrays.items():
            unique.setdefault((id(arr), BLOB_COLUMNS[column]), arr)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        encoded = dict(zip(unique, pool.map(lambda item: _blob(item[1], item[0][1]), unique.items())))
    for row, arrays in pairs:
        for column, arr in arrays.items():
            row[column] = encoded[(id(arr), BLOB_COLUMNS[column])].sha256
    return [row for row, _ in pairs], {b.sha256: b for b in encoded.values()}


def row_entry(row: dict[str, Any], arrays: dict[str, np.ndarray]) -> Entry:
    """The entry for a database ``row`` (a column -> value dict) whose blob columns decoded to ``arrays``.

    Raises:
        ValueError: a JSON column does not parse or a field is invalid (the caller names the row).
    """
    meta = _loads(row, "meta")
    ids = {"generation": row["generation"], "entry_id": row["id"]}
    kind = row["kind"]
    if kind == "reference":
        return ReferenceEntry(
            rgb=arrays["rgb"], round=row["round"], frame_id=row["frame_id"], meta=meta, **ids
        )
    if kind == "prior":
        kept = None if row["kept"] is None else bool(row["kept"])
        return PriorEntry(
            rgb=arrays["rgb"],
            mask=arrays["mask"],
            category=row["category"],
            source=row["source"],
            filter_score=row["filter_score"],
            kept=kept,
            meta=meta,
            **ids,
        )
    if kind == "detected":
        if row["source"] not in DETECTED_SOURCES:
            raise ValueError(
                f"source is {row['source']!r}, a detected entry's source is one of {DETECTED_SOURCES}"
            )
        bbox = None if row["bbox"] is None else tuple(_loads(row, "bbox"))
        cls = RejectedEntry if row["source"] == "rejected" else DetectedEntry
        return cls(
            rgb=arrays["rgb"],
            mask=arrays["mask"],
            frame_rgb=arrays["frame_rgb"],
            frame_mask=arrays["frame_mask"],
            round=row["round"],
            frame_id=row["frame_id"],
            confidence=row["confidence"],
            policy=row["policy"],
            category=row["category"],
            filter_score=row["filter_score"],
            bbox=bbox,
            features=None if row["features"] is None else _loads(row, "features"),
            meta=meta,
            **ids,
        )
    raise ValueError(f"unknown kind {kind!r}")


def _loads(row: dict[str, Any], column: str) -> Any:
    try:
        return json.loads(row[column])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"column {column} is not valid JSON ({exc})") from None
