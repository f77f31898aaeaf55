"""The machines a set of episode records ran on, each with its clusters, and their lines in a table."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any

from agents.evaluation.stats import cluster_of

__all__ = ["machine_lines", "machines", "provenance_machine"]


def provenance_machine(record: dict[str, Any]) -> Any:
    """An ``lcd compare`` record's machine (``provenance["machine"]``; None in records older than the field)."""
    return (record.get("provenance") or {}).get("machine")


def _cluster(record: dict[str, Any]) -> str:
    try:
        code, seed = cluster_of(str(record["dataset"]), int(record["seed"]))
    except ValueError:  # a folder dataset: its own name
        code, seed = str(record["dataset"]), int(record["seed"])
    return f"{code} seed {seed}"


def machines(
    records: Sequence[dict[str, Any]],
    machine_of: Callable[[dict[str, Any]], Any] = lambda r: r.get("machine"),
) -> list[dict[str, Any]]:
    """The machines the records ran on (``machine_of``: a protocol record's ``machine`` by default; None for
    records older than the field), each with the clusters ("LR seed 921") it ran, in order of first appearance."""
    out: dict[str, dict[str, Any]] = {}
    for r in records:
        m = machine_of(r)
        entry = out.setdefault(json.dumps(m, sort_keys=True), {"machine": m, "clusters": []})
        if (name := _cluster(r)) not in entry["clusters"]:
            entry["clusters"].append(name)
    return list(out.values())


def machine_lines(summary: dict[str, Any]) -> list[str]:
    """table.md's list of the machines and their clusters, where the records ran on more than one."""
    if len(summary.get("machines", [])) < 2:
        return []
    lines = ["", "Machines (each cluster's episodes all on one):", ""]
    for m in summary["machines"]:
        name = "not named (records older than the field)" if m["machine"] is None else (
            f"{m['machine']['cpu']}, torch kernels {m['machine']['kernels']}, OpenCV "
            f"{m['machine']['libraries'].get('opencv-python-headless', '?')}")  # fmt: skip
        lines.append(f"- {name}: {len(m['clusters'])} clusters ({', '.join(m['clusters'])})")
    return lines
