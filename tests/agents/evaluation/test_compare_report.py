"""The comparison's cluster table and `python -m agents.evaluation.report` on hand-made episode records (no env)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from agents.evaluation.compare import EpisodeSpec, summarise, table_markdown
from agents.evaluation.learned import gap_shares, per_kind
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


LEARNED = "runs/agents/rf-cv"  # a learned agent: named by its path
T1 = math.tan(0.475 * math.pi)  # t(1, 0.975) = tan(pi (p - 1/2)), Cauchy's quantile: 12.7062
T2 = 0.95 / math.sqrt(2 * 0.975 * 0.025)  # t(2, 0.975) = (2p - 1) / sqrt(2 p (1 - p)): 4.3027


def _f(agent: str, dataset: str, seed: int, f: float) -> dict:
    """An old lcd's episode record (no provenance: LCD-v0) of test F ``f``."""
    return {"agent": agent, "seed": seed, "dataset": dataset, "initial": {"f_score": 30.0},
            "steps": [{"f_score": f, "admitted": 3, "admitted_real": None}], "return": f - 30.0,
            "test": {"precision": 50.0, "recall": 40.0, "f_score": f}}  # fmt: skip


def test_gap_share_averages_both_gains_over_the_same_episodes():
    # paper 40 everywhere; the control 42 on LR-1, 50 on LR-2; the agent only LR-1, at 42: where both have
    # episodes it equals the control, so it closes the whole gap (1.0), not 2 / 6 of the control's LR mean
    records = [_f("paper", d, s, 40.0) for d in ("LR-1", "LR-2") for s in (0, 1)]
    records += [
        _f("oracle-touch", d, s, 42.0 if d == "LR-1" else 50.0) for d in ("LR-1", "LR-2") for s in (0, 1)
    ]
    records += [_f(LEARNED, "LR-1", s, 42.0) for s in (0, 1)]
    summary = summarise(records, control="oracle-touch")
    (row,) = summary["gap_share"]
    assert row["agent"] == LEARNED and row["clusters"] == 2
    assert (row["agent_gain"], row["control_gain"]) == (2.0, 2.0)
    assert (row["share"], row["ci95_low"], row["ci95_high"]) == pytest.approx((1.0, 1.0, 1.0))
    assert "| +1.00 | [+1.00, +1.00] |" in table_markdown(summary)
    scores = {a: {(r["dataset"], r["seed"]): r["test"]["f_score"] for r in records if r["agent"] == a}
              for a in ("paper", "oracle-touch", LEARNED)}  # fmt: skip
    assert gap_shares(scores, "paper", "oracle-touch", [LEARNED]) == summary["gap_share"]
    # the paired tests pair each agent with paper on (dataset, seed) first, then average per cluster
    assert summary["overall"][LEARNED]["cluster_diff"] == 2.0
    assert summary["overall"]["oracle-touch"]["cluster_diff"] == 6.0


def test_paired_tests_pair_on_dataset_and_seed_before_the_cluster_mean():
    # paper lacks LR-2 of seed 0: the agent's LR-2 there (60) is left out, not averaged into the cluster
    records = [_f("paper", "LR-1", 0, 40.0), _f("paper", "LR-1", 1, 40.0), _f("paper", "LR-2", 1, 30.0)]
    records += [_f("oracle", "LR-1", 0, 42.0), _f("oracle", "LR-2", 0, 60.0), _f("oracle", "LR-1", 1, 43.0),
                _f("oracle", "LR-2", 1, 35.0)]  # fmt: skip
    o = summarise(records)["overall"]["oracle"]
    assert (o["clusters"], o["pairs"], o["cluster_diff"]) == (2, 3, pytest.approx((2.0 + 4.0) / 2))


def test_per_kind_interval_is_students_t_over_the_kinds_clusters():
    records = [_f("paper", d, s, 40.0) for d in ("LR-1", "CR-1") for s in (0, 1, 2)]
    gains = {("LR-1", 0): 1.0, ("LR-1", 1): 2.0, ("LR-1", 2): 4.0, ("CR-1", 0): 0.5, ("CR-1", 1): 1.5}
    records += [_f(LEARNED, d, s, 40.0 + g) for (d, s), g in gains.items()]
    scores = {a: {(r["dataset"], r["seed"]): r["test"]["f_score"] for r in records if r["agent"] == a}
              for a in ("paper", LEARNED)}  # fmt: skip
    rows = {r["kind"]: r for r in per_kind(scores, "paper")}
    half = T2 * math.sqrt(7 / 3) / math.sqrt(3)  # t(2, 0.975) sd / sqrt(3) of [1, 2, 4]
    lr = rows["living_room"]
    assert lr["clusters"] == 3 and lr["mean"] == pytest.approx(7 / 3)
    assert (lr["ci95_low"], lr["ci95_high"]) == pytest.approx((7 / 3 - half, 7 / 3 + half))
    cr = rows["conference_room"]  # [0.5, 1.5]: sd / sqrt(2) = 0.5
    assert (cr["ci95_low"], cr["ci95_high"]) == pytest.approx((1.0 - T1 / 2, 1.0 + T1 / 2))
    one = per_kind({"paper": scores["paper"], LEARNED: {("LR-1", 0): 41.0, ("CR-1", 0): 41.0}}, "paper")
    assert all(r["clusters"] == 1 and math.isnan(r["ci95_low"]) and math.isnan(r["ci95_high"]) for r in one)
    summary = summarise(records, score="f_score")
    summary["per_kind"] = per_kind(scores, "paper")  # what a v1 summary holds; the caption says the method
    text = table_markdown(summary)
    assert "its Student's t 95 % interval over them (mean +- t(n - 1, 0.975) sd / sqrt(n)" in text
    assert f"| living_room | {LEARNED} | 3 | +2.33 | [{7 / 3 - half:+.2f}, {7 / 3 + half:+.2f}] |" in text


def test_the_control_is_no_reference_and_no_learned_agent_of_its_own_table(tmp_path, capsys):
    records = [_f(a, d, s, 40.0 + shift) for a, shift in (("paper", 0.0), ("oracle-touch", 4.0), (LEARNED, 2.0),
               ("runs/agents/ppo-cv", 3.0)) for d in ("LR-1", "CR-1") for s in (0, 1)]  # fmt: skip
    for rec in records:
        path = EpisodeSpec(rec["agent"], rec["dataset"], rec["seed"]).path(tmp_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(rec))
    with pytest.raises(SystemExit) as exc:  # a usage error, as lcd compare's
        main([str(tmp_path), "--control", "paper"])
    assert exc.value.code == 2
    assert "--control 'paper' is the reference (--reference 'paper')" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path), "--reference", "oracle-touch", "--control", "oracle-touch"])
    assert exc.value.code == 2 and "--control 'oracle-touch' is the reference" in capsys.readouterr().err
    assert not (tmp_path / "summary.json").exists()
    with pytest.raises(ValueError, match="control 'paper' is the reference"):
        summarise(records, control="paper")
    learned_control = summarise(records, control="runs/agents/ppo-cv")  # a learned agent as the control
    assert [r["agent"] for r in learned_control["gap_share"]] == [LEARNED]
    assert learned_control["gap_share"][0]["share"] == pytest.approx(2 / 3)
    alone = [r for r in records if r["agent"] != LEARNED]  # the control the only learned agent: the others
    assert [r["agent"] for r in summarise(alone, control="runs/agents/ppo-cv")["gap_share"]] == [
        "oracle-touch"
    ]
    assert main([str(tmp_path), "--control", "oracle-touch"]) == 0
    rows = json.loads((tmp_path / "summary.json").read_text())["gap_share"]
    assert {r["agent"]: r["share"] for r in rows} == pytest.approx({LEARNED: 0.5, "runs/agents/ppo-cv": 0.75})


def _write_one(out: Path, agent: str, env: dict) -> Path:
    rec = _record("paper", "LR-1", 0)
    rec.update(agent=agent, provenance={"env": env, "threads": 1})
    path = EpisodeSpec(agent, "LR-1", 0).path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rec))
    return path


def test_folders_that_ran_different_envs_are_refused_the_noise_floor_salt_aside(tmp_path):
    """The registered kwargs count as written (LCD-v2's rounds 5), the noise floor's retrain_seed 1 is its own;
    another preset, rounds or retraining seed is an error naming both files and the setting."""
    _write_one(tmp_path / "a", "paper", {"id": "LCD-v2"})
    _write_one(tmp_path / "b", "noise-floor", {"id": "LCD-v2", "rounds": 5, "lifelong": {"retrain_seed": 1}})
    _write_one(tmp_path / "b", "oracle-touch", {"id": "LCD-v2", "rounds": 5, "cache_dir": "elsewhere"})
    assert len(read_records([tmp_path / "a", tmp_path / "b"])) == 3
    for name, env, what in [("c", {"id": "LCD-Tiny-v2"}, "preset: 'tiny' against 'quick'"),
                            ("d", {"id": "LCD-v2", "rounds": 3}, "rounds: 3 against 5"),
                            ("e", {"id": "LCD-v1"}, "protocol: 'v1' against 'v2'"),
                            ("f", {"id": "LCD-v2", "lifelong": {"retrain_seed": 1}}, "lifelong")]:  # fmt: skip
        bad = _write_one(tmp_path / name, "anti-oracle", env)
        with pytest.raises(ValueError, match="ran different envs") as err:
            read_records([tmp_path / "a", tmp_path / name])
        assert str(bad) in str(err.value) and what in str(err.value), str(err.value)


def test_the_table_lists_the_machines_where_the_clusters_ran_on_more_than_one(tmp_path):
    from agents.evaluation.compare import table_markdown

    records = _write(tmp_path)
    b = {
        "cpu": "AuthenticAMD family 26 model 2",
        "kernels": "AVX2",
        "libraries": {"opencv-python-headless": "5.1"},
    }
    for r in records:
        if r["seed"] == 2:
            r["provenance"] = {**(r.get("provenance") or {}), "machine": b}
    text = table_markdown(summarise(records))
    assert (
        "- not named (records older than the field): 4 clusters (LR seed 0, LR seed 1, CR seed 0, CR seed 1)"
        in text
    )
    assert (
        "- AuthenticAMD family 26 model 2, torch kernels AVX2, OpenCV 5.1: 2 clusters (LR seed 2, CR seed 2)"
        in text
    )
    assert "Machines" not in table_markdown(summarise([r for r in records if r["seed"] != 2]))
