"""Figures of the benchmark's evaluation: scores per generation, dose-response, the filter beside the paper's."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lcd.experiments.protocol_plots import caption_below, generations_figure
from lcd_env.benchmark import PRIMARY_SCORE, SECONDARY_SCORE

__all__ = ["dose_figure", "filter_figure", "generations_figure"]

_CONTROLS = ("paper", "oracle", "oracle-touch", "anti-oracle")


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def dose_figure(summary: dict[str, Any], path: Path, command: str) -> Path:
    """Final test F and AP against admission precision: the noisy-oracle levels as a line, the controls as points."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    levels = summary["dose_response"]["levels"]
    policies = summary["dose_response"].get("controls", {})  # on the levels' episodes
    for ax, score, title in zip(axes, (SECONDARY_SCORE, PRIMARY_SCORE), ("test F at 0.5", "test pixel AP")):
        if levels:
            x = [lv["admission_precision"] for lv in levels]
            ax.plot(x, [lv[score] for lv in levels], marker="o", color="0.5", label="noisy oracle")
            for lv, xi in zip(levels, x):
                ax.annotate(
                    f"{lv['flip']:g}", (xi, lv[score]), fontsize=7, xytext=(3, 3), textcoords="offset points"
                )
        for name in _CONTROLS:
            if name in policies:
                r = policies[name]
                ax.scatter(r["admission_precision"], r[score], s=50, zorder=3, label=name)
        rho = summary["dose_response"]["spearman"].get(score)
        ax.set_title(
            title + (f" (Spearman rho over the levels {rho:.2f})" if rho is not None else ""), fontsize=10
        )
        ax.set_xlabel("admission precision: admitted candidates overlapping real change (%)")
        ax.set_ylabel("points, final detector")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    caption_below(fig, command)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def filter_figure(rows: Sequence[dict[str, Any]], path: Path, command: str) -> Path:
    """Per dataset, the filter's gain in test F here beside the paper's Table 1."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r["difference"] for r in rows], 0.4, label="here (mean over seeds)")
    ax.bar(x + 0.2, [r["paper_with"] - r["paper_without"] for r in rows], 0.4, label="the paper's Table 1")
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set_xticks(x, [r["dataset"] for r in rows])
    ax.set_ylabel("F with the filter - without (points)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    caption_below(fig, command)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
