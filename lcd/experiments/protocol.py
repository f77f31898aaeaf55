"""Which retraining protocol lets admission decide the outcome: episodes of several drives, side by side.

Each episode is a :class:`~lcd.lifelong.LifelongRun` over one dataset and
seed: generation 1, then one generation per drive (the retraining drive and
``drives - 1`` fresh placements of the same group), scored every generation
on the validation drive, the test drive (the other group) and a held-out
placement of the learnt group, at the fixed threshold and by pixel average
precision. A *variant* is a named set of ``LifelongConfig`` overrides
(``protocol=v1`` stands for the lifelong benchmark's, ``PROTOCOL_OVERRIDES``);
a *policy* is one of ``POLICIES``. Records::

    OUT/records/<dataset>_seed<k>_<variant>_<policy>[_val<n>].json   one episode (resumable: skipped when present)

``--validation-drives N`` (N > 1) scores every generation on N validation drives, pooled
(``validation``) and each alone (``validation_each``), for measuring which validation setting
agrees best with the test score (``python -m lcd.experiments.validation_agreement``).

Run::

    python -m lcd.experiments.protocol OUT --datasets LR-1,CR-1 --seeds 0 --drives 5 \\
        --variant 'bal=rejected=negative,sampling=balanced,kb_share=0.8' --jobs 2

``--summary`` prints a table of the final generation over the records in OUT.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from lcd.experiments.datasets import parse_datasets
from lcd.experiments.harness import ProcessPool, RecordStore
from lcd.lifelong import (
    FIXED_POLICIES,
    RENAMED,
    AdmissionPolicy,
    LifelongRun,
    anti_oracle_policy,
    current_name,
    lifelong_config,
    noisy_oracle_policy,
    oracle_policy,
    renamed_note,
    touch_oracle_policy,
)
from lcd.lifelong.config import PROTOCOL_OVERRIDES
from lcd.machine import machine

POLICIES = (
    "paper",
    "paper-no-filter",
    "oracle",
    "oracle-touch",
    "anti-oracle",
    "generic-only",  # was "none" (lcd.lifelong.RENAMED): old records are read under the new name
    "noisy-oracle:P",
)  # P: the share of bits flipped
DEFAULT_VARIANTS: dict[str, dict[str, Any]] = {
    "v0": {},
    "negative": {"rejected": "negative"},
    "balanced": {"rejected": "negative", "sampling": "balanced", "kb_share": 0.8},
}


@dataclass(frozen=True)
class Episode:
    """One (dataset, seed, variant, policy) of the measurement."""

    kind: str
    group: int
    seed: int
    variant: str
    overrides: tuple[tuple[str, Any], ...]
    policy: str
    drives: int
    preset: str
    validation_drives: int = 1

    @property
    def name(self) -> str:
        from lcd.experiments.datasets import dataset_name

        val = f"_val{self.validation_drives}" if self.validation_drives > 1 else ""
        return f"{dataset_name(self.kind, self.group)}_seed{self.seed}_{self.variant}_{self.policy}{val}"


def _policy(name: str, run: LifelongRun) -> AdmissionPolicy:
    if name in FIXED_POLICIES:
        return FIXED_POLICIES[name]
    if name == "oracle":
        return oracle_policy(run.truth)
    if name == "anti-oracle":
        return anti_oracle_policy(run.truth)
    if name == "oracle-touch":
        return touch_oracle_policy(run.truth)
    if name.startswith("noisy-oracle:"):
        return noisy_oracle_policy(run.truth, float(name.partition(":")[2]), run.seed)
    raise ValueError(f"unknown policy {name!r}")


def _check_policy(name: str) -> None:
    if name.startswith("noisy-oracle:"):
        try:
            noisy_oracle_policy(lambda obs: [], float(name.partition(":")[2]), 0)
        except ValueError as exc:
            raise ValueError(f"policy {name!r}: {exc}") from None
    elif name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; valid: {', '.join(POLICIES)}")


def _command() -> str:
    return " ".join(["python -m lcd.experiments.protocol", *sys.argv[1:]])


def _commit() -> str:
    """HEAD, with "+dirty" when lcd/ differs from it (what the workers import is then not the commit)."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "lcd"], capture_output=True, text=True,
                               check=True)  # fmt: skip
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def episode_record(ep: Episode, out: Path, cache: str | None, commit: str = "unknown") -> dict[str, Any]:
    """Run (or resume) one episode in ``out/runs/<name>``; its record.

    ``commit``: the code's commit when the measurement started (workers import it then).
    """
    import torch

    from lcd.detect.checkpoint import load_checkpoint, state_digest
    from lcd.sim import Workspace

    torch.set_num_threads(1)
    start = time.time()
    cfg = lifelong_config(ep.preset, **dict(ep.overrides))
    with Workspace(ep.kind, seed=ep.seed, preset=ep.preset) as ws:
        ds = ws.dataset(ep.group, extra_rounds=ep.drives - 1, seen_test=True,
                        validation_drives=ep.validation_drives)  # fmt: skip
    run_dir = out / "runs" / ep.name
    with LifelongRun(run_dir, ds, cfg, seed=ep.seed, cache_dir=cache) as run:
        results = run.run(_policy(ep.policy, run))
        gens = [r.to_json() for r in results]
        gen1, _, _ = load_checkpoint(run.checkpoint_path(1))
        gen1_digest = state_digest(gen1.state_dict())
    record = {
        "episode": ep.name,
        "dataset": ds.name,
        "workspace": ep.kind,
        "seed": ep.seed,
        "variant": ep.variant,
        "policy": ep.policy,
        "drives": ep.drives,
        "preset": ep.preset,
        **({"validation_drives": ep.validation_drives} if ep.validation_drives > 1 else {}),
        "lifelong": cfg.to_dict(),
        "generations": gens,
        "gen1_sha256": gen1_digest,
        "seconds": round(time.time() - start, 1),
        "commit": commit,
        "command": _command(),
        "machine": machine(),
    }
    return record


def run_episode(ep: Episode, out: Path, cache: str | None, commit: str = "unknown") -> dict[str, Any]:
    """Run (or resume) one episode and write its record (``out/records/<name>.json``); returns the record."""
    return _store(out).write(ep, episode_record(ep, out, cache, commit))


def _store(out: Path) -> RecordStore[Episode]:
    """The records of ``out``: one an episode, found under its name or the one its policy had (``RENAMED``)."""

    def path(ep: Episode) -> Path:
        return out / "records" / f"{ep.name}.json"

    def aliases(ep: Episode) -> list[Path]:
        return [path(replace(ep, policy=old)) for old, new in RENAMED.items() if new == ep.policy]

    return RecordStore(path, aliases=aliases, noun="episode")


def _parse_variant(spec: str) -> tuple[str, dict[str, Any]]:
    """``name=key=value,key=value`` (values parsed as JSON where they parse, else strings);
    ``protocol=v1`` adds that protocol's overrides (later keys override them)."""
    name, sep, rest = spec.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"variant {spec!r}: expected NAME=key=value,...")
    overrides: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, sep, value = item.partition("=")
        if not sep:
            raise argparse.ArgumentTypeError(f"variant {spec!r}: {item!r} is not key=value")
        if key == "protocol":
            if value not in PROTOCOL_OVERRIDES:
                raise argparse.ArgumentTypeError(
                    f"variant {spec!r}: unknown protocol {value!r}; valid: {', '.join(PROTOCOL_OVERRIDES)}"
                )
            overrides.update(PROTOCOL_OVERRIDES[value])
            continue
        try:
            overrides[key] = json.loads(value)
        except json.JSONDecodeError:
            overrides[key] = value
    return name, overrides


def load_records(out: Path) -> list[dict[str, Any]]:
    """The records in ``out``, each policy under its current name (``none`` is ``generic-only``)."""
    recs = [json.loads(path.read_text()) for path in sorted((out / "records").glob("*.json"))]
    return [{**r, "policy": current_name(r["policy"])} for r in recs]


def check_one_machine(out: Path, todo: Sequence[Episode]) -> None:
    """``ValueError`` when an episode to run joins a cluster (room and seed) whose records in ``out`` ran on
    another machine (:func:`lcd.machine.machine`; a record older than the field names none): a cluster's
    episodes are paired on one machine, whose bits the episodes after generation 1 depend on."""
    here = machine()
    rooms = {(ep.kind, ep.seed) for ep in todo}
    for path in sorted((out / "records").glob("*.json")) if rooms else []:
        rec = json.loads(path.read_text())
        if (rec.get("workspace"), rec.get("seed")) in rooms and rec.get("machine") != here:
            other = rec.get("machine")
            what = (
                "names no machine (written before records named theirs)"
                if other is None
                else (
                    "ran on "
                    + ", ".join(f"{k} {other.get(k)!r}" for k in sorted(here) if other.get(k) != here[k])
                )
            )
            raise ValueError(
                f"{path} (room {rec['workspace']}, seed {rec['seed']}) {what}, not this machine's; a cluster's "
                "episodes run whole on one machine: finish it there, or move its records away to rerun it here"
            )


def _done(out: Path, ep: Episode) -> bool:
    """Whether ``ep``'s record exists, under its name or the one its policy had before (``RENAMED``)."""
    return _store(out).find(ep) is not None


def summary(out: Path) -> str:
    """A markdown table of the final generation: test F / AP, seen F / AP per (variant, policy)."""
    rows: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for rec in load_records(out):
        rows.setdefault((rec["variant"], rec["policy"]), []).append(rec)
    lines = [
        "| variant | policy | n | test F | test AP | seen F | seen AP | admitted real % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (variant, policy), recs in sorted(rows.items()):
        last = [r["generations"][-1] for r in recs]

        def mean(key: str, score: str, last: list[dict[str, Any]] = last) -> float:
            vals = [g[key][score] for g in last if g.get(key)]
            return 100.0 * float(np.mean(vals)) if vals else float("nan")

        real = [
            g["admitted_real"] for r in recs for g in r["generations"][1:] if g["admitted_real"] is not None
        ]
        lines.append(
            f"| {variant} | {policy} | {len(recs)} | {mean('test', 'f_score'):.1f} | "
            f"{mean('test', 'average_precision'):.1f} | {mean('test_seen', 'f_score'):.1f} | "
            f"{mean('test_seen', 'average_precision'):.1f} | {100 * np.mean(real) if real else float('nan'):.0f} |"
        )
    return "\n".join(lines)


def _final(rec: dict[str, Any], score: str, generation: int = -1) -> float:
    return 100.0 * float(rec["generations"][generation]["test"][score])


def _paired(recs: dict[Any, dict[str, Any]], units: list[Any], variant: str, policy: str, base: str,
            score: str) -> str:  # fmt: skip
    """``variant / policy`` minus ``base / paper`` over the units both hold: mean (per unit)."""
    d = [_final(recs[(*u, variant, policy)], score) - _final(recs[(*u, base, "paper")], score)
         for u in units if (*u, variant, policy) in recs]  # fmt: skip
    return "-" if not d else f"{np.mean(d):+.1f} ({', '.join(f'{x:+.1f}' for x in d)})"


def contrasts(out: Path, score: str = "average_precision") -> str:
    """Per variant, paired over datasets: the paper's policy against generation 1, the anti-oracle,
    each ground-truth control and its noise floor (variant ``<name>-salt1``, the paper's policy)."""
    recs = {(r["dataset"], r["seed"], r["variant"], r["policy"]): r for r in load_records(out)}
    variants = sorted({k[2] for k in recs if not k[2].endswith("-salt1")})
    lines = ["| variant | datasets | paper | paper - gen. 1 | paper - anti-oracle | oracle - paper | "
             "oracle-touch - paper | noise floor - paper |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for v in variants:
        units = sorted({(k[0], k[1]) for k in recs if k[2] == v and k[3] == "paper"})
        paper = [recs[(*u, v, "paper")] for u in units]
        gen1 = [_final(r, score) - _final(r, score, 0) for r in paper]
        cells = [_negate(_paired(recs, units, v, "anti-oracle", v, score)),
                 _paired(recs, units, v, "oracle", v, score), _paired(recs, units, v, "oracle-touch", v, score),
                 _paired(recs, units, v + "-salt1", "paper", v, score)]  # fmt: skip
        lines.append(
            f"| {v} | {len(units)} | {np.mean([_final(r, score) for r in paper]):.1f} | "
            f"{np.mean(gen1):+.1f} ({', '.join(f'{x:+.1f}' for x in gen1)}) | {' | '.join(cells)} |"
        )
    return "\n".join(lines)


def _negate(cell: str) -> str:
    """``anti - paper`` as ``paper - anti`` (the same cell with every sign flipped)."""
    if cell == "-":
        return cell
    return cell.translate(str.maketrans("+-", "-+"))


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m lcd.experiments.protocol", description=__doc__.split("\n")[0])
    p.add_argument("out", type=Path)
    p.add_argument("--datasets", default="LR-1")
    p.add_argument("--seeds", default="0")
    p.add_argument("--drives", type=int, default=5)
    p.add_argument("--policies", default="paper,oracle,anti-oracle")
    p.add_argument(
        "--variant",
        action="append",
        type=_parse_variant,
        default=None,
        help="NAME=key=value,... LifelongConfig overrides (repeatable; default: v0, negative, balanced)",
    )
    p.add_argument("--preset", default="quick")
    p.add_argument("--validation-drives", type=int, default=1,
                   help="validation drives scored every generation, pooled and each alone (default 1)")  # fmt: skip
    p.add_argument("--cache", default="runs/cache")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--summary", action="store_true", help="print the table of the records in OUT and exit")
    p.add_argument(
        "--figures", type=Path, default=None, help="draw the records' figures into this folder and exit"
    )
    p.add_argument("--figure-variants", default=None,
                   help="comma-separated variants the figures show (default: all); --policies picks the policies")  # fmt: skip
    return p


def main(argv: Sequence[str] | None = None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    if args.summary:
        print(summary(args.out))
        print()
        print(contrasts(args.out))
        return 0
    if args.figures is not None:
        from lcd.experiments.protocol_plots import draw_figures

        keep = None if args.figure_variants is None else set(args.figure_variants.split(","))
        recs = [r for r in load_records(args.out) if (keep is None or r["variant"] in keep)
                and r["policy"] in map(current_name, args.policies.split(","))]  # fmt: skip
        for path in draw_figures(recs, args.figures, _command()):
            print(path)
        return 0
    if args.validation_drives < 1:
        p.error(f"--validation-drives must be >= 1, got {args.validation_drives}")
    if note := renamed_note(args.policies.split(",")):
        print(f"--policies: {note}", file=sys.stderr)
    policies = [current_name(n) for n in args.policies.split(",")]
    for name in policies:
        try:
            _check_policy(name)
        except ValueError as exc:
            p.error(str(exc))
    variants = dict(args.variant) if args.variant else DEFAULT_VARIANTS
    for name, ov in variants.items():  # a bad override fails here, before any work
        try:
            lifelong_config(args.preset, **ov)
        except ValueError as exc:
            p.error(f"variant {name!r}: {exc}")
    eps = [Episode(kind, group, int(s), v, tuple(sorted(ov.items())), pol, args.drives, args.preset,
                   args.validation_drives)
           for kind, group in parse_datasets(args.datasets) for s in args.seeds.split(",")
           for v, ov in variants.items() for pol in policies]  # fmt: skip
    store = _store(args.out)
    todo = store.split(eps)[1]
    try:
        check_one_machine(args.out, todo)
    except ValueError as exc:
        p.error(str(exc))
    print(f"{len(eps)} episodes, {len(todo)} to run", flush=True)
    work = partial(episode_record, out=args.out, cache=args.cache, commit=_commit())
    for _, rec in store.run(todo, work, ProcessPool(args.jobs, "spawn")):  # each record written as it ends
        last = rec["generations"][-1]
        print(f"{rec['episode']}: test F {100 * last['test']['f_score']:.1f} "
              f"AP {100 * last['test']['average_precision']:.1f} ({rec['seconds']:.0f} s)", flush=True)  # fmt: skip
    print(summary(args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
