"""The lifelong benchmark's episode records (``python -m lcd.experiments.protocol``'s), read and checked."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["read_protocol_records"]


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
    return records
