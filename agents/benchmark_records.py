"""The lifelong benchmark's episode records (``python -m lcd.experiments.protocol``'s), read and checked."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["check_one_generation1", "read_protocol_records"]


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
    return records


def check_one_generation1(records: list[dict[str, Any]], paths: list[Path]) -> None:
    """Every record of one room and seed (a cluster: its two datasets share generation 1) names the same
    generation-1 weights (``gen1_sha256``), else ValueError naming the two files (``paths``, one per
    record) that differ.

    The contrasts pair a cluster's episodes on the detector they all start from; weights trained on
    another CPU kind (AVX2 and AVX-512 round differently) or by other code would pair unlike with unlike.
    """
    first: dict[tuple[Any, Any], tuple[dict[str, Any], Path]] = {}
    for rec, path in zip(records, paths, strict=True):
        sha = rec.get("gen1_sha256")
        if not sha:
            continue
        key = (rec.get("workspace") or str(rec["dataset"]).split("-")[0], rec["seed"])
        seen, seen_path = first.setdefault(key, (rec, path))
        if seen["gen1_sha256"] != sha:
            raise ValueError(
                f"room {key[0]} seed {key[1]}: {seen_path.name} and "
                f"{path.name} start from different generation-1 weights "
                f"({seen['gen1_sha256'][:12]} vs {sha[:12]}); a cluster's episodes must share theirs "
                "(one CPU kind, one code version): rerun the cluster's episodes together"
            )
