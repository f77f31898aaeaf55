"""The learned agents' tables on real records of a tiny LCD-Tiny-v1 comparison: score, families, gap, kinds, admissions.

One comparison (``paper`` and ``oracle-touch`` on LR-1 and CR-1, seed 0, two
drives) runs once for the module. Learned agents are played by copies of its
records under a model's path with a model hash in their provenance (what a
learned agent's records hold), so the report, which reads records alone,
sees them as it sees a set of folds, without training one here.
"""

from __future__ import annotations

import copy
import json
import shutil

import cv2
import numpy as np
import pytest

from agents.cli import main
from agents.evaluation.compare import EpisodeSpec, run_specs, summarise, table_markdown
from agents.evaluation.learned import families, is_learned, protocol_of
from agents.evaluation.report import report
from agents.evaluation.stats import cluster_differences, gap_share, holm, sign_flip_p

FAST = {"threshold": 0.2, "retrain_iterations": 4, "filter_epochs": 1, "synthetic_pairs": 8}
DATASETS, AGENTS = ("LR-1", "CR-1"), ("paper", "oracle-touch")
GRID = [EpisodeSpec(a, d, 0) for d in DATASETS for a in AGENTS]
COPY, MIXED = "runs/agents/copy-cv", "runs/agents/mixed-cv"  # learned agents' names: their paths


@pytest.fixture(scope="module")
def kw(gen1_cache):
    return {"id": "LCD-Tiny-v1", "cache_dir": gen1_cache, "rounds": 2, "lifelong": FAST}


@pytest.fixture(scope="module")
def compared(kw, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare-v1")
    return out, run_specs(GRID, out, kw, progress=False)


def _as_learned(rec: dict, name: str) -> dict:
    rec = copy.deepcopy(rec)
    rec["agent"] = name
    rec["provenance"]["model"] = {"model_file": "0" * 64, "model.json": "1" * 64}
    return rec


def _learned_records(records: list[dict]) -> list[dict]:
    """``COPY``: oracle-touch's episodes; ``MIXED``: oracle-touch's on LR, paper's on CR."""
    by = {(r["agent"], r["dataset"]): r for r in records}
    mixed = [_as_learned(by[("oracle-touch" if d == "LR-1" else "paper", d)], MIXED) for d in DATASETS]
    return [*records, *[_as_learned(by[("oracle-touch", d)], COPY) for d in DATASETS], *mixed]


def _scores(records: list[dict], score: str) -> dict:
    out: dict = {}
    for r in records:
        out.setdefault(r["agent"], {})[(r["dataset"], r["seed"])] = r["test"][score]
    return out


def test_v1_records_tabulate_pixel_ap_with_f_beside(compared):
    _, records = compared
    assert protocol_of(records) == "v1" and len(records) == 4
    summary = summarise(records)
    assert summary["score"] == "average_precision" and summary["other_score"] == "f_score"
    o = summary["overall"]["oracle-touch"]
    ap, f = _scores(records, "average_precision"), _scores(records, "f_score")
    d_ap = np.array(list(cluster_differences(ap["oracle-touch"], ap["paper"]).values()))
    d_f = np.array(list(cluster_differences(f["oracle-touch"], f["paper"]).values()))
    assert o["cluster_diff"] == pytest.approx(d_ap.mean()) and o["other_diff"] == pytest.approx(d_f.mean())
    assert d_ap.mean() != pytest.approx(d_f.mean())  # two scores, not one twice
    text = table_markdown(summary)
    assert text.startswith("Test score: `average_precision`")
    assert "| wins | F difference | F p (Holm) |" in text and "Holm's adjusted p over the 1 agents" in text
    f_first = summarise(records, score="f_score")  # the other way round at v1
    assert f_first[
        "other_score"
    ] == "average_precision" and "| AP difference | AP p (Holm) |" in table_markdown(f_first)


def test_learned_agents_are_told_from_controls_and_holm_runs_over_them_only(compared):
    _, records = compared
    recs = _learned_records(records)
    assert (
        is_learned(COPY, recs)
        and not is_learned("oracle-touch", recs)
        and not is_learned("noisy-oracle:0.25")
    )
    assert is_learned("runs/agents/imitation-cv") and not is_learned("paper")
    assert families(recs, "paper") == {"oracle-touch": "controls", COPY: "learned", MIXED: "learned"}
    assert families(records, "paper") == {}  # no learned agent: one family, as before
    summary = summarise(recs)
    o = summary["overall"]
    assert summary["families"] == {"learned": [COPY, MIXED], "controls": ["oracle-touch"]}
    ap = _scores(recs, "average_precision")
    p = {a: sign_flip_p(list(cluster_differences(ap[a], ap["paper"]).values())) for a in (COPY, MIXED)}
    assert [o[COPY]["p_holm"], o[MIXED]["p_holm"]] == pytest.approx(holm([p[COPY], p[MIXED]]))
    assert o["oracle-touch"]["p_holm"] == pytest.approx(o["oracle-touch"]["p_cluster"])  # a family of one
    assert "over the 2 learned agents (`runs/agents/copy-cv`, `runs/agents/mixed-cv`), the 1 controls" in (
        table_markdown(summary)
    )


def test_gap_share_per_kind_and_admissions_from_the_records_through_the_report(compared, tmp_path):
    _, records = compared
    recs = _learned_records(records)
    for rec in recs:
        path = EpisodeSpec(rec["agent"], rec["dataset"], rec["seed"]).path(tmp_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(rec))
    files = report(tmp_path, control="oracle-touch")
    summary = json.loads(files["summary"].read_text())
    ap = _scores(recs, "average_precision")
    gap = cluster_differences(ap["oracle-touch"], ap["paper"])  # {("CR", 0): g_cr, ("LR", 0): g_lr}
    rows = {r["agent"]: r for r in summary["gap_share"]}
    assert set(rows) == {COPY, MIXED} and summary["control"] == "oracle-touch"
    assert rows[COPY]["share"] == pytest.approx(1.0) and rows[COPY]["ci95_low"] == pytest.approx(1.0)
    assert rows[COPY]["ci95_high"] == pytest.approx(1.0)  # the same resample for both means
    assert rows[MIXED]["share"] == pytest.approx(gap[("LR", 0)] / (gap[("LR", 0)] + gap[("CR", 0)]))
    kinds = {(r["kind"], r["agent"]): r for r in summary["per_kind"]}
    assert kinds[("living_room", MIXED)]["mean"] == pytest.approx(gap[("LR", 0)])
    assert (
        kinds[("conference_room", MIXED)]["mean"] == 0.0
        and kinds[("conference_room", MIXED)]["clusters"] == 1
    )
    adm = {(r["agent"], r["generation"]): r for r in summary["admissions"]}
    assert sorted({g for _, g in adm}) == [2, 3]
    for g in (2, 3):
        touch, paper = adm[("oracle-touch", g)], adm[("paper", g)]
        assert touch["precision"] == touch["recall"] == 100.0 and touch["episodes"] == 2
        steps = [s for r in records if r["agent"] == "paper" for s in r["steps"] if s["generation"] == g]
        assert paper["admitted"] == sum(s["admitted_slots"] for s in steps)
        assert paper["precision"] == pytest.approx(
            100 * sum(s["admitted_touching"] for s in steps) / paper["admitted"]
        )
        assert paper["recall"] == pytest.approx(100.0)  # the paper admits every valid slot
    table = files["table"].read_text()
    for head in ("| kind | agent | clusters | mean gain | 95 % interval |",
                 "| agent | clusters | agent gain | control gain | share | 95 % interval |",
                 "| generation | agent | episodes | admitted | touching real | real | precision | recall |"):  # fmt: skip
        assert head in table
    assert f"| {COPY} | 2 | " in table and "| +1.00 | [+1.00, +1.00] |" in table
    image = cv2.imread(str(files["admissions"]))
    assert image is not None and image.shape[0] > 100


def test_lcd_compare_reads_the_records_back_with_score_and_control(compared, gen1_cache, tmp_path, capsys):
    out, _ = compared
    shutil.copytree(out / "episodes", tmp_path / "episodes")
    argv = ["compare", "--protocol", "v1", "--preset", "tiny", "--datasets", ",".join(DATASETS), "--seeds", "0",
            "--agents", ",".join(AGENTS), "--rounds", "2", "--lifelong", json.dumps(FAST), "--cache", gen1_cache,
            "--out", str(tmp_path), "--quiet"]  # fmt: skip
    assert main([*argv, "--score", "f_score", "--control", "oracle-touch"]) == 0  # read back: runs nothing
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["score"] == "f_score" and summary["other_score"] == "average_precision"
    assert [r["agent"] for r in summary["gap_share"]] == []  # only the control besides paper
    assert "| kind | agent |" in capsys.readouterr().out
    assert "(no agent besides `paper` and `oracle-touch`)" in (tmp_path / "table.md").read_text()
    assert (
        main(argv) == 0
        and json.loads((tmp_path / "summary.json").read_text())["score"] == "average_precision"
    )
    assert main([*argv, "--control", "oracle"]) == 2
    assert "--control 'oracle' must be one of --agents other than paper" in capsys.readouterr().err


def test_a_v0_summary_of_baselines_gains_no_key_and_an_absent_control_is_named(compared):
    _, records = compared
    v0 = copy.deepcopy(records)
    for r in v0:
        r["provenance"]["env"]["id"] = "LCD-Tiny-v0"
    assert protocol_of(v0) == "v0"
    v2 = copy.deepcopy(records)
    for r in v2:
        r["provenance"]["env"]["id"] = "LCD-Tiny-v2"
    assert protocol_of(v2) == "v2" and summarise(v2)["score"] == "average_precision"
    v2[0]["provenance"]["env"]["id"] = "LCD-Tiny-v1"
    assert protocol_of(v2) == "v0"  # mixed versions: no benchmark's
    assert set(summarise(v0)) == {"agents", "datasets", "cells", "overall", "reference", "score"}
    assert summarise(v0)["score"] == "f_score" and "Per workspace kind" not in table_markdown(summarise(v0))
    assert "gap_share" in summarise(v0, control="oracle-touch")  # asked for: given at v0 too
    with pytest.raises(ValueError, match="the gap share needs episodes of 'oracle'"):
        summarise(records, control="oracle")


def test_gap_share_on_records_agrees_with_the_statistic(compared):
    _, records = compared
    recs = _learned_records(records)
    ap = _scores(recs, "average_precision")
    gap = cluster_differences(ap["oracle-touch"], ap["paper"])
    own = cluster_differences(ap[MIXED], ap["paper"])
    row = next(r for r in summarise(recs, control="oracle-touch")["gap_share"] if r["agent"] == MIXED)
    res = gap_share([own[c] for c in gap], list(gap.values()))
    assert (row["share"], row["ci95_low"], row["ci95_high"]) == (res.share, res.ci_low, res.ci_high)
