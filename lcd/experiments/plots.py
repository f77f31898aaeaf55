"""The paper's figures: F-score bars (Figure 3) and prediction masks on test frames (Figure 4).

Both draw with matplotlib's Agg backend into a PNG file; nothing opens a display.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lcd.experiments.report import METHOD_LABELS, dataset_order, f_by, mean_std, seed_means
from lcd.metrics import f_score

COLOURS = {
    "supervised": "#4c72b0",
    "generic": "#8c8c8c",
    "paper-no-filter": "#dd8452",
    "paper": "#55a868",
}
INVALID_GREY = 0.35  # grey level of pixels outside the alignment warp in mask panels


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure3(rows: Sequence[dict[str, Any]], path: str | os.PathLike[str]) -> Path:
    """Grouped bars: per dataset (and the average), the F of each method, mean with std error bars.

    Args:
        rows: result rows (``lcd.experiments.report.FIELDS``); the final generation of each method counts.
        path: the PNG to write.
    """
    plt = _pyplot()
    f = f_by(rows)
    methods = [m for m in METHOD_LABELS if m in f]
    if not methods:
        raise ValueError("figure3 needs at least one result row")
    datasets = dataset_order(rows)
    groups = [*datasets, "average"]
    n_seeds = len({r["seed"] for r in rows})
    width = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(groups) + 2), 4.2))
    x = np.arange(len(groups))
    for i, m in enumerate(methods):
        values = [list(f[m].get(d, {}).values()) for d in datasets] + [seed_means(f[m], datasets)]
        stats = [mean_std(v) if v else (np.nan, None) for v in values]
        means = [s[0] for s in stats]
        errs = [0.0 if s[1] is None else s[1] for s in stats]
        ax.bar(x + (i - (len(methods) - 1) / 2) * width, means, width, yerr=errs if n_seeds > 1 else None,
               capsize=2, label=METHOD_LABELS[m], color=COLOURS.get(m), edgecolor="black", linewidth=0.4)  # fmt: skip
    ax.set_xticks(x, groups)
    ax.set_xlabel("dataset")
    ax.set_ylabel("F-score (points)")
    top = max((v for m in methods for d in f[m].values() for v in d.values()), default=0.0)
    ax.set_ylim(0, max(10.0, min(100.0, 1.15 * top + 5)))
    spread = "mean ± std over" if n_seeds > 1 else "over"
    ax.set_title(f"Pooled pixel F-score on the test round ({spread} {n_seeds} seed(s))")
    ax.legend(ncols=len(methods), fontsize="small", loc="upper left")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


@dataclass(frozen=True)
class Figure4Column:
    """One test frame of Figure 4: its images, ground truth and each method's prediction."""

    dataset: str
    seed: int
    frame: int
    reference: np.ndarray  # (H, W, 3) uint8 reference frame
    live: np.ndarray  # (H, W, 3) uint8 live frame aligned to the reference
    change: np.ndarray  # (H, W) bool warped ground truth
    valid: np.ndarray  # (H, W) bool valid pixels of the alignment
    predictions: dict[str, np.ndarray] = field(default_factory=dict)  # method -> (H, W) bool


def _mask_image(mask: np.ndarray, valid: np.ndarray) -> np.ndarray:
    img = np.where(mask, 1.0, 0.0)
    return np.where(valid, img, INVALID_GREY)


def figure4(columns: Sequence[Figure4Column], path: str | os.PathLike[str]) -> Path:
    """Rows: reference, live, ground truth, then one prediction mask per method; one column per frame.

    Mask panels are white for change, black for no change, grey outside the
    alignment's valid pixels; each prediction is titled with its frame's F.
    """
    if not columns:
        raise ValueError("figure4 needs at least one column")
    plt = _pyplot()
    methods = [m for m in METHOD_LABELS if any(m in c.predictions for c in columns)]
    labels = ["reference", "live (aligned)", "ground truth", *(METHOD_LABELS[m] for m in methods)]
    h, w = columns[0].change.shape
    cell = 1.9
    fig, axes = plt.subplots(len(labels), len(columns), squeeze=False,
                             figsize=(0.9 + cell * len(columns), 0.5 + cell * h / w * len(labels) * 1.12))  # fmt: skip
    for j, c in enumerate(columns):
        panels: list[tuple[np.ndarray, str]] = [
            (c.reference, f"{c.dataset} seed {c.seed}\nframe {c.frame}"),
            (c.live, ""),
            (_mask_image(c.change, c.valid), f"{int((c.change & c.valid).sum())} px"),
        ]
        for m in methods:
            pred = c.predictions.get(m)
            if pred is None:
                panels.append((np.full((h, w), INVALID_GREY), "n/a"))
            else:
                panels.append((_mask_image(pred, c.valid), f"F {100 * f_score(pred, c.change, c.valid):.1f}"))
        for i, (img, title) in enumerate(panels):
            ax = axes[i, j]
            ax.imshow(img, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if title:
                ax.set_title(title, fontsize=7, pad=2)
            if j == 0:
                ax.set_ylabel(labels[i], fontsize=8)
    fig.suptitle("Change masks on test frames (white: change, grey: outside the alignment)", fontsize=9)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


def pick_columns(candidates: dict[str, list[Figure4Column]], n: int) -> list[Figure4Column]:
    """``n`` columns round-robin over datasets, each dataset's frames in the order given."""
    if n < 1:
        raise ValueError(f"the number of figure frames must be >= 1, got {n}")
    out: list[Figure4Column] = []
    rank = 0
    while len(out) < n and any(rank < len(v) for v in candidates.values()):
        for cols in candidates.values():
            if rank < len(cols) and len(out) < n:
                out.append(cols[rank])
        rank += 1
    return out
