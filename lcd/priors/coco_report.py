"""The loader's report: what it kept and what it dropped, per requested category."""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field

from lcd.priors.types import ObjectPrior

__all__ = ["CocoLoadResult", "CocoReport", "MissingCategoryWarning", "announce"]

logger = logging.getLogger("lcd.priors.coco")


class MissingCategoryWarning(UserWarning):
    """A requested category produced no prior."""


@dataclass(frozen=True)
class CocoReport:
    """What the loader found and what it dropped, per requested category.

    Attributes:
        annotation_file: the file read.
        requested: the categories asked for, in order.
        found: kept priors per category.
        candidates: non-crowd annotations per category before any filtering.
        skipped_crowd: crowd annotations (``iscrowd=1``) per category, never used.
        skipped_small: instances whose mask has fewer than ``min_area`` pixels.
        skipped_cap: instances beyond ``max_per_category``.
        skipped_empty: instances whose mask is empty inside the (clipped) box.
        clipped: kept or dropped instances whose polygon or box reached outside the image.
        min_area: the threshold used (pixels).
        max_per_category: the cap used (None: no cap).
    """

    annotation_file: str
    requested: tuple[str, ...]
    found: dict[str, int]
    candidates: dict[str, int]
    skipped_crowd: dict[str, int]
    skipped_small: dict[str, int]
    skipped_cap: dict[str, int]
    skipped_empty: dict[str, int]
    clipped: dict[str, int]
    min_area: int
    max_per_category: int | None

    @property
    def missing(self) -> tuple[str, ...]:
        """Requested categories with no kept prior, in requested order."""
        return tuple(c for c in self.requested if self.found[c] == 0)

    @property
    def total(self) -> int:
        """Number of priors returned."""
        return sum(self.found.values())

    def summary(self) -> str:
        """A few human-readable lines: one per category, then the missing ones."""
        lines = [f"COCO priors from {self.annotation_file} (min_area {self.min_area} px):"]
        for c in self.requested:
            lines.append(
                f"  {c:12s} kept {self.found[c]:4d} of {self.candidates[c]:4d}"
                f" (crowd {self.skipped_crowd[c]}, small {self.skipped_small[c]},"
                f" cap {self.skipped_cap[c]}, empty {self.skipped_empty[c]},"
                f" clipped {self.clipped[c]})"
            )
        if self.missing:
            lines.append(f"  no instance found for: {', '.join(self.missing)}")
        return "\n".join(lines)


@dataclass(frozen=True)
class CocoLoadResult:
    """The priors and the report of one :func:`load_coco_priors` call."""

    priors: list[ObjectPrior] = field(repr=False)
    report: CocoReport


def announce(report: CocoReport) -> None:
    """Log the report's summary; warn if a requested category has no prior."""
    logger.info("%s", report.summary())
    if report.missing:
        warnings.warn(
            f"{report.annotation_file}: no COCO instance found for requested categories "
            f"{list(report.missing)} (min_area {report.min_area} px)",
            MissingCategoryWarning,
            stacklevel=3,
        )
