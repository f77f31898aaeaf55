"""Remake a comparison's table, summary and plots from its episode records alone: runs nothing.

``python -m agents.evaluation.report OUT [MORE ...]`` reads every ``OUT/episodes/<agent>/<dataset>/seed<k>.json``
that ``lcd compare`` wrote (any lcd version: a record needs only agent,
dataset, seed and its test scores), and those of further folders (e.g. the
benchmark's control episodes, :mod:`agents.evaluation.imported`; one episode
in two folders is an error), summarises them (:func:`agents.evaluation.compare.summarise`)
and writes ``table.md``, ``summary.json``, ``episodes.json``, ``episodes.csv``
and the plots next to them, or under ``--to``. Neither the env nor a
generation-1 cache is needed, nor the flags the comparison ran with.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agents.evaluation.compare import summarise, write_outputs
from agents.evaluation.stats import cluster_of

__all__ = ["main", "read_records", "report"]


def _dataset_order(dataset: str) -> tuple[int, str]:
    from lcd.experiments.datasets import ALL_DATASETS

    return (ALL_DATASETS.index(dataset), "") if dataset in ALL_DATASETS else (len(ALL_DATASETS), dataset)


def _folder_records(out: Path) -> list[tuple[Path, dict[str, Any]]]:
    root = Path(out) / "episodes"
    paths = sorted(root.glob("*/*/seed*.json"))
    if not paths:
        raise ValueError(
            f"no episode records under {root} (expected episodes/<agent>/<dataset>/seed<k>.json)"
        )
    records = []
    for path in paths:
        try:
            rec = json.loads(path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a readable episode record ({exc})") from None
        missing = [k for k in ("agent", "dataset", "seed", "test") if k not in rec]
        if missing:
            raise ValueError(f"{path}: not an episode record (no {', '.join(missing)})")
        records.append((path, rec))
    return records


def _check_generation1(
    rec: dict[str, Any], path: Path, gen1: dict[tuple[str, int], tuple[str, Path]]
) -> None:
    """Every episode of one room and seed names one generation-1 detector (where its record names one)."""
    initial = rec.get("initial") or {}
    digest = initial.get("gen1_sha256")
    if not digest:
        return
    room = (initial.get("workspace") or rec["dataset"], int(rec["seed"]))
    first = gen1.setdefault(room, (digest, path))
    if first[0] != digest:
        raise ValueError(
            f"{path} and {first[1]} ran on different generation-1 detectors of {room[0]}, seed {room[1]} "
            f"({digest[:12]} against {first[0][:12]}): the episodes of one room and seed must share it "
            "(were they run on another CPU kind or at other torch threads?)"
        )


def _check_machine(
    rec: dict[str, Any], path: Path, machines: dict[tuple[str, int], tuple[Any, Path]]
) -> None:
    """Every episode of one room and seed ran on one machine (``provenance["machine"]``, None for a record
    older than the field): generation 1 can agree across machines while the episodes after it do not."""
    machine = (rec.get("provenance") or {}).get("machine")
    room = cluster_of(str(rec["dataset"]), int(rec["seed"]))
    first = machines.setdefault(room, (machine, path))
    if first[0] != machine:
        what = (
            "one names no machine"
            if first[0] is None or machine is None
            else (
                "they differ in "
                + ", ".join(sorted(k for k in {*first[0], *machine} if first[0].get(k) != machine.get(k)))
            )
        )
        raise ValueError(
            f"{path} and {first[1]} ran on different machines ({what}): the episodes of room {room[0]}, seed "
            f"{room[1]} are paired on one machine; run them together (imported controls included)"
        )


def _env_settings(rec: dict[str, Any]) -> dict[str, Any] | None:
    """The env an episode record ran: its id's registered kwargs with the record's own on top (the cache
    folder aside; the noise floor's retraining-seed salt taken off), None for a record without provenance."""
    import gymnasium as gym

    import lcd_env  # noqa: F401  (registers the ids)
    from agents.baselines import NOISE_FLOOR_SALT

    env = (rec.get("provenance") or {}).get("env")
    if env is None:
        return None
    env_id = env.get("id", "LCD-v0")
    try:
        registered = dict(gym.spec(env_id).kwargs)
    except gym.error.Error:
        raise ValueError(f"unknown env id {env_id!r}") from None
    own = {k: v for k, v in env.items() if k not in ("id", "cache_dir")}
    lifelong = {**(registered.pop("lifelong", None) or {}), **(own.pop("lifelong", None) or {})}
    if rec.get("agent") == "noise-floor":
        lifelong["retrain_seed"] = lifelong.get("retrain_seed", 0) - NOISE_FLOOR_SALT
    if lifelong.get("retrain_seed") == 0:
        del lifelong["retrain_seed"]
    return {**registered, **own, "lifelong": lifelong}


def _check_env(rec: dict[str, Any], path: Path, first: list[tuple[dict[str, Any], Path]]) -> None:
    """ValueError when ``rec`` ran another env than the first record with provenance (``first``)."""
    settings = _env_settings(rec)
    if settings is None:
        return  # written by an older lcd: nothing to compare (lcd compare warns when it reads one)
    if not first:
        first.append((settings, path))
        return
    want, where = first[0]
    if settings != want:
        keys = sorted(k for k in set(want) | set(settings) if want.get(k) != settings.get(k))
        diff = "; ".join(f"{k}: {settings.get(k)!r} against {want.get(k)!r}" for k in keys)
        raise ValueError(
            f"{path} and {where} ran different envs ({diff}): a comparison pairs episodes of one env"
        )


def read_records(
    out: Path | Sequence[Path], reference: str = "paper", agents: Sequence[str] | None = None
) -> list[dict[str, Any]]:
    """The episode records under ``out/episodes`` (each folder's, for several): ``reference`` first, then
    by agent, dataset (paper order), seed.

    ``agents`` keeps only those agents, in that order (a name without records is an error); one
    (agent, dataset, seed) in two folders is an error naming both files, and so are two episodes of one
    room and seed (a cluster) that name different generation-1 detectors (``initial.gen1_sha256``) or
    different machines (``provenance.machine``), and
    two records whose provenance names different env settings (the noise floor's own retraining seed aside).
    """
    folders = [Path(out)] if isinstance(out, (str, Path)) else [Path(o) for o in out]
    if not folders:
        raise ValueError("no comparison folder given")
    seen: dict[tuple[str, str, int], Path] = {}
    gen1: dict[tuple[str, int], tuple[str, Path]] = {}
    env: list[tuple[dict[str, Any], Path]] = []
    machines: dict[tuple[str, int], tuple[Any, Path]] = {}
    records = []
    for folder in folders:
        for path, rec in _folder_records(folder):
            key = (rec["agent"], rec["dataset"], int(rec["seed"]))
            if key in seen:
                raise ValueError(
                    f"{path} and {seen[key]} are both {key[0]}'s episode of {key[1]}, seed {key[2]}"
                )
            seen[key] = path
            _check_generation1(rec, path, gen1)
            _check_machine(rec, path, machines)
            _check_env(rec, path, env)
            records.append(rec)
    root = folders[0] / "episodes" if len(folders) == 1 else ", ".join(str(f / "episodes") for f in folders)
    found = list(dict.fromkeys(r["agent"] for r in records))
    if agents is not None:
        unknown = [a for a in agents if a not in found]
        if unknown:
            raise ValueError(
                f"no records of agent(s) {', '.join(unknown)} under {root}; found: {', '.join(found)}"
            )
        order = list(agents)
    else:
        order = ([reference] if reference in found else []) + sorted(a for a in found if a != reference)
    rank = {a: i for i, a in enumerate(order)}
    kept = [r for r in records if r["agent"] in rank]
    return sorted(kept, key=lambda r: (rank[r["agent"]], _dataset_order(r["dataset"]), int(r["seed"])))


def report(
    out: Path | Sequence[Path],
    to: Path | None = None,
    reference: str = "paper",
    score: str | None = None,
    agents: Sequence[str] | None = None,
    control: str | None = None,
) -> dict[str, Path]:
    """Summarise the records under ``out`` (one folder or several) and write the outputs to ``to``
    (default ``out``, the first folder); their paths.

    ``score`` defaults to the records' protocol's (F at v0, pixel AP at v1);
    ``control`` adds the gap share (:mod:`agents.evaluation.learned`).
    """
    records = read_records(out, reference, agents)
    summary = summarise(records, reference=reference, score=score, control=control)
    first = Path(out) if isinstance(out, (str, Path)) else Path(out[0])
    return write_outputs(records, summary, Path(to or first))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m agents.evaluation.report",
        description="Remake table.md, summary.json, episodes.csv/json and the plots of an `lcd compare` "
        "folder from its episode records (runs no episode).",
    )
    p.add_argument("out", type=Path, nargs="+",
                   help="the comparison folder (holds episodes/); more folders add their episodes")  # fmt: skip
    p.add_argument("--to", type=Path, default=None, help="write the outputs here instead of the first OUT")
    p.add_argument("--reference", default="paper", help="the agent every other is paired against")
    p.add_argument(
        "--score",
        default=None,
        help="the test score tabulated and tested (a key of 'test'; default: "
        "f_score for LCD-v0 records, the paper's; average_precision for LCD-v1's, the benchmark's primary)",
    )
    p.add_argument("--agents", default=None, help="comma-separated agents to keep, in table order")
    p.add_argument(
        "--control",
        default=None,
        metavar="NAME",
        help="an agent other than the reference (e.g. oracle-touch): add the share of its gap over the "
        "reference that each learned agent (the control aside) closes",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.control is not None and args.control == args.reference:  # a usage error (2), as lcd compare's
        parser.error(
            f"--control {args.control!r} is the reference (--reference {args.reference!r}): the gap share is "
            "the control's gain over the reference; name another agent (e.g. oracle-touch)"
        )
    agents = [a.strip() for a in args.agents.split(",") if a.strip()] if args.agents else None
    try:
        files = report(args.out, args.to, args.reference, args.score, agents, args.control)
    except (OSError, ValueError) as exc:  # a runtime failure (1); argparse's usage errors are 2
        print(f"agents.evaluation.report: error: {exc}", file=sys.stderr)
        return 1
    print(files["table"].read_text(), end="")
    print(f"written under {files['table'].parent}: table.md, summary.json, episodes.csv, bars.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
