"""The benchmark's evaluation as README shows it: the discrimination table and the filter table, from a summary.

``python -m agents.benchmark FOLDER`` writes it as ``FOLDER/readme.md`` beside ``table.md``; the README's
tables are that file's, copied, so that each of their numbers has a command behind it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lcd_env.benchmark import PRIMARY_SCORE, SECONDARY_SCORE

__all__ = ["readme_markdown"]


def _f(x: float, fmt: str = "+.1f") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def _p(p: float) -> str:
    return "-" if math.isnan(p) else (f"{p:.4f}" if p >= 0.0001 else f"{p:.1e}")  # as table.md's 4 places


def _interval(c: dict[str, Any]) -> str:
    return f"[{_f(c['ci_low'])}, {_f(c['ci_high'])}]"


def contrast_lines(summary: dict[str, Any]) -> list[str]:
    """One row per contrast: clusters, primary score's mean, interval and Holm p, then the secondary's."""
    second = {c["name"]: c for c in summary["contrasts"][SECONDARY_SCORE]}
    lines = ["| contrast | clusters | test AP | 95 % CI | Holm p | test F | 95 % CI | Holm p |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for c in summary["contrasts"][PRIMARY_SCORE]:
        f = second.get(c["name"])
        tail = f"{_f(f['mean'])} | {_interval(f)} | {_p(f['p_holm'])}" if f else "- | - | -"
        lines.append(
            f"| {c['name']} | {c['clusters']} | {_f(c['mean'])} | {_interval(c)} | {_p(c['p_holm'])} | {tail} |"
        )
    noise = summary["noise_floor"].get(PRIMARY_SCORE)
    if noise:
        f = summary["noise_floor"].get(SECONDARY_SCORE)
        tail = f"sd {_f(f['sd'], '.2f')}" if f else "-"
        lines.append(
            f"| noise floor (another retraining seed): paired sd | {noise['clusters']} | "
            f"sd {_f(noise['sd'], '.2f')} | | | {tail} | | |"
        )
    return lines


def filter_lines(summary: dict[str, Any]) -> list[str]:
    """Per dataset, test F without and with the filter under the paper's policy, beside the paper's Table 1."""
    rows = summary["filter"]
    if not rows:
        return []
    lines = ["| dataset | filter off | on | difference | paper (Table 1) off | on | difference |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        lines.append(f"| {r['dataset']} | {r['without']:.1f} | {r['with']:.1f} | {r['with'] - r['without']:+.1f} | "
                     f"{r['paper_without']:.1f} | {r['paper_with']:.1f} | {r['paper_with'] - r['paper_without']:+.1f} |")  # fmt: skip
    m = {k: float(np.mean([r[k] for r in rows])) for k in ("without", "with", "paper_without", "paper_with")}
    lines.append(f"| mean | {m['without']:.1f} | {m['with']:.1f} | {m['with'] - m['without']:+.1f} | "
                 f"{m['paper_without']:.1f} | {m['paper_with']:.1f} | {m['paper_with'] - m['paper_without']:+.1f} |")  # fmt: skip
    return lines


def readme_markdown(summary: dict[str, Any]) -> str:
    """The two tables, each under a one-line heading that names its unit."""
    lines = ["Final detector after the last drive, points; contrasts over clusters (a room and seed), "
             "BCa 95 % intervals, Holm over the contrasts of each score:", "", *contrast_lines(summary)]  # fmt: skip
    filt = filter_lines(summary)
    if filt:
        seeds = sorted({int(r["seeds"]) for r in summary["filter"]})
        n = str(seeds[0]) if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
        lines += ["", f"The filter under the paper's policy, test F at 0.5 (mean over {n} seeds per dataset), "
                  "beside the paper's Table 1:", "", *filt]  # fmt: skip
    return "\n".join(lines) + "\n"
