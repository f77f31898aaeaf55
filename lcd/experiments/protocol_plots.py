"""Figures of the protocol measurement's records: scores per generation, and test score against admission precision."""

from __future__ import annotations

import datetime
import subprocess
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def _caption(command: str) -> str:
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return f"{datetime.date.today().isoformat()}  commit {commit}  {command}"


def caption_below(fig: Any, command: str) -> None:
    """The date, commit and command under the axes, wrapped to the figure's width."""
    import textwrap

    lines = textwrap.wrap(_caption(command), width=int(fig.get_figwidth() * 17))
    fig.text(0.01, 0.005, "\n".join(lines), fontsize=6, color="0.4", va="bottom")
    fig.tight_layout(rect=(0, 0.012 + 0.022 * len(lines) * 4.5 / fig.get_figheight(), 1, 1))


def _by(records: Sequence[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    out: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        out[(r["variant"], r["policy"])].append(r)
    return dict(out)


def generations_figure(records: Sequence[dict[str, Any]], path: Path, command: str) -> Path:
    """Test AP, test F and the admitted share of real detections per generation, one line per (variant, policy)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for (variant, policy), recs in sorted(_by(records).items()):
        n = min(len(r["generations"]) for r in recs)
        gens = np.arange(1, n + 1)
        for ax, key in zip(axes[:2], ("average_precision", "f_score")):
            ax.plot(gens, [100 * np.mean([r["generations"][i]["test"][key] for r in recs]) for i in range(n)],
                    marker="o", label=f"{variant} / {policy}")  # fmt: skip
        real = [np.mean([r["generations"][i]["admitted_real"] for r in recs
                         if r["generations"][i]["admitted_real"] is not None] or [np.nan]) for i in range(1, n)]  # fmt: skip
        axes[2].plot(gens[1:], 100 * np.array(real), marker="o", label=f"{variant} / {policy}")
    for ax, title in zip(axes, ("test pixel AP (points)", "test F at the threshold (points)",
                                "admitted candidates overlapping real change (%)")):  # fmt: skip
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("generation")
        ax.xaxis.get_major_locator().set_params(integer=True)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    caption_below(fig, command)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def dose_figure(records: Sequence[dict[str, Any]], path: Path, command: str) -> Path:
    """Final test AP against mean admission precision, one point per (variant, policy), per variant a colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for (variant, policy), recs in sorted(_by(records).items()):
        real = [
            g["admitted_real"] for r in recs for g in r["generations"][1:] if g["admitted_real"] is not None
        ]
        if not real:
            continue
        ap = 100 * np.mean([r["generations"][-1]["test"]["average_precision"] for r in recs])
        ax.scatter(100 * np.mean(real), ap)
        ax.annotate(f"{policy} ({variant})", (100 * np.mean(real), ap), fontsize=7)
    ax.set_xlabel("admission precision: admitted candidates overlapping real change (%)")
    ax.set_ylabel("final test pixel AP (points)")
    ax.grid(alpha=0.3)
    caption_below(fig, command)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def draw_figures(records: Sequence[dict[str, Any]], folder: Path, command: str) -> list[Path]:
    """Both figures into ``folder`` (created)."""
    if not records:
        raise ValueError("no records to draw (run the measurement first)")
    folder.mkdir(parents=True, exist_ok=True)
    return [generations_figure(records, folder / "generations.png", command),
            dose_figure(records, folder / "dose_response.png", command)]  # fmt: skip
