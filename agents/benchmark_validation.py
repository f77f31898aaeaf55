"""Which validation setting agrees best with the test score: the reward's choice, measured from records.

A reward is made of a validation score; the settings compared are the
validation drive's F at the fixed threshold or its pixel AP, on the first
validation drive alone or pooled over several (records of
``python -m lcd.experiments.protocol --validation-drives N``, whose
generations hold ``validation_each``). Two measures, against the test drive's
score of the same detectors:

- **rank**: Spearman's rho between the final validation score and the final
  test score across the policies of one episode unit (dataset, seed,
  variant), averaged over the units; what ranking agents by their reward needs.
- **step**: Spearman's rho between the change of the validation score from
  one generation to the next and the change of the test score, pooled over
  every step of every episode, and the share of steps whose signs agree;
  what a ``delta`` reward needs.

``python -m agents.benchmark_validation FOLDER [--to DIR]`` writes
``validation_agreement.md`` and ``validation_agreement.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.benchmark_records import read_protocol_records
from lcd_env.benchmark import PRIMARY_SCORE, SECONDARY_SCORE

__all__ = ["SETTINGS", "Agreement", "agreement", "main", "validation_score"]

SETTINGS: tuple[tuple[str, str, str], ...] = (
    ("F, first drive", SECONDARY_SCORE, "first"),
    ("AP, first drive", PRIMARY_SCORE, "first"),
    ("F, pooled drives", SECONDARY_SCORE, "pooled"),
    ("AP, pooled drives", PRIMARY_SCORE, "pooled"),
)
"""(name, score key, which drives): the validation settings a reward can be made of."""


@dataclass(frozen=True)
class Agreement:
    """One validation setting against the test score."""

    setting: str
    rank_rho: float  # mean over units of Spearman's rho across policies (final generation)
    rank_units: int
    step_rho: float  # Spearman's rho of generation-to-generation changes, pooled
    step_sign: float  # share of steps whose validation and test changes have the same sign
    steps: int


def validation_score(gen: dict[str, Any], score: str, which: str) -> float | None:
    """A generation's validation ``score``: the first drive alone or the pooled drives (None when the
    record has one validation drive and ``which`` is "pooled")."""
    each = gen.get("validation_each")
    if which == "first":
        return float((each[0] if each else gen["validation"])[score])
    if which == "pooled":
        return float(gen["validation"][score]) if each else None
    raise ValueError(f"which must be 'first' or 'pooled', got {which!r}")


def _spearman(x: Sequence[float], y: Sequence[float]) -> float:
    from scipy.stats import spearmanr

    if len(x) < 3 or len(set(x)) < 2 or len(set(y)) < 2:
        return math.nan
    return float(spearmanr(x, y).statistic)


def _one(records: Sequence[dict[str, Any]], name: str, score: str, which: str, test: str) -> Agreement:
    units: dict[tuple[str, int, str], list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        units[(r["dataset"], r["seed"], r["variant"])].append(r)
    rhos = []
    for recs in units.values():
        vals = [validation_score(r["generations"][-1], score, which) for r in recs]
        if len(recs) >= 3 and None not in vals:
            rho = _spearman(
                [v for v in vals if v is not None], [r["generations"][-1]["test"][test] for r in recs]
            )
            if not math.isnan(rho):
                rhos.append(rho)
    dv, dt = [], []
    for r in records:
        gens = r["generations"]
        for before, after in zip(gens, gens[1:]):
            a, b = validation_score(after, score, which), validation_score(before, score, which)
            if a is not None and b is not None:
                dv.append(a - b)
                dt.append(after["test"][test] - before["test"][test])
    signs = [np.sign(v) == np.sign(t) for v, t in zip(dv, dt) if v != 0 and t != 0]
    return Agreement(name, float(np.mean(rhos)) if rhos else math.nan, len(rhos), _spearman(dv, dt),
                     float(np.mean(signs)) if signs else math.nan, len(dv))  # fmt: skip


def agreement(records: Sequence[dict[str, Any]], test: str = PRIMARY_SCORE) -> list[Agreement]:
    """Every setting of ``SETTINGS`` against the final and per-step test ``test`` score."""
    if not records:
        raise ValueError("no records to measure the validation settings on")
    return [_one(records, name, score, which, test) for name, score, which in SETTINGS]


def _fmt(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:+.2f}"


def table_markdown(rows: dict[str, list[Agreement]], n_records: int) -> str:
    lines = [f"Validation settings against the test score ({n_records} episodes).", ""]
    for test, agr in rows.items():
        lines += [f"Test score: `{test}`", "", "| validation setting | rank rho | units | step rho | step sign agreement | steps |",
                  "|---|---|---|---|---|---|"]  # fmt: skip
        for a in agr:
            sign = "-" if math.isnan(a.step_sign) else f"{100 * a.step_sign:.0f} %"
            lines.append(
                f"| {a.setting} | {_fmt(a.rank_rho)} | {a.rank_units} | {_fmt(a.step_rho)} | {sign} | {a.steps} |"
            )
        lines.append("")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.benchmark_validation", description=__doc__.split("\n")[0]
    )
    p.add_argument("folder", type=Path, help="holds records/ (python -m lcd.experiments.protocol's)")
    p.add_argument("--to", type=Path, default=None, help="write the outputs here (default: FOLDER)")
    args = p.parse_args(argv)
    try:
        records = read_protocol_records(args.folder)
        rows = {test: agreement(records, test) for test in (PRIMARY_SCORE, SECONDARY_SCORE)}
    except (OSError, ValueError) as exc:
        print(f"benchmark_validation: error: {exc}", file=sys.stderr)
        return 1
    to = args.to or args.folder
    to.mkdir(parents=True, exist_ok=True)
    command = " ".join(
        ["python -m agents.benchmark_validation", *(argv if argv is not None else sys.argv[1:])]
    )
    (to / "validation_agreement.md").write_text(
        table_markdown(rows, len(records)) + f"\nMade by `{command}`.\n"
    )
    (to / "validation_agreement.json").write_text(
        json.dumps(
            {
                "command": command,
                "episodes": len(records),
                **{t: [asdict(a) for a in agr] for t, agr in rows.items()},
            },
            indent=1,
        )  # fmt: skip
    )
    print(table_markdown(rows, len(records)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
