"""The benchmark's evaluation report: contrasts over clusters, checks, dose-response, filter and figures."""

import json

import numpy as np
import pytest

from agents.benchmark import PAPER_TABLE1, evaluate, main, read_protocol_records, table_markdown
from agents.evaluation.stats import holm, sign_flip_p


@pytest.fixture
def rng():
    return np.random.default_rng(7)


DATASETS = ("CS-1", "CS-2", "LR-1", "LR-2", "CR-1", "CR-2", "COR-1", "COR-2")


def _record(dataset, seed, policy, final, gen1=0.30, real=0.5, variant="v1", val=None, filtered=True):
    def gen(ap, admitted_real):
        return {"test": {"average_precision": ap, "f_score": ap + 0.05}, "admitted_real": admitted_real,
                "validation": {"average_precision": ap if val is None else val, "f_score": ap + 0.05},
                "filtered": filtered}  # fmt: skip

    return {"dataset": dataset, "seed": seed, "variant": variant, "policy": policy,
            "generations": [gen(gen1, None), gen((gen1 + final) / 2, real), gen(final, real)],
            "gen1_sha256": f"{dataset[:-2]}{seed}"}  # fmt: skip


def _write(folder, records):
    (folder / "records").mkdir(parents=True)
    for i, r in enumerate(records):
        (folder / "records" / f"{i:04d}.json").write_text(json.dumps(r))


def _benchmark(rng):
    recs = []
    for ds in DATASETS:
        for seed in (911, 912, 913):
            base = 0.30 + 0.02 * rng.standard_normal()
            recs += [
                _record(ds, seed, "paper", base + 0.01, real=0.5),
                _record(ds, seed, "anti-oracle", base - 0.10, real=0.0),
                _record(ds, seed, "oracle-touch", base + 0.05, real=0.7),
                _record(ds, seed, "oracle", base - 0.02, real=1.0),
                _record(ds, seed, "paper", base + 0.01 + 0.004 * rng.standard_normal(), variant="v1-salt1"),
                _record(ds, seed, "paper-no-filter", base - 0.04, filtered=False),
            ]
            for k, flip in enumerate((0.1, 0.3, 0.5, 0.7, 0.9)):
                recs.append(
                    _record(ds, seed, f"noisy-oracle:{flip:g}", base + 0.04 - 0.03 * k, real=1 - flip)
                )
    return recs


def test_contrasts_are_over_clusters_and_holm_adjusted(rng):
    recs = _benchmark(rng)
    s = evaluate(recs)
    by = {c["name"]: c for c in s["contrasts"]["average_precision"]}
    assert list(by) == [
        "paper - anti-oracle",
        "oracle-touch - paper",
        "oracle - paper",
        "paper - generation 1",
    ]
    assert all(c["clusters"] == 12 for c in by.values())  # 4 rooms x 3 seeds; XX-1 and XX-2 share a cluster
    assert by["paper - anti-oracle"]["mean"] == pytest.approx(11.0)
    assert by["oracle-touch - paper"]["mean"] == pytest.approx(4.0)
    # the paper - generation 1 difference by hand, per cluster, then the test and Holm over the family
    paper = {(r["dataset"], r["seed"]): r for r in recs if r["variant"] == "v1" and r["policy"] == "paper"}
    clusters = {}
    for (ds, seed), r in paper.items():
        d = 100 * (
            r["generations"][-1]["test"]["average_precision"]
            - r["generations"][0]["test"]["average_precision"]
        )
        clusters.setdefault((ds[:-2], seed), []).append(d)
    d = np.array([np.mean(v) for _, v in sorted(clusters.items())])
    assert by["paper - generation 1"]["mean"] == pytest.approx(d.mean())
    assert by["paper - generation 1"]["p"] == pytest.approx(sign_flip_p(d))
    assert by["paper - generation 1"]["ci_low"] < d.mean() < by["paper - generation 1"]["ci_high"]
    assert by["paper - generation 1"]["sd"] == pytest.approx(d.std(ddof=1))
    assert [c["p_holm"] for c in by.values()] == pytest.approx(holm([c["p"] for c in by.values()]))


def test_checks_name_their_figure_and_bar(rng):
    s = evaluate(_benchmark(rng))
    checks = {c["check"].split(" ")[0] + c["check"].split(" ")[1]: c for c in s["checks"]}
    assert len(s["checks"]) == 6
    assert checks["paper-"]["holds"] and "+11.0" in checks["paper-"]["measured"]
    assert checks["bestground-truth"]["holds"] and "oracle-touch" in checks["bestground-truth"]["measured"]
    assert checks["noisefloor's"]["holds"]
    assert checks["paperbeats"]["holds"]
    assert checks["dose-response:Spearman"]["holds"] and s["dose_response"]["spearman"][
        "f_score"
    ] == pytest.approx(1.0)
    assert checks["filterhelps"]["holds"] is True and "8 of 8, mean +5.0" in checks["filterhelps"]["measured"]


def test_a_spearman_of_exactly_the_bar_holds(rng):
    """Five levels with one adjacent pair swapped: rho is 1 - 6 * 2 / 120 = 0.9 exactly, not a float below it."""
    recs = _benchmark(rng)
    for r in recs:
        if r["policy"] in ("noisy-oracle:0.1", "noisy-oracle:0.3"):
            shift = -0.04 if r["policy"].endswith("0.1") else 0.04  # 0.1 now scores below 0.3, above 0.5
            r["generations"][-1]["test"]["f_score"] += shift
    s = evaluate(recs)
    (check,) = [c for c in s["checks"] if c["check"].startswith("dose-response")]
    assert s["dose_response"]["spearman"]["f_score"] == pytest.approx(0.9)
    assert check["holds"] is True and check["measured"] == "0.90"


def test_the_dose_responses_controls_are_on_the_levels_episodes(rng):
    """The noisy levels ran on XX-1 only: the paper's point beside them is its mean there, not over XX-2 too."""
    recs = [
        r for r in _benchmark(rng) if not (r["policy"].startswith("noisy") and r["dataset"].endswith("-2"))
    ]
    s = evaluate(recs)
    dose = s["dose_response"]
    assert [lv["episodes"] for lv in dose["levels"]] == [12] * 5
    assert list(dose["controls"]) == ["paper", "oracle-touch", "oracle", "anti-oracle"]
    paper = [r for r in recs if r["policy"] == "paper" and r["variant"] == "v1"]
    xx1 = [
        100 * r["generations"][-1]["test"]["average_precision"] for r in paper if r["dataset"].endswith("-1")
    ]
    assert dose["controls"]["paper"]["episodes"] == 12
    assert dose["controls"]["paper"]["average_precision"] == pytest.approx(np.mean(xx1))
    all_paper = next(p for p in s["policies"] if p["policy"] == "paper")["average_precision"]
    assert dose["controls"]["paper"]["average_precision"] != pytest.approx(all_paper)
    assert "| paper | 12 |" in table_markdown(s)


def test_a_failing_bar_is_reported_as_failing(rng):
    recs = [r for r in _benchmark(rng) if r["policy"] != "paper-no-filter"]
    for r in recs:
        if r["policy"] == "anti-oracle":  # the anti-oracle now ties the paper's policy
            r["generations"][-1]["test"]["average_precision"] += 0.10
    s = evaluate(recs)
    first = s["checks"][0]
    assert first["check"].startswith("paper - anti-oracle") and first["holds"] is False
    assert s["filter"] == [] and not any(c["check"].startswith("filter") for c in s["checks"])


def test_filter_table_pairs_seeds_and_sits_beside_the_papers(rng):
    s = evaluate(_benchmark(rng))
    rows = {r["dataset"]: r for r in s["filter"]}
    assert list(rows) == list(PAPER_TABLE1) and rows["LR-1"]["seeds"] == 3
    assert rows["LR-1"]["difference"] == pytest.approx(5.0)
    assert (rows["LR-1"]["paper_without"], rows["LR-1"]["paper_with"]) == (53.7, 74.8)
    assert rows["CS-2"]["filter_trained_share"] == 1.0
    table = table_markdown(s)
    assert "| LR-1 | 3 |" in table and "| mean |" in table and "+6.1 |" in table  # the paper's mean gain


def test_validation_agreement_ranks_policies_within_a_unit(rng):
    recs = _benchmark(rng)
    s = evaluate(recs)
    assert s["validation_agreement"]["average_precision"] == pytest.approx(
        1.0, abs=1e-3
    )  # validation = test here
    for r in recs:  # a validation AP that ranks the policies against the test: rho -1
        r["generations"][-1]["validation"]["average_precision"] *= -1
    assert evaluate(recs)["validation_agreement"]["average_precision"] == pytest.approx(-1.0, abs=1e-3)


def test_the_command_writes_table_summary_and_figures(rng, tmp_path, capsys):
    _write(tmp_path / "eval", _benchmark(rng))
    assert main([str(tmp_path / "eval"), "--to", str(tmp_path / "out")]) == 0
    for name in ("generations.png", "dose_response.png", "filter.png"):
        assert (tmp_path / "out" / name).stat().st_size > 10_000
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["primary_score"] == "average_precision" and len(summary["gen1_sha256"]) == 12
    assert "| check | measured | holds |" in capsys.readouterr().out


def _md_rows(text, first_cell):
    """The cells of the markdown rows whose first cell is ``first_cell``."""
    rows = [
        [c.strip() for c in line.strip("|").split("|")] for line in text.splitlines() if line.startswith("| ")
    ]
    return [r for r in rows if r[0] == first_cell]


def test_readme_md_holds_the_summarys_contrasts_and_filter_rows(rng, tmp_path):
    _write(tmp_path / "eval", _benchmark(rng))
    assert main([str(tmp_path / "eval")]) == 0
    summary = json.loads((tmp_path / "eval" / "summary.json").read_text())
    text = (tmp_path / "eval" / "readme.md").read_text()
    f_by = {c["name"]: c for c in summary["contrasts"]["f_score"]}
    for c in summary["contrasts"]["average_precision"]:
        ((name, clusters, ap, ap_ci, ap_p, f, f_ci, f_p),) = _md_rows(text, c["name"])
        assert int(clusters) == c["clusters"] and ap == f"{c['mean']:+.1f}"
        assert ap_ci == f"[{c['ci_low']:+.1f}, {c['ci_high']:+.1f}]" and float(ap_p) == pytest.approx(
            c["p_holm"], abs=5e-4, rel=0.05
        )
        assert f == f"{f_by[name]['mean']:+.1f}" and float(f_p) == pytest.approx(
            f_by[name]["p_holm"], abs=5e-4, rel=0.05
        )
    ((*_, noise_ap, _, _, noise_f, _, _),) = _md_rows(
        text, "noise floor (another retraining seed): paired sd"
    )
    assert noise_ap == f"sd {summary['noise_floor']['average_precision']['sd']:.2f}"
    assert noise_f == f"sd {summary['noise_floor']['f_score']['sd']:.2f}"
    assert "mean over 3 seeds per dataset" in text
    for r in summary["filter"]:
        ((_, off, on, diff, paper_off, paper_on, _),) = _md_rows(text, r["dataset"])
        assert (off, on, diff) == (
            f"{r['without']:.1f}",
            f"{r['with']:.1f}",
            f"{r['with'] - r['without']:+.1f}",
        )
        assert (float(paper_off), float(paper_on)) == PAPER_TABLE1[r["dataset"]]
    ((_, off, on, diff, *_),) = _md_rows(text, "mean")
    assert (
        diff
        == f"{np.mean([r['with'] for r in summary['filter']]) - np.mean([r['without'] for r in summary['filter']]):+.1f}"
    )


def test_bad_folders_and_records_are_refused_by_name(tmp_path, capsys):
    assert main([str(tmp_path)]) == 1
    assert "no records under" in capsys.readouterr().err
    _write(tmp_path / "a", [{"dataset": "LR-1"}])
    with pytest.raises(ValueError, match="not a protocol record"):
        read_protocol_records(tmp_path / "a")
    _write(tmp_path / "b", [_record("LR-1", 1, "paper", 0.3), _record("LR-1", 1, "paper", 0.4)])
    with pytest.raises(ValueError, match="two records of paper"):
        evaluate(read_protocol_records(tmp_path / "b"))
    with pytest.raises(ValueError, match="no records of the paper's policy under variant 'v9'"):
        evaluate([_record("LR-1", 1, "paper", 0.3)], variant="v9")


def test_a_cluster_on_two_generation_1_detectors_is_refused(tmp_path):
    other = {**_record("LR-2", 1, "anti-oracle", 0.2), "gen1_sha256": "trained-on-another-cpu"}
    _write(tmp_path / "c", [_record("LR-1", 1, "paper", 0.3), other, _record("CS-1", 1, "paper", 0.3)])
    with pytest.raises(ValueError, match=r"room LR seed 1: 0000.json and 0001.json start from different"):
        read_protocol_records(tmp_path / "c")
    _write(tmp_path / "d", [_record("LR-1", 1, "paper", 0.3), _record("LR-2", 1, "anti-oracle", 0.2)])
    assert len(read_protocol_records(tmp_path / "d")) == 2  # one room's two datasets share generation 1


def test_a_cluster_on_two_machines_is_refused_though_its_generation_1_is_one(tmp_path):
    """Generation 1 can match across machines while the episodes after it do not: a cluster whose records name
    two machines, or a machine beside none (records older than the field), is refused; other clusters may each
    have run on a machine of their own."""
    a = {
        "cpu": "AuthenticAMD family 25 model 1",
        "kernels": "AVX2",
        "libraries": {"opencv-python-headless": "5.1"},
    }
    b = {**a, "cpu": "AuthenticAMD family 26 model 2"}
    _write(tmp_path / "a", [{**_record("LR-1", 1, "paper", 0.3), "machine": a},
                            {**_record("LR-2", 1, "anti-oracle", 0.2), "machine": b}])  # fmt: skip
    with pytest.raises(ValueError, match=r"room LR seed 1: 0000.json and 0001.json ran on different machines "
                                         r"\(they differ in cpu\)"):  # fmt: skip
        read_protocol_records(tmp_path / "a")
    _write(
        tmp_path / "b", [_record("LR-1", 1, "paper", 0.3), {**_record("LR-2", 1, "paper", 0.2), "machine": b}]
    )
    with pytest.raises(ValueError, match=r"0000.json and 0001.json ran on different machines \(they differ in "
                                         r"machine: one record names none\)"):  # fmt: skip
        read_protocol_records(tmp_path / "b")
    _write(tmp_path / "c", [_record("LR-1", 1, "paper", 0.3), _record("LR-2", 1, "paper", 0.2),
                            {**_record("CS-1", 1, "paper", 0.3), "machine": a},
                            {**_record("CR-1", 1, "paper", 0.3), "machine": b}])  # fmt: skip
    assert len(read_protocol_records(tmp_path / "c")) == 4


def test_a_clusters_digest_check_sees_every_record_of_it(tmp_path):
    """One cluster whatever the record spells: a workspace field or not, the seed as a string or an int;
    a record without a digest beside ones with it is refused, not skipped."""
    with_ws = {**_record("LR-1", 1, "paper", 0.3), "workspace": "living_room"}
    other = {**_record("LR-2", "1", "anti-oracle", 0.2), "gen1_sha256": "trained-on-another-cpu"}
    _write(tmp_path / "a", [with_ws, other])
    with pytest.raises(ValueError, match=r"room LR seed 1: 0000.json and 0001.json start from different"):
        read_protocol_records(tmp_path / "a")
    bare = _record("LR-2", 1, "anti-oracle", 0.2)
    del bare["gen1_sha256"]
    _write(tmp_path / "b", [_record("LR-1", 1, "paper", 0.3), bare])
    with pytest.raises(ValueError, match=r"room LR seed 1: 0001.json names no generation-1 weights"):
        read_protocol_records(tmp_path / "b")
    old = [_record("LR-1", 1, "paper", 0.3), _record("LR-2", 1, "anti-oracle", 0.2)]
    for r in old:
        del r["gen1_sha256"]
    _write(tmp_path / "c", old)
    assert (
        len(read_protocol_records(tmp_path / "c")) == 2
    )  # records from before the field: nothing to compare


def test_records_of_one_variant_in_two_settings_are_refused(tmp_path):
    a = {**_record("LR-1", 1, "paper", 0.3), "drives": 5, "preset": "quick", "lifelong": {"kb_share": 0.5}}
    b = {**_record("CS-1", 1, "paper", 0.3), "drives": 3, "preset": "quick", "lifelong": {"kb_share": 0.5}}
    salted = {**a, "variant": "v1-salt1", "lifelong": {"kb_share": 0.5, "retrain_seed": 1}}
    _write(tmp_path / "a", [a, salted])
    assert len(read_protocol_records(tmp_path / "a")) == 2  # another variant may differ
    _write(tmp_path / "b", [a, b])
    with pytest.raises(
        ValueError, match=r"variant v1: 0000.json and 0001.json differ in 'drives' \(5 vs 3\)"
    ):
        read_protocol_records(tmp_path / "b")
    _write(tmp_path / "c", [a, {**a, "dataset": "CS-1", "lifelong": {"kb_share": 0.8}}])
    with pytest.raises(ValueError, match=r"differ in 'lifelong' \(\{\"kb_share\": 0.5\} vs"):
        read_protocol_records(tmp_path / "c")


def test_few_clusters_leave_the_holm_bars_undecided_and_the_policies_compare_on_shared_episodes(rng):
    """4 clusters: the smallest exact sign-flip p is 2/16, times Holm's 4 contrasts 0.5, so 'p < 0.05' is
    'not yet', not 'no'; the per-policy table's shared columns average the episodes every policy holds."""
    recs = [r for r in _benchmark(rng) if r["seed"] == 911]
    recs = [
        r for r in recs if not (r["dataset"].endswith("-2") and r["policy"] != "paper")
    ]  # paper on XX-2 too
    s = evaluate(recs)
    by = {c["check"].split(",")[0]: c for c in s["checks"]}
    first = by["paper - anti-oracle >= 3 points"]
    assert (
        first["holds"] is None
        and "not decidable at 4 clusters: the smallest Holm p is 0.500" in first["measured"]
    )
    assert "| not yet |" in table_markdown(s)
    paper = next(p for p in s["policies"] if p["policy"] == "paper")
    assert paper["episodes"] == 8 and paper["shared_episodes"] == 4
    xx1 = [100 * r["generations"][-1]["test"]["average_precision"] for r in recs
           if r["policy"] == "paper" and r["variant"] == "v1" and r["dataset"].endswith("-1")]  # fmt: skip
    assert paper["average_precision_shared"] == pytest.approx(np.mean(xx1))
    assert paper["average_precision"] != pytest.approx(paper["average_precision_shared"])


def test_the_paper_against_generation_1_per_object_group(rng):
    recs = _benchmark(rng)
    rows = {g["group"]: g for g in evaluate(recs)["paper_by_group"]}
    assert sorted(rows) == ["1", "2"]
    for group, row in rows.items():
        mine = [
            r
            for r in recs
            if r["policy"] == "paper" and r["variant"] == "v1" and r["dataset"].endswith(group)
        ]
        gains = [100 * (r["generations"][-1]["test"]["average_precision"] - 0.30) for r in mine]
        assert row["episodes"] == 12 and row["ap_gain"] == pytest.approx(np.mean(gains))
        assert row["below_gen1"] == sum(g < 0 for g in gains) and row["admission_precision"] == pytest.approx(
            50.0
        )


def test_the_summary_names_each_machine_with_the_clusters_it_ran():
    from agents.evaluation.machines import machines

    a = {"cpu": "AuthenticAMD family 26 model 2", "kernels": "AVX2"}
    recs = [_record("LR-1", 1, "paper", 0.3), _record("LR-2", 1, "paper", 0.3),
            {**_record("CS-1", 2, "paper", 0.3), "machine": a}, {**_record("CS-2", 2, "paper", 0.3), "machine": a},
            {**_record("CR-1", 2, "paper", 0.3), "machine": a}]  # fmt: skip
    assert machines(recs) == [{"machine": None, "clusters": ["LR seed 1"]},
                              {"machine": a, "clusters": ["CS seed 2", "CR seed 2"]}]  # fmt: skip
    b = {**a, "libraries": {"opencv-python-headless": "5.1.0.95"}}
    recs = [{**r, "machine": b} if r["seed"] == 913 else r for r in _benchmark(np.random.default_rng(0))]
    text = table_markdown(evaluate(recs))
    assert (
        "- not named (records older than the field): 8 clusters (CS seed 911, CS seed 912, LR seed 911"
        in text
    )
    assert (
        "- AuthenticAMD family 26 model 2, torch kernels AVX2, OpenCV 5.1.0.95: 4 clusters (CS seed 913, "
        in text
    )
