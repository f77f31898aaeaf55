"""What one generation of a lifelong run did and how well its detector scores: one metrics line."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from lcd.metrics import Scores

__all__ = ["GenerationResult", "result_from_json"]


@dataclass(frozen=True)
class GenerationResult:
    """What one generation did and how well its detector scores (fractions in [0, 1])."""

    generation: int
    round_name: str | None  # the drive it learnt from (None for generation 1)
    policy: str
    validation: Scores
    test: Scores | None
    candidates: int
    admitted: int
    admitted_real: float | None  # fraction of admitted candidates that overlap real change (analysis only)
    dropped: int  # components cut by max_candidates_per_frame
    filtered: bool
    generic_kept: int
    kb_counts: dict[str, int]
    test_seen: Scores | None = None  # the held-out placement of the learnt group (when the dataset has one)
    validation_each: tuple[Scores, ...] | None = None  # each validation drive alone (when there are several)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready; ``test_seen`` and ``validation_each`` only when scored, and no score's AP when
        None (so records of datasets without a seen-group test or extra validation drives read as before)."""
        d = asdict(self)
        for key in ("validation", "test", "test_seen"):
            value = getattr(self, key)
            d[key] = None if value is None else _scores_json(value)
        if d["test_seen"] is None:
            del d["test_seen"]
        if self.validation_each is None:
            del d["validation_each"]
        else:
            d["validation_each"] = [_scores_json(s) for s in self.validation_each]
        return d


def result_from_json(d: dict[str, Any]) -> GenerationResult:
    """The inverse of :meth:`GenerationResult.to_json` (raises KeyError / TypeError on a malformed line)."""
    d = dict(d)
    d["validation"] = Scores(**d["validation"])
    d["test"] = None if d["test"] is None else Scores(**d["test"])
    if d.get("test_seen") is not None:
        d["test_seen"] = Scores(**d["test_seen"])
    if d.get("validation_each") is not None:
        d["validation_each"] = tuple(Scores(**v) for v in d["validation_each"])
    return GenerationResult(**d)


def _scores_json(s: Scores) -> dict[str, Any]:
    d = asdict(s)
    if d["average_precision"] is None:
        del d["average_precision"]
    return d
