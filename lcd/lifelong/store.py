"""A lifelong run's directory: what the run is, where its detectors and filters live, its metrics lines.

Layout::

    RUN/run.json                 what the run is (dataset, seed, configs); checked on resume
    RUN/kb/                      the knowledge base (lcd.kb): generation g = what detector g trained on
    RUN/checkpoints/gen_NNN.pt   detector of generation NNN
    RUN/filters/gen_NNN/         object prior filter fitted at generation NNN (when the policy filtered)
    RUN/metrics.jsonl            one line per generation (:class:`~lcd.lifelong.results.GenerationResult`)
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from lcd.atomic import write_text_atomic
from lcd.data.types import Dataset
from lcd.faults import fault_point
from lcd.lifelong.config import LifelongConfig
from lcd.lifelong.results import GenerationResult, result_from_json

__all__ = ["RUN_FORMAT", "RunStore", "run_identity"]

RUN_FORMAT = "lcd-lifelong-run"


def run_identity(dataset: Dataset, cfg: LifelongConfig, seed: int, detector_hash: str) -> dict[str, Any]:
    """What a run is (``run.json``): a directory holding another identity is refused on resume."""
    return {
        "format": RUN_FORMAT,
        "dataset": dataset.name,
        "workspace": dataset.workspace,
        "seed": seed,
        "lifelong": cfg.to_dict(),
        "detector": detector_hash,
        **({"validation": [r.name for r in dataset.validations]} if dataset.validation_extra else {}),
    }


class RunStore:
    """The files of one run directory (the knowledge base aside, which ``lcd.kb`` owns)."""

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)

    @property
    def kb_dir(self) -> Path:
        return self.root / "kb"

    def claim(self, identity: dict[str, Any]) -> None:
        """Create the directory for the run ``identity``, or check that it holds that run."""
        (self.root / "checkpoints").mkdir(parents=True, exist_ok=True)
        path = self.root / "run.json"
        if not path.exists():
            write_text_atomic(path, json.dumps(identity, indent=1))
            return
        try:
            stored = json.loads(path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not valid JSON ({exc}); is this a run directory?") from None
        if not isinstance(stored, dict):
            raise ValueError(f"{path}: a run file holds a JSON object, got {type(stored).__name__}")
        if stored != identity:
            diff = sorted(k for k in identity if stored.get(k) != identity[k])
            raise ValueError(f"{self.root} holds another run (differs in {diff}); use a new directory")

    def checkpoint_path(self, g: int) -> Path:
        """Where detector ``g`` of this run is saved."""
        return self.root / "checkpoints" / f"gen_{g:03d}.pt"

    def filter_dir(self, g: int) -> Path:
        """Where the filter fitted at generation ``g`` is saved."""
        return self.root / "filters" / f"gen_{g:03d}"

    def read_metrics(self) -> list[GenerationResult]:
        """Every metrics line (none when the file does not exist yet)."""
        path = self.root / "metrics.jsonl"
        if not path.exists():
            return []
        out = []
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if line.strip():
                try:
                    out.append(result_from_json(json.loads(line)))
                except (json.JSONDecodeError, KeyError, TypeError) as exc:
                    raise ValueError(f"{path} line {number}: not a generation's metrics ({exc!r})") from None
        return out

    def write_metrics(self, results: Sequence[GenerationResult]) -> None:
        """Replace the metrics file with ``results``, atomically and durably."""
        path = self.root / "metrics.jsonl"
        tmp = path.with_suffix(".tmp")
        with open(tmp, "w") as fh:
            for r in results:
                fh.write(json.dumps(r.to_json()) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        fault_point("run.metrics_temp")
        os.replace(tmp, path)
        fault_point("run.metrics_written")
