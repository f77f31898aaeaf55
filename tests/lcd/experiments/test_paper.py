import json

import pytest

import lcd.detect.generic as generic
import lcd.experiments.supervised as supervised
import lcd.lifelong.run as lifelong_run
from lcd.experiments.datasets import parse_datasets
from lcd.experiments.paper import METHODS, parse_methods, parse_seeds, run_paper
from lcd.lifelong import lifelong_config

LR = [("living_room", 1), ("living_room", 2)]
CFG = lifelong_config("tiny", threshold=0.2)  # a barely trained tiny detector is unsure: see candidates


def test_parse_methods():
    assert parse_methods("all") == list(METHODS)
    assert parse_methods("paper, generic") == ["generic", "paper"]
    assert parse_methods("proposed_no_filter,proposed") == ["paper", "paper-no-filter"]  # the old names
    for bad in ("", "generic,oracle", ["paper", "gpt"], "paper_no_filter"):
        with pytest.raises(ValueError, match="unknown method"):
            parse_methods(bad)


def test_parse_seeds():
    assert parse_seeds("2,0,1") == [2, 0, 1]
    assert parse_seeds([3]) == [3]
    for bad, msg in (("0,a", "integers"), ("0,-1", ">= 0"), ("1,1", "twice"), ("", "integers")):
        with pytest.raises(ValueError, match=msg):
            parse_seeds(bad)


def test_parse_datasets_errors():
    with pytest.raises(ValueError, match="unknown dataset"):
        parse_datasets("LR-3")


@pytest.mark.parametrize(
    ("kwargs", "msg"),
    [
        ({"datasets": []}, "no dataset"),
        ({"generations": 0}, "generations"),
        ({"extra_groups": "test"}, "extra_groups"),
        ({"figure_frames": -1}, "figure_frames"),
        ({"lifelong": lifelong_config("quick")}, "preset"),
        ({"methods": ["generic", "bogus"]}, "unknown method"),
        ({"seeds": []}, "at least one seed"),
    ],
)
def test_bad_selections_fail_before_any_work(tmp_path, kwargs, msg):
    args = {"preset": "tiny", "datasets": LR[:1], "seeds": [0], "out_dir": tmp_path / "out"}
    with pytest.raises(ValueError, match=msg):
        run_paper(**{**args, **kwargs}, progress=False)
    assert not (tmp_path / "out").exists()


def _snapshot(root):
    """Bytes of every result and metrics file, mtimes of every checkpoint, under ``root``."""
    files = {p: p.read_bytes() for pat in ("**/result.json", "**/metrics.jsonl", "**/paper_timing.json")
             for p in root.glob(pat)}  # fmt: skip
    stamps = {p: p.stat().st_mtime_ns for pat in ("**/*.pt",) for p in root.glob(pat)}
    return files, stamps


def test_all_methods_then_a_second_invocation_reuses_everything(tmp_path, fast_budget, monkeypatch):
    calls = []
    real_train = generic.train_generation1
    monkeypatch.setattr(generic, "train_generation1", lambda *a, **k: calls.append(1) or real_train(*a, **k))
    kw = {"preset": "tiny", "datasets": LR, "seeds": [0], "out_dir": tmp_path / "out",
          "cache_dir": tmp_path / "cache", "lifelong": CFG, "figure_frames": 3, "progress": False}  # fmt: skip
    first = run_paper(**kw)
    assert (
        len(calls) == 1
    )  # generation 1 trained once for the workspace and seed, shared by 2 datasets x 3 uses
    got = {(r["dataset"], r["method"], r["generation"]) for r in first.rows}
    assert got == {(d, m, g) for d in ("LR-1", "LR-2")
                   for m, g in (("supervised", None), ("generic", 1), ("paper", 2), ("paper-no-filter", 2))}  # fmt: skip
    assert not any(r["resumed"] for r in first.rows)
    for r in first.rows:
        assert 0.0 <= r["f_score"] <= 100.0 and r["seconds"] is not None
    out = tmp_path / "out"
    for name in ("results.json", "results.csv", "table1.md", "methods.md", "figure3.png", "figure4.png"):
        assert (out / name).exists(), name
    assert "| LR-1 |" in first.table1 and "| LR-2 |" in first.table1
    # the generic row is the lifelong runs' generation 1 (one detector, one cache)
    for ds in ("LR-1", "LR-2"):
        gen1 = json.loads(
            (out / "runs" / ds / "seed0" / "paper" / "metrics.jsonl").read_text().split("\n")[0]
        )
        row = next(r for r in first.rows if r["dataset"] == ds and r["method"] == "generic")
        assert row["f_score"] == round(100 * gen1["test"]["f_score"], 2)
    paper = [r for r in first.rows if r["method"] == "paper"]
    assert all(r["filtered"] == (r["admitted"] >= CFG.filter_min_positives) for r in paper)

    before = _snapshot(out)

    def no_training(*args, **kwargs):
        raise AssertionError("a second invocation must not train")

    for module in (generic, lifelong_run, supervised):
        for name in ("train_generation1", "retrain_decoder"):
            if hasattr(module, name):
                monkeypatch.setattr(module, name, no_training)
    second = run_paper(**kw)
    assert all(r["resumed"] for r in second.rows)
    assert [{**r, "resumed": None} for r in second.rows] == [{**r, "resumed": None} for r in first.rows]
    assert _snapshot(out) == before
    assert second.table1 == first.table1


def test_more_generations_extend_finished_runs(tmp_path, fast_budget):
    kw = {"preset": "tiny", "datasets": LR[:1], "seeds": [0], "out_dir": tmp_path / "out",
          "methods": ["generic", "paper"], "lifelong": CFG, "figure_frames": 0, "progress": False}  # fmt: skip
    one = run_paper(**kw)
    two = run_paper(**kw, generations=2)
    gens = [(r["method"], r["generation"], r["round"], r["resumed"]) for r in two.rows]
    assert gens == [("generic", 1, None, True), ("paper", 2, "group2", True),
                    ("paper", 3, "extra_000_g2", False)]  # fmt: skip
    assert two.rows[1] | {"resumed": False} == one.rows[1]
    assert "gen 3" in (tmp_path / "out" / "methods.md").read_text()
    back = run_paper(**kw)  # asking for fewer generations reads the finished ones
    assert [r["generation"] for r in back.rows] == [1, 2]


def test_a_run_directory_under_the_old_method_name_is_read_and_resumed(tmp_path, fast_budget, monkeypatch):
    kw = {"preset": "tiny", "datasets": LR[:1], "seeds": [0], "out_dir": tmp_path / "out",
          "methods": ["generic", "paper"], "lifelong": CFG, "figure_frames": 2, "progress": False}  # fmt: skip
    first = run_paper(**kw)
    seed_dir = tmp_path / "out" / "runs" / "LR-1" / "seed0"
    (seed_dir / "paper").rename(seed_dir / "proposed")  # as `lcd paper` wrote it before the rename
    for module in (generic, lifelong_run):
        for name in ("train_generation1", "retrain_decoder"):
            if hasattr(module, name):
                monkeypatch.setattr(module, name, lambda *a, **k: pytest.fail("must not train"))
    again = run_paper(**{**kw, "methods": ["generic", "proposed"]})
    assert [{**r, "resumed": None} for r in again.rows] == [{**r, "resumed": None} for r in first.rows]
    assert all(r["resumed"] for r in again.rows) and not (seed_dir / "paper").exists()


def test_a_folder_of_another_configuration_is_refused(tmp_path, fast_budget):
    kw = {"preset": "tiny", "datasets": LR[:1], "seeds": [0], "out_dir": tmp_path / "out",
          "methods": ["generic"], "figure_frames": 0, "progress": False}  # fmt: skip
    run_paper(**kw, lifelong=CFG)
    with pytest.raises(ValueError, match="holds another result"):
        run_paper(**kw, lifelong=lifelong_config("tiny", threshold=0.3))


def test_tiny_preset_end_to_end(tmp_path):
    """The real tiny budgets, one dataset, one seed, every method."""
    out = run_paper("tiny", [("corridor", 2)], [1], tmp_path / "out", tmp_path / "cache", lifelong=CFG,
                    figure_frames=2, progress=False)  # fmt: skip
    assert {r["method"] for r in out.rows} == set(METHODS)
    assert (tmp_path / "out" / "figure4.png").stat().st_size > 10_000
    assert "| COR-2 |" in out.table1
