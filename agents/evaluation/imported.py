"""The benchmark's control episodes as ``lcd compare`` records, so learned agents are compared without rerunning them.

``lcd.experiments.protocol`` (the benchmark's measurement tool) and the env both drive one
:class:`~lcd.lifelong.LifelongRun` with the same dataset, config and seed, so a fixed policy's protocol
record holds the very episode ``lcd compare`` would play (its scores as fractions, the env's in points;
``tests/agents/evaluation/test_imported.py`` checks the two against each other). This module writes
such records as ``OUT/episodes/<agent>/<dataset>/seed<k>.json``, which
``python -m agents.evaluation.report`` reads beside a comparison's own folder::

    python -m agents.evaluation.imported results/benchmark/eval-v2 runs/controls-v2 --env-id LCD-v2 \\
        --agent oracle-touch=v2:oracle-touch --agent anti-oracle=v2:anti-oracle --agent noise-floor=v2-salt1:paper

Each record's settings must be the env id's (its preset, its drives as the id's rounds, its
``lifelong`` config the id's but for the overrides it names, which land in the provenance's
``env.lifelong``), else it is refused with the setting named. The imported steps carry no admission
counts against ground truth (the protocol does not record them), so the admissions table leaves them out.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from lcd.atomic import write_text_atomic

__all__ = ["import_records", "main", "parse_agent", "protocol_episode"]

_SCORES = ("precision", "recall", "f_score", "average_precision")


def _points(scores: Mapping[str, float], prefix: str = "") -> dict[str, float]:
    return {f"{prefix}{k}": 100.0 * float(scores[k]) for k in _SCORES if k in scores}


def _id_settings(env_id: str) -> tuple[str, int, dict[str, Any]]:
    """(preset, rounds, the full lifelong config as a dict: its protocol's and its own overrides) of a
    registered lifelong id."""
    import gymnasium as gym

    import lcd_env  # noqa: F401  (registers the ids)
    from lcd.lifelong import lifelong_config
    from lcd_env.settings import PROTOCOLS

    try:
        kwargs = gym.spec(env_id).kwargs
    except gym.error.Error:
        raise ValueError(f"unknown env id {env_id!r}") from None
    if kwargs.get("protocol", "v0") == "v0":
        raise ValueError(
            f"{env_id} runs the paper's one-drive protocol; protocol records are of the lifelong ids"
        )
    cfg = lifelong_config(kwargs["preset"], **{**PROTOCOLS[kwargs["protocol"]], **kwargs.get("lifelong", {})})
    return kwargs["preset"], int(kwargs["rounds"]), asdict(cfg)


def protocol_episode(record: Mapping[str, Any], agent: str, env_id: str, source: str = "") -> dict[str, Any]:
    """One protocol record as the episode record ``lcd compare`` writes for ``agent`` on ``env_id``.

    Raises ValueError naming the first setting in which the record is not an episode of ``env_id``.
    """
    preset, rounds, base = _id_settings(env_id)
    name = record.get("episode", source or "record")
    if record.get("preset") != preset:
        raise ValueError(f"{name}: preset {record.get('preset')!r}, {env_id}'s is {preset!r}")
    if record.get("drives") != rounds:
        raise ValueError(f"{name}: {record.get('drives')} drives, {env_id} learns from {rounds}")
    from lcd.lifelong import lifelong_config

    try:
        mine = asdict(lifelong_config(preset, **{k: v for k, v in (record.get("lifelong") or {}).items()
                                                 if k != "preset"}))  # fmt: skip
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: its lifelong config is not {env_id}'s: {exc}") from None
    overrides = {k: v for k, v in mine.items() if base[k] != v}
    gens = record["generations"]
    if len(gens) != rounds + 1:
        raise ValueError(f"{name}: {len(gens)} generations, an episode of {env_id} has {rounds + 1}")
    initial = {"dataset": record["dataset"], "workspace": record["workspace"], "seed": record["seed"],
               "generation": 1, "round": None, "gen1_sha256": record["gen1_sha256"],
               **_points(gens[0]["validation"])}  # fmt: skip
    steps = []
    for gen in gens[1:]:
        step = {**_points(gen["validation"]), "generation": gen["generation"], "round": gen["round_name"],
                "admitted": gen["admitted"], "admitted_real": gen["admitted_real"], "filtered": gen["filtered"],
                "generic_kept": gen["generic_kept"], "candidates": gen["candidates"], "dataset": record["dataset"],
                "workspace": record["workspace"], "seed": record["seed"]}  # fmt: skip
        steps.append(step)
    final = gens[-1]
    steps[-1].update({**_points(final["test"], "test_"), **_points(final["test_seen"], "test_seen_")})
    test = {**_points(final["test"]), **_points(final["test_seen"], "seen_")}
    env = {"id": env_id, "rounds": rounds, **({"lifelong": overrides} if overrides else {})}
    digest = hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()
    imported = {"from": source or name, "sha256": digest, "variant": record.get("variant"),
                "policy": record.get("policy"), "commit": record.get("commit"), "command": record.get("command")}  # fmt: skip
    return {"agent": agent, "seed": int(record["seed"]), "dataset": record["dataset"], "initial": initial,
            "steps": steps, "return": steps[-1]["f_score"] - initial["f_score"], "test": test,
            "provenance": {"env": env, "imported": imported,
                           **({"machine": record["machine"]} if record.get("machine") else {})}}  # fmt: skip


def parse_agent(spec: str) -> tuple[str, str, str]:
    """``NAME=VARIANT:POLICY`` as (name, variant, policy)."""
    name, sep, rest = spec.partition("=")
    variant, sep2, policy = rest.partition(":")
    if not (sep and sep2 and name and variant and policy):
        raise ValueError(f"--agent {spec!r}: expected NAME=VARIANT:POLICY (e.g. noise-floor=v2-salt1:paper)")
    return name, variant, policy


def import_records(
    records_dir: Path, out: Path, agents: Sequence[tuple[str, str, str]], env_id: str
) -> list[Path]:
    """Write every record of ``records_dir/records`` whose (variant, policy) ``agents`` names; the paths.

    An existing file with other content is an error (nothing is overwritten); an agent that matches no
    record is an error.
    """
    from agents.benchmark_records import read_protocol_records
    from agents.evaluation.compare import EpisodeSpec

    records = read_protocol_records(Path(records_dir))
    written: list[Path] = []
    for name, variant, policy in agents:
        mine = [r for r in records if r["variant"] == variant and r["policy"] == policy]
        if not mine:
            raise ValueError(
                f"no record of variant {variant!r} and policy {policy!r} under {records_dir}/records"
            )
        for rec in mine:
            episode = protocol_episode(rec, name, env_id, source=f"{rec['episode']}.json")
            path = EpisodeSpec(name, rec["dataset"], int(rec["seed"])).path(Path(out))
            text = json.dumps(episode, indent=1, sort_keys=True) + "\n"
            if path.exists() and path.read_text() != text:
                raise ValueError(f"{path} exists with other content; remove it to import again")
            path.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(path, text)
            written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.evaluation.imported", description=__doc__.split("\n")[0]
    )
    p.add_argument("records", type=Path, help="a protocol measurement's folder (holds records/*.json)")
    p.add_argument("out", type=Path, help="where episodes/<agent>/<dataset>/seed<k>.json are written")
    p.add_argument(
        "--env-id", required=True, help="the lifelong id the records are episodes of (e.g. LCD-v2)"
    )
    p.add_argument("--agent", action="append", required=True, metavar="NAME=VARIANT:POLICY",
                   help="import the records of VARIANT and POLICY as agent NAME (repeatable)")  # fmt: skip
    args = p.parse_args(argv)
    try:
        agents = [parse_agent(s) for s in args.agent]
        paths = import_records(args.records, args.out, agents, args.env_id)
    except (OSError, ValueError) as exc:
        print(f"agents.evaluation.imported: error: {exc}", file=sys.stderr)
        return 1
    print(f"{len(paths)} episode records under {args.out / 'episodes'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
