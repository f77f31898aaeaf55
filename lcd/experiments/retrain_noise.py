"""How much one retraining setting moves the final score when only the retraining noise changes.

Reads the records of :mod:`lcd.experiments.protocol` in which one variant runs
under several retraining salts: variant ``NAME`` (salt 0) and ``NAME-saltK``
(``retrain_seed=K``), every other setting equal. Per family ``NAME``, policy
and dataset, the final detector's test score over the salts gives a spread
(sample sd); the table pools the spreads over datasets (the root of the mean
variance) beside the mean score and the mean gain over generation 1::

    python -m lcd.experiments.retrain_noise OUT [--score average_precision]
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lcd.experiments.protocol import load_records

SALT = re.compile(r"^(?P<family>.+?)-salt(?P<salt>\d+)$")
SCORES = ("average_precision", "f_score")


def family_of(variant: str) -> tuple[str, int]:
    """``(family, salt)`` of a variant name: ``"cos-salt2"`` -> ``("cos", 2)``, ``"cos"`` -> ``("cos", 0)``."""
    m = SALT.match(variant)
    return (variant, 0) if m is None else (m["family"], int(m["salt"]))


@dataclass(frozen=True)
class Spread:
    """One family and policy over its datasets: points, final detector, test drive."""

    family: str
    policy: str
    datasets: int
    salts: int  # the fewest salts any of its datasets holds
    mean: float
    gain_over_gen1: float
    pooled_sd: float
    per_dataset_sd: dict[str, float]


def spreads(records: Sequence[dict[str, Any]], score: str = "average_precision") -> list[Spread]:
    """Every (family, policy) whose datasets hold at least two salts, sorted by family then policy."""
    if score not in SCORES:
        raise ValueError(f"unknown score {score!r}; valid: {', '.join(SCORES)}")
    groups: dict[tuple[str, str], dict[str, list[tuple[float, float]]]] = {}
    for rec in records:
        family, _ = family_of(rec["variant"])
        unit = f"{rec['dataset']} seed {rec['seed']}"
        first, last = rec["generations"][0]["test"][score], rec["generations"][-1]["test"][score]
        groups.setdefault((family, rec["policy"]), {}).setdefault(unit, []).append((100 * last, 100 * first))
    out = []
    for (family, policy), units in sorted(groups.items()):
        units = {u: v for u, v in sorted(units.items()) if len(v) >= 2}
        if not units:
            continue
        finals = {u: np.array([x for x, _ in v]) for u, v in units.items()}
        sds = {u: float(np.std(x, ddof=1)) for u, x in finals.items()}
        gains = [float(np.mean([x - g for x, g in v])) for v in units.values()]
        out.append(Spread(
            family, policy, len(units), min(len(v) for v in units.values()),
            float(np.mean([x.mean() for x in finals.values()])), float(np.mean(gains)),
            float(np.sqrt(np.mean([s**2 for s in sds.values()]))), sds,
        ))  # fmt: skip
    return out


def table(rows: Sequence[Spread], score: str) -> str:
    """The spreads as a markdown table (points; per-dataset sds in the last column)."""
    name = {"average_precision": "AP", "f_score": "F"}[score]
    lines = [f"| family | policy | datasets | salts | test {name} | over gen. 1 | pooled sd | sd per dataset |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        per = ", ".join(f"{u.split(' seed ')[0]} {s:.2f}" for u, s in r.per_dataset_sd.items())
        lines.append(f"| {r.family} | {r.policy} | {r.datasets} | {r.salts} | {r.mean:.1f} | "
                     f"{r.gain_over_gen1:+.1f} | {r.pooled_sd:.2f} | {per} |")  # fmt: skip
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m lcd.experiments.retrain_noise", description=__doc__.split("\n")[0]
    )
    p.add_argument("out", type=Path, help="a protocol measurement's folder (its records/ inside)")
    p.add_argument("--score", default="average_precision", choices=SCORES)
    args = p.parse_args(argv)
    if not (args.out / "records").is_dir():
        p.error(f"{args.out / 'records'} is not a folder of records")
    rows = spreads(load_records(args.out), args.score)
    if not rows:
        p.error(f"no variant in {args.out} holds two retraining salts of one dataset")
    print(table(rows, args.score))
    return 0


if __name__ == "__main__":
    sys.exit(main())
