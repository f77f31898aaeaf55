"""The comparison's cluster table and `python -m agents.evaluation.report` on hand-made episode records (no env)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.compare import EpisodeSpec, summarise, table_markdown
from agents.evaluation.report import main, read_records, report
from agents.evaluation.stats import bootstrap_ci, holm, sign_flip_p

DATASETS = ("LR-1", "LR-2", "CR-1", "CR-2")
SHIFT = {"paper": 0.0, "oracle": 3.0, "anti-oracle": -4.0}


def _record(agent: str, dataset: str, seed: int, old: bool = False) -> dict:
    """An episode record as `lcd compare` writes it; ``old``: without provenance nor threads."""
    rng = np.random.default_rng([DATASETS.index(dataset), seed, len(agent)])
    f = 40.0 + 2.0 * seed + DATASETS.index(dataset) + SHIFT[agent] + float(rng.normal(0, 0.7))
    rec = {"agent": agent, "seed": seed, "dataset": dataset, "initial": {"f_score": 30.0},
           "steps": [{"f_score": f - 1, "admitted": 3, "admitted_real": 0.5}], "return": f - 31,
           "test": {"precision": 50.0, "recall": 40.0, "f_score": f}}  # fmt: skip
    if not old:
        rec["test"]["average_precision"] = f - 10.0
        rec.update(threads=1, provenance={"env": {"id": "LCD-v0", "rounds": 1}, "threads": 1})
    return rec


def _write(out: Path, seeds=(0, 1, 2), agents=tuple(SHIFT)) -> list[dict]:
    records = []
    for a in agents:
        for d in DATASETS:
            for s in seeds:
                rec = _record(a, d, s, old=a == "oracle")  # old and new records side by side
                path = EpisodeSpec(a, d, s).path(out)
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(json.dumps(rec))
                records.append(rec)
    return records


def test_summary_tests_clusters_not_episodes(tmp_path):
    records = _write(tmp_path)
    summary = summarise(records)
    o = summary["overall"]["oracle"]
    assert o["pairs"] == 12 and o["clusters"] == 6  # LR-1 and LR-2 of a seed are one cluster
    f = {(r["agent"], r["dataset"], r["seed"]): r["test"]["f_score"] for r in records}
    diffs = {}
    for (a, d, s), v in f.items():
        if a == "oracle":
            diffs.setdefault((d[:2], s), []).append(v - f[("paper", d, s)])
    d = np.array([np.mean(v) for _, v in sorted(diffs.items())])
    assert o["cluster_diff"] == pytest.approx(d.mean())
    assert (o["ci95_low"], o["ci95_high"]) == pytest.approx(bootstrap_ci(d))
    assert o["p_cluster"] == pytest.approx(sign_flip_p(d)) == pytest.approx(2 / 64)  # all 6 positive, exact
    anti = summary["overall"]["anti-oracle"]
    assert [o["p_holm"], anti["p_holm"]] == pytest.approx(holm([o["p_cluster"], anti["p_cluster"]]))
    assert "clusters" not in summary["overall"]["paper"]
    text = table_markdown(summary)
    row = next(line for line in text.splitlines() if line.startswith("| oracle |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "6" and cells[2] == f"{d.mean():+.2f}" and cells[4] == "0.031" and cells[5] == "0.062"
    wins = sum(v > f[("paper", d, s)] for (a, d, s), v in f.items() if a == "oracle")
    assert cells[6] == f"{wins}/12" and o["wins"] == wins and cells[3].startswith("[+")
    assert "Holm's adjusted p over the 2 agents" in text


def test_one_cluster_has_no_interval_and_a_reference_alone_no_tests(tmp_path):
    records = [_record(a, "LR-1", 0) for a in ("paper", "oracle")]
    o = summarise(records)["overall"]["oracle"]
    assert o["clusters"] == 1 and math.isnan(o["ci95_low"]) and o["p_cluster"] == 1.0
    assert "| oracle | 1 | " in table_markdown(summarise(records)) and "[-, -]" in table_markdown(
        summarise(records)
    )
    alone = summarise([_record("paper", "LR-1", 0)])
    assert "Paired against" not in table_markdown(alone)


def test_report_remakes_the_outputs_from_records_alone(tmp_path, capsys):
    _write(tmp_path)
    assert main([str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    table = (tmp_path / "table.md").read_text()
    assert table in printed and table.splitlines()[0] == "| dataset | paper | anti-oracle | oracle |"
    assert [line.split(" |")[0] for line in table.splitlines()[2:6]] == [
        "| CR-1",
        "| CR-2",
        "| LR-1",
        "| LR-2",
    ]
    for name in ("summary.json", "episodes.json", "episodes.csv", "bars.png", "generations.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert len((tmp_path / "episodes.csv").read_text().splitlines()) == 1 + 36
    files = report(tmp_path, to=tmp_path / "again")
    assert files["table"].read_text() == table  # the same records, the same table
    csv_rows = (tmp_path / "episodes.csv").read_text().splitlines()
    assert csv_rows[0].endswith(",test_ap") and csv_rows[1].startswith("paper,CR-1,0,")
    assert float(csv_rows[1].split(",")[-1]) == pytest.approx(float(csv_rows[1].split(",")[8]) - 10.0)
    ap = report(tmp_path, to=tmp_path / "ap", score="average_precision", agents=["paper", "anti-oracle"])
    ap_table = ap["table"].read_text()
    assert ap_table.startswith("Test score: `average_precision`") and "| anti-oracle | 6 | -3.63 |" in table
    assert (
        "| anti-oracle | 6 | -3.63 | [-4.09, -3.02] | 0.031 | 0.031 | 0/12 |" in ap_table
    )  # AP = F - 10; one test
    kept = read_records(tmp_path, agents=["oracle", "paper"])
    assert list(dict.fromkeys(r["agent"] for r in kept)) == ["oracle", "paper"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["--agents", "paper,ppo"], "no records of agent\\(s\\) ppo under .*; found: paper$"),
     (["--score", "ap"], "has no test score 'ap' \\(it has: average_precision, f_score, precision, recall\\)")],
)  # fmt: skip
def test_report_names_what_is_wrong(tmp_path, capsys, argv, message):
    assert main([str(tmp_path / "nothing")]) == 1  # a runtime failure, not a usage error
    assert "no episode records under" in capsys.readouterr().err
    _write(tmp_path, seeds=(0,), agents=("paper",))
    assert main([str(tmp_path), *argv]) == 1
    assert re.search(message, capsys.readouterr().err)


def test_holm_runs_over_the_learned_agents_the_controls_apart(tmp_path):
    records = _write(tmp_path)
    learned = [
        {**r, "agent": "runs/agents/rf-cv"} for r in records if r["agent"] == "oracle"
    ]  # named by its path
    summary = summarise(records + learned)
    o = summary["overall"]
    assert summary["families"] == {"learned": ["runs/agents/rf-cv"], "controls": ["oracle", "anti-oracle"]}
    assert o["runs/agents/rf-cv"]["p_holm"] == pytest.approx(
        o["runs/agents/rf-cv"]["p_cluster"]
    )  # one learned
    assert [o["oracle"]["p_holm"], o["anti-oracle"]["p_holm"]] == pytest.approx(
        holm([o["oracle"]["p_cluster"], o["anti-oracle"]["p_cluster"]])
    )
    assert o["runs/agents/rf-cv"]["p_holm"] < holm([o[a]["p_cluster"] for a in summary["agents"][1:]])[-1]
    text = table_markdown(summary)
    assert "Holm's adjusted p over the 1 learned agents (`runs/agents/rf-cv`), the 2 controls" in text
    assert set(summarise(records)) == {"agents", "datasets", "cells", "overall", "reference", "score"}
