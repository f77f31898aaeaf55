"""The comparison's tables for learned agents on the lifelong benchmark: families, gap share, per kind.

:func:`agents.evaluation.compare.summarise` calls :func:`extend` on every
summary. What it adds depends on the records alone, so ``lcd compare`` and
``python -m agents.evaluation.report`` add the same:

- **families** (whenever a learned agent ran): an agent is a *control* when
  its name is a baseline of :mod:`agents.baselines` (``paper``, ``oracle-touch``,
  ``noisy-oracle:0.25`` ...) and its records name no model file; it is
  *learned* otherwise (a saved model's path or a set of folds, whose records'
  provenance holds the model's hashes). Holm's correction then runs over the
  learned agents, the controls apart.
- **the benchmark's tables** (everywhere but the paper's own table, LCD-v0
  with its F-score): the other test score beside the tested one
  (``other_score``), the per-kind gains when the datasets span more than one
  workspace kind (``per_kind``) and the admissions per generation
  (``admissions``, :mod:`agents.evaluation.admissions`).
- **the gap share** (with a ``control``, not the reference): for every
  learned agent but the control (every agent but the reference and the
  control when no other is learned), the share of the control's gain over the
  reference that the agent's gain is, over the (dataset, seed) episodes the
  three share (:func:`gap_shares`, :func:`agents.evaluation.stats.gap_share`).

A summary of LCD-v0 baselines with the F-score and no control gets none of
these keys: its outputs are byte for byte those of the comparison before them
(at v0 with learned agents, only the Holm family and its caption change).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from agents.evaluation.machines import machine_lines, machines, provenance_machine
from agents.evaluation.stats import EpisodeKey, cluster_differences, cluster_of, gap_share, t_interval

__all__ = ["SCORES", "default_score", "extend", "families", "is_learned", "markdown", "protocol_of"]

SCORES = {"f_score": "F", "average_precision": "AP"}  # the test scores a comparison can tabulate, short names
LEARNED, CONTROLS = "learned", "controls"


def protocol_of(records: Sequence[dict[str, Any]]) -> str:
    """``"v1"`` (``"v2"``) when every record ran on an id of that version (``LCD-v1``, ``LCD-Tiny-v1``), else ``"v0"``.

    The id is the record's ``provenance["env"]["id"]``; a record without
    provenance (an older lcd's) counts as v0, and so do records of mixed versions.
    """
    ids = [((r.get("provenance") or {}).get("env") or {}).get("id") for r in records]
    for version in ("v1", "v2"):
        if ids and all(isinstance(i, str) and i.endswith(f"-{version}") for i in ids):
            return version
    return "v0"


def default_score(protocol: str) -> str:
    """The score a comparison tabulates unless told: the paper's F at v0, the benchmark's primary pixel AP after."""
    return "f_score" if protocol == "v0" else "average_precision"


def is_learned(agent: str, records: Sequence[dict[str, Any]] = ()) -> bool:
    """Whether ``agent`` is a learned agent: its records name a model, or its name is no baseline's."""
    from agents.baselines import BASELINES

    if any("model" in (r.get("provenance") or {}) for r in records if r["agent"] == agent):
        return True
    return agent.split(":", 1)[0] not in BASELINES


def families(records: Sequence[dict[str, Any]], reference: str) -> dict[str, str]:
    """``{agent: "learned" | "controls"}`` for every agent but ``reference``; empty when none is learned."""
    agents = [a for a in dict.fromkeys(r["agent"] for r in records) if a != reference]
    out = {a: LEARNED if is_learned(a, records) else CONTROLS for a in agents}
    return out if LEARNED in out.values() else {}


def _kind_name(code: str) -> str:
    from lcd.sim.config import WORKSPACE_CODES

    return {c: k for k, c in WORKSPACE_CODES.items()}.get(code, code)


def per_kind(scores: Mapping[str, Mapping[EpisodeKey, float]], reference: str) -> list[dict[str, Any]]:
    """Per workspace kind and agent: its mean gain over ``reference`` over the kind's clusters, t interval.

    A kind has a handful of clusters (3 rooms at v1, one per evaluation seed),
    too few for the bootstrap (a BCa "95 %" interval over 2 or 3 clusters
    covers the true mean about half to three quarters of the time): the
    interval is Student's t over the clusters (:func:`agents.evaluation.stats.t_interval`),
    none for fewer than two.
    """
    rows = []
    codes = list(dict.fromkeys(cluster_of(d, s)[0] for d, s in scores[reference]))
    for code in codes:
        for agent, values in scores.items():
            if agent == reference:
                continue
            diff = cluster_differences({k: v for k, v in values.items() if cluster_of(*k)[0] == code},
                                       scores[reference])  # fmt: skip
            d = np.array(list(diff.values()))
            lo, hi = t_interval(d)
            rows.append({"kind": _kind_name(code), "agent": agent, "clusters": len(d),
                         "mean": float(d.mean()) if len(d) else math.nan, "ci95_low": lo, "ci95_high": hi})  # fmt: skip
    return rows


def gap_shares(
    scores: Mapping[str, Mapping[EpisodeKey, float]], reference: str, control: str, agents: Sequence[str]
) -> list[dict[str, Any]]:
    """For each of ``agents``: the share of ``control``'s gap over ``reference`` it closes.

    Over the (dataset, seed) episodes that the agent, the control and the
    reference all have: both gains are averaged within each cluster over the
    same episodes (a cluster's gains never cover different datasets), then
    paired over the clusters (:func:`agents.evaluation.stats.gap_share`).
    """
    ref, ctl = scores[reference], scores[control]
    rows = []
    for agent in agents:
        values = scores[agent]
        keys = [k for k in values if k in ctl and k in ref]
        own = cluster_differences({k: values[k] for k in keys}, ref)
        gap = cluster_differences({k: ctl[k] for k in keys}, ref)  # the same clusters as ``own``
        res = gap_share(list(own.values()), list(gap.values()))
        rows.append({"agent": agent, "clusters": res.clusters, "agent_gain": res.agent_gain,
                     "control_gain": res.control_gain, "share": res.share, "ci95_low": res.ci_low,
                     "ci95_high": res.ci_high})  # fmt: skip
    return rows


def _other_tests(
    summary: dict[str, Any], records: Sequence[dict[str, Any]], other: str, fams: dict[str, str]
) -> None:
    """The other score's mean difference over clusters and Holm p, in ``overall`` beside the tested score's."""
    from agents.evaluation.stats import compare_to_reference

    summary["other_score"] = other
    if summary["reference"] not in summary["overall"]:
        return
    scores: dict[str, dict[EpisodeKey, float]] = {}
    for r in records:  # every record holds ``other`` (checked by the caller)
        scores.setdefault(r["agent"], {})[(r["dataset"], int(r["seed"]))] = float(r["test"][other])
    for a, res in compare_to_reference(scores, summary["reference"], families=fams or None).items():
        summary["overall"][a].update(other_diff=res.mean, other_p_holm=res.p_holm)


def extend(
    summary: dict[str, Any],
    records: Sequence[dict[str, Any]],
    scores: Mapping[str, Mapping[EpisodeKey, float]],
    control: str | None = None,
) -> None:
    """Add to ``summary`` the families, the benchmark's tables and the gap share (module docstring), in place."""
    from agents.evaluation.admissions import admissions

    ref, score = summary["reference"], summary["score"]
    fams = families(records, ref)
    if fams:
        summary["families"] = {
            f: [a for a in summary["agents"] if fams.get(a) == f] for f in (LEARNED, CONTROLS)
        }
    protocol = protocol_of(records)
    if protocol != "v0" or score != "f_score":
        summary["protocol"] = protocol
        other = next((s for s in SCORES if s != score), None)
        if other is not None and all(other in r["test"] for r in records):
            _other_tests(summary, records, other, fams)
        kinds = {cluster_of(d, s)[0] for d, s in scores.get(ref, {})}
        if ref in scores and len(kinds) > 1:
            summary["per_kind"] = per_kind(scores, ref)
        rows = admissions(records)
        if rows:
            summary["admissions"] = rows
    if len(ran_on := machines(records, provenance_machine)) > 1:  # listed only where there are several
        summary["machines"] = ran_on
    if control is not None:
        if control == ref:
            raise ValueError(f"the gap share's control {control!r} is the reference: name another agent")
        for name in (ref, control):
            if name not in scores:
                raise ValueError(f"the gap share needs episodes of {name!r}; agents: {', '.join(scores)}")
        learned = [a for a in summary["agents"] if fams.get(a) == LEARNED and a != control]
        agents = learned or [a for a in summary["agents"] if a not in (ref, control)]
        summary["control"] = control
        summary["gap_share"] = gap_shares(scores, ref, control, agents)


def _num(value: float | None, fmt: str) -> str:
    return "-" if value is None or math.isnan(value) else format(value, fmt)


def _ci(row: Mapping[str, Any], fmt: str = "+.2f") -> str:
    return f"[{_num(row['ci95_low'], fmt)}, {_num(row['ci95_high'], fmt)}]"


def holm_phrase(summary: Mapping[str, Any], tested: int) -> str:
    """The tests caption's words on Holm's family: every agent, or the learned ones with the controls apart."""
    fams = summary.get("families")
    if not fams:
        return f"Holm's adjusted p over the {tested} agents"
    learned = ", ".join(f"`{a}`" for a in fams[LEARNED])
    return (f"Holm's adjusted p over the {len(fams[LEARNED])} learned agents ({learned}), the "
            f"{len(fams[CONTROLS])} controls (baselines) a family of their own")  # fmt: skip


def _score_name(score: str) -> str:
    return f"test {SCORES.get(score, score)} (`{score}`)"


def _per_kind_markdown(summary: Mapping[str, Any]) -> list[str]:
    ref = summary["reference"]
    lines = ["", f"Per workspace kind ({_score_name(summary['score'])}, points): each agent's mean gain over "
             f"`{ref}` over the kind's clusters and its Student's t 95 % interval over them (mean +- "
             "t(n - 1, 0.975) sd / sqrt(n), none for fewer than 2 clusters; a kind has too few clusters for "
             "the bootstrap). A set of leave-one-kind-out folds plays each kind with the fold that held it out:",
             "",
             "| kind | agent | clusters | mean gain | 95 % interval |", "|---|---|---|---|---|"]  # fmt: skip
    for r in summary["per_kind"]:
        lines.append(
            f"| {r['kind']} | {r['agent']} | {r['clusters']} | {_num(r['mean'], '+.2f')} | {_ci(r)} |"
        )
    return lines


def _gap_markdown(summary: Mapping[str, Any]) -> list[str]:
    ref, control = summary["reference"], summary["control"]
    lines = ["", f"Share of the gap between `{ref}` and `{control}` that each agent closes "
             f"({_score_name(summary['score'])}): mean over clusters of (agent - {ref}) / mean over clusters of "
             f"({control} - {ref}), over the (dataset, seed) episodes all three share; 0 is `{ref}`, 1 is "
             f"`{control}`; none ('-') where `{control}` is not above `{ref}` (no gap to close). Paired bootstrap "
             "95 % interval (BCa) over those clusters, both means over the same resample:", "",
             "| agent | clusters | agent gain | control gain | share | 95 % interval |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    if not summary["gap_share"]:
        return [*lines[:3], f"(no agent besides `{ref}` and `{control}`)"]
    for r in summary["gap_share"]:
        lines.append(f"| {r['agent']} | {r['clusters']} | {_num(r['agent_gain'], '+.2f')} | "
                     f"{_num(r['control_gain'], '+.2f')} | {_num(r['share'], '+.2f')} | {_ci(r)} |")  # fmt: skip
    return lines


def markdown(summary: Mapping[str, Any]) -> list[str]:
    """The tables :func:`extend` added, as markdown lines after the tests (none for a summary without them)."""
    from agents.evaluation.admissions import admissions_markdown

    lines: list[str] = []
    if summary.get("per_kind"):
        lines += _per_kind_markdown(summary)
    if "gap_share" in summary:
        lines += _gap_markdown(summary)
    if summary.get("admissions"):
        lines += admissions_markdown(summary["admissions"])
    return lines + machine_lines(dict(summary))
