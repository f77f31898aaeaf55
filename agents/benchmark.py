"""The lifelong benchmark's evaluation, remade from its episode records: tables, checks and figures.

``python -m agents.benchmark results/benchmark/eval`` reads the records that
``python -m lcd.experiments.protocol`` wrote (``records/*.json``, one episode
each; ``results/benchmark/eval/commands.sh`` runs them) and writes, under
``--to`` (default: the folder itself):

- ``table.md``: per policy, the final detector's test pixel AP and F (mean
  over clusters); the contrasts of the benchmark issue over clusters (a room
  and seed is one cluster): the paper's policy against the anti-oracle, each
  ground-truth control against the paper's policy, the paper's policy against
  generation 1, each with its BCa 95 % interval, sign-flip p and Holm's p over
  the family of those contrasts (per score); the noise floor's paired sd; the
  dose-response's Spearman rho; the filter per dataset beside the paper's
  Table 1; which validation score agrees best with the test score; and the
  checks, each with its figure and its bar.
- ``summary.json``: the same numbers; ``readme.md``: the README's two tables.
- ``generations.png``, ``dose_response.png``, ``filter.png``.

Runs no episode; needs neither the env nor a generation-1 cache.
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

from agents.benchmark_groups import group_lines, paper_by_group
from agents.benchmark_records import admission_precision as _precision
from agents.benchmark_records import read_protocol_records
from agents.benchmark_records import record_score as _test
from agents.benchmark_validation import SETTINGS, agreement
from agents.evaluation.machines import machine_lines, machines
from agents.evaluation.stats import bootstrap_ci, cluster_differences, cluster_of, holm, sign_flip_p
from lcd_env.benchmark import PRIMARY_SCORE, SECONDARY_SCORE

__all__ = ["PAPER_TABLE1", "Contrast", "evaluate", "main", "read_protocol_records"]

PAPER_TABLE1: dict[str, tuple[float, float]] = {
    "CS-1": (73.5, 76.6),
    "CS-2": (79.0, 94.4),
    "CR-1": (28.0, 36.0),
    "CR-2": (87.4, 83.2),
    "LR-1": (53.7, 74.8),
    "LR-2": (86.7, 90.0),
    "COR-1": (64.5, 70.6),
    "COR-2": (88.7, 85.0),
}
"""Takeda, Tanaka and Nakamura, Table 1: F-score (points) of the proposed method (without, with) the object filter."""

CONTROLS = ("oracle-touch", "oracle")  # ground-truth controls that bound the headroom, in preference order
NOISY = "noisy-oracle:"
NO_FILTER = "paper-no-filter"
DISCRIMINATION_MIN = 3.0  # points: paper - anti-oracle, and the best control - paper
FILTER_MIN_MEAN, FILTER_MIN_DATASETS = 3.0, 6  # the paper's direction: +3 points on average, on 6 of 8
SPEARMAN_MIN = 0.9
ALPHA = 0.05


@dataclass(frozen=True)
class Contrast:
    """``minuend - subtrahend`` over clusters, in points."""

    name: str
    clusters: int
    mean: float
    ci_low: float
    ci_high: float
    sd: float  # sample sd of the per-cluster differences
    p: float
    p_holm: float = math.nan


def _index(records: Sequence[dict[str, Any]]) -> dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]]:
    """``{(variant, policy): {(dataset, seed): record}}``; a repeated episode is an error."""
    out: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]] = defaultdict(dict)
    for r in records:
        key, unit = (r["variant"], r["policy"]), (r["dataset"], int(r["seed"]))
        if unit in out[key]:
            raise ValueError(f"two records of {key[1]} / {key[0]} on {unit[0]} seed {unit[1]}")
        out[key][unit] = r
    return dict(out)


def _scores(
    recs: dict[tuple[str, int], dict[str, Any]], score: str, generation: int = -1
) -> dict[tuple[str, int], float]:
    return {u: _test(r, score, generation) for u, r in recs.items()}


def _contrast(
    name: str, a: dict[tuple[str, int], float], b: dict[tuple[str, int], float], seed: int
) -> Contrast:
    d = np.array(list(cluster_differences(a, b).values()))
    if len(d) == 0:
        return Contrast(name, 0, math.nan, math.nan, math.nan, math.nan, math.nan)
    lo, hi = bootstrap_ci(d, seed=seed)
    sd = float(d.std(ddof=1)) if len(d) > 1 else math.nan
    return Contrast(name, len(d), float(d.mean()), lo, hi, sd, sign_flip_p(d, seed=seed))


def contrasts(
    idx: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]], variant: str, score: str, seed: int = 0
) -> list[Contrast]:
    """The benchmark's family of contrasts on ``score``, Holm-adjusted together."""
    paper = _scores(idx.get((variant, "paper"), {}), score)
    rows = []
    if (variant, "anti-oracle") in idx:
        rows.append(
            _contrast("paper - anti-oracle", paper, _scores(idx[(variant, "anti-oracle")], score), seed)
        )
    for control in CONTROLS:
        if (variant, control) in idx:
            rows.append(_contrast(f"{control} - paper", _scores(idx[(variant, control)], score), paper, seed))
    gen1 = _scores(idx.get((variant, "paper"), {}), score, generation=0)
    rows.append(_contrast("paper - generation 1", paper, gen1, seed))
    rows = [r for r in rows if r.clusters]
    adjusted = holm([r.p for r in rows]) if rows else []
    return [Contrast(**{**asdict(r), "p_holm": p}) for r, p in zip(rows, adjusted, strict=True)]


def noise_floor(
    idx: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]], variant: str, score: str, seed: int = 0
) -> Contrast | None:
    """The paper's policy rerun with other retraining noise (``<variant>-salt1``) minus the paper's policy."""
    salt = idx.get((f"{variant}-salt1", "paper"))
    if not salt:
        return None
    return _contrast(
        "noise floor (salt 1 - paper)", _scores(salt, score), _scores(idx[(variant, "paper")], score), seed
    )


def dose_response(
    idx: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]], variant: str
) -> dict[str, Any]:
    """Per noisy-oracle level: mean admission precision, final test F and AP; Spearman's rho over the levels.

    Every level, and each control beside them (``controls``), is averaged over the same episodes: the
    (dataset, seed) units that every level holds, so that a control run on more datasets (the paper's
    policy on XX-2) is not drawn from other rooms than the levels."""
    from scipy.stats import spearmanr

    noisy = sorted(p for v, p in idx if v == variant and p.startswith(NOISY))
    units = set.intersection(*(set(idx[(variant, p)]) for p in noisy)) if noisy else set()

    def point(policy: str) -> dict[str, Any]:
        rs = [r for u, r in sorted(idx[(variant, policy)].items()) if u in units]
        return {"policy": policy, "episodes": len(rs), "admission_precision": float(np.nanmean([_precision(r) for r in rs])),
                **{s: float(np.mean([_test(r, s) for r in rs])) for s in (SECONDARY_SCORE, PRIMARY_SCORE)}}  # fmt: skip

    levels = sorted(({**point(p), "flip": float(p[len(NOISY) :])} for p in noisy), key=lambda x: x["flip"])
    shared = [c for c in ("paper", *CONTROLS, "anti-oracle") if units & set(idx.get((variant, c), {}))]
    controls = {c: point(c) for c in shared}
    rho: dict[str, float] = {}
    if len(levels) >= 3:
        x = [lv["admission_precision"] for lv in levels]
        for s in (SECONDARY_SCORE, PRIMARY_SCORE):
            rho[s] = float(spearmanr(x, [lv[s] for lv in levels]).statistic)
    return {"levels": levels, "spearman": rho, "controls": controls}


def filter_table(
    idx: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]], variant: str, score: str
) -> list[dict[str, Any]]:
    """Per dataset over its seeds: the paper's policy with the filter and without it, beside the paper's Table 1."""
    on, off = idx.get((variant, "paper"), {}), idx.get((variant, NO_FILTER), {})
    rows = []
    for dataset in PAPER_TABLE1:
        units = sorted(u for u in off if u[0] == dataset and u in on)
        if not units:
            continue
        with_f = float(np.mean([_test(on[u], score) for u in units]))
        without = float(np.mean([_test(off[u], score) for u in units]))
        filtered = [bool(g.get("filtered")) for u in units for g in on[u]["generations"][1:]]
        rows.append({"dataset": dataset, "seeds": len(units), "without": without, "with": with_f,
                     "difference": with_f - without, "filter_trained_share": float(np.mean(filtered)),
                     "paper_without": PAPER_TABLE1[dataset][0], "paper_with": PAPER_TABLE1[dataset][1]})  # fmt: skip
    return rows


def validation_agreement(
    idx: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]], variant: str, score: str
) -> dict[str, float]:
    """Per validation score (first validation drive): Spearman's rho between the final validation score and
    the final test ``score`` across the policies of one episode unit, averaged over the units
    (``agents.benchmark_validation``'s rank agreement)."""
    recs = [r for (v, _), rs in idx.items() if v == variant for r in rs.values()]
    if not recs:
        return {SECONDARY_SCORE: math.nan, PRIMARY_SCORE: math.nan}
    return {
        key: a.rank_rho for (_, key, which), a in zip(SETTINGS, agreement(recs, score)) if which == "first"
    }


def _policy_means(
    idx: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]], variant: str
) -> list[dict[str, Any]]:
    """Per policy, its scores over its own episodes (mean over clusters) and over the ``shared`` ones, the
    (dataset, seed) units every policy of the variant holds, where the policies' means compare."""
    mine = {p: recs for (v, p), recs in sorted(idx.items()) if v == variant}
    shared = set.intersection(*(set(recs) for recs in mine.values())) if mine else set()
    rows = []
    for policy, recs in mine.items():
        clusters = {cluster_of(*u) for u in recs}
        row: dict[str, Any] = {"policy": policy, "episodes": len(recs), "clusters": len(clusters),
                               "shared_episodes": len(shared)}  # fmt: skip
        for s in (PRIMARY_SCORE, SECONDARY_SCORE):
            for key, units in ((s, set(recs)), (f"{s}_shared", shared)):
                per: dict[tuple[str, int], list[float]] = defaultdict(list)
                for u in sorted(units):
                    per[cluster_of(*u)].append(_test(recs[u], s))
                row[key] = float(np.mean([np.mean(x) for x in per.values()])) if per else math.nan
        row["admission_precision"] = float(np.nanmean([_precision(r) for r in recs.values()]))
        rows.append(row)
    return rows


def checks(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """The benchmark issue's bars, each with its measured figure (primary score unless named)."""
    by = {c["name"]: c for c in summary["contrasts"][PRIMARY_SCORE]}
    out = []

    def add(what: str, figure: str, ok: bool | None) -> None:
        out.append({"check": what, "measured": figure, "holds": None if ok is None else bool(ok)})

    def held(c: dict[str, Any]) -> tuple[str, bool | None]:
        # the exact sign-flip p is at least 2 / 2^n, and Holm multiplies the smallest by the family's size:
        # below that floor's reach the bar cannot be met whatever the data, so it is not decided yet
        floor = len(by) * 2.0 ** (1 - c["clusters"])
        if c["p_holm"] >= ALPHA and floor >= ALPHA:
            return (
                f" (not decidable at {c['clusters']} clusters: the smallest Holm p is {min(floor, 1.0):.3f})",
                None,
            )
        return "", c["mean"] >= DISCRIMINATION_MIN and c["p_holm"] < ALPHA

    d = by.get("paper - anti-oracle")
    if d:
        note, ok = held(d)
        add(f"paper - anti-oracle >= {DISCRIMINATION_MIN:g} points, Holm p < {ALPHA}",
            f"{d['mean']:+.1f}, p_holm {d['p_holm']:.4f}{note}", ok)  # fmt: skip
    ctrl = [by[f"{c} - paper"] for c in CONTROLS if f"{c} - paper" in by]
    best = max(ctrl, key=lambda c: c["mean"]) if ctrl else None
    if best:
        note, ok = held(best)
        add(f"best ground-truth control - paper >= {DISCRIMINATION_MIN:g} points, Holm p < {ALPHA}",
            f"{best['name']} {best['mean']:+.1f}, p_holm {best['p_holm']:.4f}{note}", ok)  # fmt: skip
    noise = summary["noise_floor"].get(PRIMARY_SCORE)
    if noise and best:
        add("noise floor's paired sd < half the headroom", f"sd {noise['sd']:.2f} vs {best['mean'] / 2:.2f}",
            noise["sd"] < best["mean"] / 2)  # fmt: skip
    g = by.get("paper - generation 1")
    if g:
        add("paper beats generation 1 on average (adaptation helps)", f"{g['mean']:+.1f}", g["mean"] > 0)
    rho = summary["dose_response"]["spearman"].get(SECONDARY_SCORE)
    if rho is not None:
        # over n levels rho is 1 - 6 sum(d^2) / (n^3 - n): 5 levels with one adjacent swap make exactly 0.9,
        # which scipy returns as 0.8999999999999998
        add(f"dose-response: Spearman rho (test F, admission precision) >= {SPEARMAN_MIN}", f"{rho:.2f}",
            rho >= SPEARMAN_MIN - 1e-9)  # fmt: skip
    f = summary["filter"]
    if f:
        diffs = [r["difference"] for r in f]
        helped = sum(x > 0 for x in diffs)
        add(f"filter helps on >= {FILTER_MIN_DATASETS} of 8 datasets, mean >= +{FILTER_MIN_MEAN:g} (F)",
            f"{helped} of {len(f)}, mean {np.mean(diffs):+.1f}",
            len(f) == 8 and helped >= FILTER_MIN_DATASETS and np.mean(diffs) >= FILTER_MIN_MEAN)  # fmt: skip
    return out


def evaluate(records: Sequence[dict[str, Any]], variant: str = "v1", seed: int = 0) -> dict[str, Any]:
    """Every number of the evaluation, JSON-ready."""
    idx = _index(records)
    if (variant, "paper") not in idx:
        found = sorted({k[0] for k in idx})
        raise ValueError(
            f"no records of the paper's policy under variant {variant!r}; variants: {', '.join(found)}"
        )
    summary: dict[str, Any] = {"variant": variant, "primary_score": PRIMARY_SCORE, "secondary_score": SECONDARY_SCORE,
                               "policies": _policy_means(idx, variant), "contrasts": {}, "noise_floor": {}}  # fmt: skip
    for s in (PRIMARY_SCORE, SECONDARY_SCORE):
        summary["contrasts"][s] = [asdict(c) for c in contrasts(idx, variant, s, seed)]
        nf = noise_floor(idx, variant, s, seed)
        if nf is not None:
            summary["noise_floor"][s] = asdict(nf)
    summary["dose_response"] = dose_response(idx, variant)
    summary["filter"] = filter_table(idx, variant, SECONDARY_SCORE)
    summary["validation_agreement"] = validation_agreement(idx, variant, PRIMARY_SCORE)
    summary["paper_by_group"] = paper_by_group(idx, variant)
    summary["gen1_sha256"] = sorted({r["gen1_sha256"] for r in records if r.get("gen1_sha256")})
    summary["machines"] = machines(records)
    summary["checks"] = checks(summary)
    return summary


_NAMES = {"average_precision": "test pixel AP", "f_score": "test F at 0.5"}


_HOLDS = {True: "yes", False: "no", None: "not yet"}


def _c(x: float, fmt: str = "+.1f") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def table_markdown(summary: dict[str, Any]) -> str:
    """The evaluation as markdown (points; intervals BCa 95 % over clusters)."""
    n = summary["policies"][0]["shared_episodes"] if summary["policies"] else 0
    lines = [f"Variant `{summary['variant']}`; final detector after the last drive; points; a cluster is a room and seed; "
             f"means over clusters, on each policy's episodes and on the {n} episodes (dataset, seed) every policy holds.",
             "", "| policy | episodes | clusters | test AP | test F | test AP, shared | test F, shared | admission precision % |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in summary["policies"]:
        lines.append(f"| {r['policy']} | {r['episodes']} | {r['clusters']} | {r[PRIMARY_SCORE]:.1f} | {r[SECONDARY_SCORE]:.1f} | "
                     f"{_c(r[PRIMARY_SCORE + '_shared'], '.1f')} | {_c(r[SECONDARY_SCORE + '_shared'], '.1f')} | "
                     f"{_c(r['admission_precision'], '.0f')} |")  # fmt: skip
    for s in (PRIMARY_SCORE, SECONDARY_SCORE):
        lines += ["", f"Contrasts on {_NAMES[s]} (Holm over the rows):", "",
                  "| contrast | clusters | mean | 95 % CI | sd | p | Holm p |", "|---|---|---|---|---|---|---|"]  # fmt: skip
        rows = list(summary["contrasts"][s])
        if s in summary["noise_floor"]:
            rows.append({**summary["noise_floor"][s], "p_holm": math.nan})
        for c in rows:
            lines.append(f"| {c['name']} | {c['clusters']} | {_c(c['mean'])} | [{_c(c['ci_low'])}, {_c(c['ci_high'])}] | "
                         f"{_c(c['sd'], '.2f')} | {_c(c['p'], '.4f')} | {_c(c['p_holm'], '.4f')} |")  # fmt: skip
    dose = summary["dose_response"]
    if dose["levels"]:
        lines += ["", "Dose-response (noisy oracle: a share of the oracle's bits flipped; the controls below it on the "
                  "episodes every level holds):", "",
                  "| flipped | episodes | admission precision % | test F | test AP |", "|---|---|---|---|---|"]  # fmt: skip
        for lv in dose["levels"]:
            lines.append(f"| {lv['flip']:g} | {lv['episodes']} | {lv['admission_precision']:.0f} | "
                         f"{lv[SECONDARY_SCORE]:.1f} | {lv[PRIMARY_SCORE]:.1f} |")  # fmt: skip
        for c in dose.get("controls", {}).values():  # on the levels' episodes
            lines.append(f"| {c['policy']} | {c['episodes']} | {_c(c['admission_precision'], '.0f')} | "
                         f"{c[SECONDARY_SCORE]:.1f} | {c[PRIMARY_SCORE]:.1f} |")  # fmt: skip
        if dose["spearman"]:
            lines += ["", "Spearman's rho over the levels' means, against admission precision: "
                      + ", ".join(f"{_NAMES[k]} {v:.2f}" for k, v in dose["spearman"].items())]  # fmt: skip
    if summary["filter"]:
        lines += ["", "The filter under the paper's policy, test F at 0.5 (mean over seeds), beside the paper's Table 1:",
                  "", "| dataset | seeds | without | with | difference | filter trained (% of drives) | paper without | paper with | paper difference |",
                  "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in summary["filter"]:
            lines.append(f"| {r['dataset']} | {r['seeds']} | {r['without']:.1f} | {r['with']:.1f} | {r['difference']:+.1f} | "
                         f"{100 * r['filter_trained_share']:.0f} | {r['paper_without']:.1f} | {r['paper_with']:.1f} | "
                         f"{r['paper_with'] - r['paper_without']:+.1f} |")  # fmt: skip
        mean = {
            k: float(np.mean([r[k] for r in summary["filter"]]))
            for k in ("without", "with", "paper_without", "paper_with")
        }
        lines.append(f"| mean | | {mean['without']:.1f} | {mean['with']:.1f} | {mean['with'] - mean['without']:+.1f} | | "
                     f"{mean['paper_without']:.1f} | {mean['paper_with']:.1f} | {mean['paper_with'] - mean['paper_without']:+.1f} |")  # fmt: skip
    lines += group_lines(summary)
    agree = summary["validation_agreement"]
    if any(not math.isnan(v) for v in agree.values()):
        lines += ["", "Validation against test (Spearman's rho over the policies of one dataset and seed, mean): "
                  + ", ".join(f"validation {'AP' if k == PRIMARY_SCORE else 'F'} {_c(v, '.2f')}" for k, v in agree.items())]  # fmt: skip
    lines += machine_lines(summary)
    if summary["checks"]:
        lines += ["", "| check | measured | holds |", "|---|---|---|"]
        lines += [f"| {c['check']} | {c['measured']} | {_HOLDS[c['holds']]} |" for c in summary["checks"]]
    return "\n".join(lines) + "\n"


def write(summary: dict[str, Any], records: Sequence[dict[str, Any]], to: Path, command: str) -> list[Path]:
    """``table.md``, ``summary.json``, ``readme.md`` and the figures into ``to``; their paths."""
    from agents.benchmark_plots import dose_figure, filter_figure, generations_figure
    from agents.benchmark_readme import readme_markdown

    to.mkdir(parents=True, exist_ok=True)
    paths = [to / "table.md", to / "summary.json", to / "readme.md"]
    paths[0].write_text(table_markdown(summary))
    paths[1].write_text(json.dumps(summary, indent=1, allow_nan=True))
    paths[2].write_text(readme_markdown(summary))
    v = summary["variant"]
    shown = [
        r
        for r in records
        if r["variant"] == v and r["policy"] in ("paper", "oracle", "oracle-touch", "anti-oracle")
    ]
    per_policy: dict[str, set[tuple[str, int]]] = defaultdict(set)
    for r in shown:
        per_policy[r["policy"]].add((r["dataset"], int(r["seed"])))
    common = set.intersection(*per_policy.values()) if per_policy else set()
    # every line over the same episodes (the units every policy shown holds), so generation 1 coincides
    paths.append(generations_figure([r for r in shown if (r["dataset"], int(r["seed"])) in common],
                                    to / "generations.png", command))  # fmt: skip
    paths.append(dose_figure(summary, to / "dose_response.png", command))
    if summary["filter"]:
        paths.append(filter_figure(summary["filter"], to / "filter.png", command))
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.benchmark", description=__doc__.split("\n")[0])
    p.add_argument("folder", type=Path, help="holds records/ (python -m lcd.experiments.protocol's)")
    p.add_argument("--to", type=Path, default=None, help="write the outputs here (default: FOLDER)")
    p.add_argument(
        "--variant", default="v1", help="the retraining variant evaluated (its noise floor: VARIANT-salt1)"
    )
    args = p.parse_args(argv)
    try:
        records = read_protocol_records(args.folder)
        summary = evaluate(records, args.variant)
    except (OSError, ValueError) as exc:  # a runtime failure (1); argparse's usage errors are 2
        print(f"agents.benchmark: error: {exc}", file=sys.stderr)
        return 1
    command = " ".join(["python -m agents.benchmark", *(sys.argv[1:] if argv is None else argv)])
    paths = write(summary, records, args.to or args.folder, command)
    print(paths[0].read_text(), end="")
    print("written: " + ", ".join(str(x) for x in paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
