"""The lifelong benchmark's episode records (``python -m lcd.experiments.protocol``'s), read and checked."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.stats import cluster_of

__all__ = [
    "admission_precision",
    "check_one_generation1",
    "check_one_machine",
    "check_one_setting",
    "read_protocol_records",
    "record_score",
]


def read_protocol_records(folder: Path) -> list[dict[str, Any]]:
    """Every ``folder/records/*.json`` (sorted by name); a file that is not a protocol record is an error."""
    paths = sorted((Path(folder) / "records").glob("*.json"))
    if not paths:
        raise ValueError(
            f"no records under {Path(folder) / 'records'} (run results/benchmark/eval/commands.sh)"
        )
    records = []
    for path in paths:
        try:
            rec = json.loads(path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a readable record ({exc})") from None
        missing = [k for k in ("dataset", "seed", "variant", "policy", "generations") if k not in rec]
        if missing:
            raise ValueError(f"{path}: not a protocol record (no {', '.join(missing)})")
        records.append(rec)
    check_one_generation1(records, paths)
    check_one_machine(records, paths)
    check_one_setting(records, paths)
    return records


def check_one_generation1(records: list[dict[str, Any]], paths: list[Path]) -> None:
    """Every record of one room and seed (a cluster: its two datasets share generation 1) names the same
    generation-1 weights (``gen1_sha256``), else ValueError naming the two files (``paths``, one per
    record) that differ; a cluster where some records name their weights and others do not is refused too.

    The contrasts pair a cluster's episodes on the detector they all start from; weights trained on
    another CPU kind (AVX2 and AVX-512 round differently) or by other code would pair unlike with unlike.
    """
    by: dict[tuple[str, int], list[tuple[dict[str, Any], Path]]] = {}
    for rec, path in zip(records, paths, strict=True):
        by.setdefault(cluster_of(str(rec["dataset"]), int(rec["seed"])), []).append((rec, path))
    for (code, seed), members in sorted(by.items()):
        named = [(r, p) for r, p in members if r.get("gen1_sha256")]
        if named and len(named) < len(members):
            bare = next(p for r, p in members if not r.get("gen1_sha256"))
            raise ValueError(
                f"room {code} seed {seed}: {bare.name} names no generation-1 weights (gen1_sha256) while "
                f"{named[0][1].name} does; a cluster's episodes must all name theirs"
            )
        for rec, path in named[1:]:
            seen, seen_path = named[0]
            if seen["gen1_sha256"] != rec["gen1_sha256"]:
                raise ValueError(
                    f"room {code} seed {seed}: {seen_path.name} and {path.name} start from different "
                    f"generation-1 weights ({seen['gen1_sha256'][:12]} vs {rec['gen1_sha256'][:12]}); a "
                    "cluster's episodes must share theirs (one CPU kind, one code version): rerun the "
                    "cluster's episodes together"
                )


def check_one_machine(records: list[dict[str, Any]], paths: list[Path]) -> None:
    """Every record of one cluster names the same machine (``machine``, :func:`lcd.machine.machine`: CPU,
    torch's kernels, numeric libraries), or none does (records older than the field), else ValueError naming
    the two files and what differs.

    Generation 1 can be the same on two machines while the episodes after it are not (measured: the same
    weights, test AP 0.2923 against 0.2877 after them), so the generation-1 check alone cannot keep a
    cluster on one machine.
    """
    first: dict[tuple[str, int], tuple[dict[str, Any], Path]] = {}
    for rec, path in zip(records, paths, strict=True):
        key = cluster_of(str(rec["dataset"]), int(rec["seed"]))
        seen, seen_path = first.setdefault(key, (rec, path))
        a, b = seen.get("machine"), rec.get("machine")
        if a != b:
            parts = sorted(k for k in {*(a or {}), *(b or {})} if (a or {}).get(k) != (b or {}).get(k))
            raise ValueError(
                f"room {key[0]} seed {key[1]}: {seen_path.name} and {path.name} ran on different machines "
                f"(they differ in {', '.join(parts) if a and b else 'machine: one record names none'}); a "
                "cluster's episodes must run on one machine: rerun the cluster's episodes together"
            )


SETTINGS_PAIRED = ("drives", "preset", "lifelong")
"""What every record of one variant must share, so that its final detectors are paired like with like."""


def check_one_setting(records: list[dict[str, Any]], paths: list[Path]) -> None:
    """Every record of one variant has the same ``drives``, ``preset`` and ``lifelong`` config, else
    ValueError naming the two files and the field."""
    first: dict[str, tuple[dict[str, Any], Path]] = {}
    for rec, path in zip(records, paths, strict=True):
        seen, seen_path = first.setdefault(str(rec["variant"]), (rec, path))
        for field in SETTINGS_PAIRED:
            if seen.get(field) != rec.get(field):
                raise ValueError(
                    f"variant {rec['variant']}: {seen_path.name} and {path.name} differ in {field!r} "
                    f"({_short(seen.get(field))} vs {_short(rec.get(field))}); the contrasts pair episodes "
                    "of one setting"
                )


def _short(value: Any) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 60 else text[:57] + "..."


def record_score(rec: dict[str, Any], score: str, generation: int = -1) -> float:
    """A record's test ``score`` (points) of one generation's detector (default the final; 0 is generation 1)."""
    return 100.0 * float(rec["generations"][generation]["test"][score])


def admission_precision(rec: dict[str, Any]) -> float:
    """Admission precision of an episode (%): the mean over its drives of each drive's share of admitted
    candidates that overlap real change (a drive of 1 admission weighs as one of 22); NaN without drives."""
    real = [g["admitted_real"] for g in rec["generations"][1:] if g.get("admitted_real") is not None]
    return 100.0 * float(np.mean(real)) if real else math.nan
