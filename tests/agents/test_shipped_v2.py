"""The shipped learned agents of LCD-v2 (agents/models/*-v2): trained on development seeds only, each
evaluation episode played by the fold that held its seed and kind out."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents.common.sidecar import model_for_seed
from lcd_env.benchmark import BENCHMARK_SEEDS, EVALUATION_SEEDS

ROOT = Path(__file__).resolve().parents[2]
IMITATION = ROOT / "agents" / "models" / "imitation-v2"
KINDS = ("convenience_store", "living_room", "conference_room", "corridor")


def test_every_v2_sidecar_names_lcd_v2_and_development_seeds_only():
    sidecars = sorted((ROOT / "agents" / "models").glob("*-v2/**/model.json"))
    assert len(sidecars) >= 4
    for path in sidecars:
        meta = json.loads(path.read_text())
        assert meta["env_id"] == "LCD-v2", path
        assert meta["train_seeds"] and not set(meta["train_seeds"]) & set(EVALUATION_SEEDS), path
        assert len(meta["gen1_sha256"]) == len(meta["train_seeds"]) * len(meta["train_workspaces"]), path


@pytest.mark.parametrize("kind", KINDS)
def test_the_imitation_set_plays_each_kind_with_the_fold_that_held_it_out(kind):
    for seed in BENCHMARK_SEEDS["LCD-v2"]:
        fold = model_for_seed(IMITATION, seed, env_id="LCD-v2", workspace=kind)
        assert fold == IMITATION / kind
        assert kind not in json.loads((fold / "model.json").read_text())["train_workspaces"]
    with pytest.raises(ValueError, match="no fold held out episode seed 0"):
        model_for_seed(IMITATION, 0, env_id="LCD-v2", workspace=kind)


def test_the_demo_plays_lcd_v2_with_models_that_never_saw_its_room_or_seed(tmp_path):
    """`make demo` is an `lcd compare --protocol v2` line whose learned agents all accept its seed and room."""
    import shlex
    import shutil
    import subprocess

    from agents.cli import build_parser
    from lcd.experiments.datasets import parse_datasets
    from lcd.experiments.paper import parse_seeds

    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    stamp = tmp_path / "installed"
    stamp.touch()
    out = subprocess.run(["make", "-n", "-C", str(ROOT), "demo", f"STAMP={stamp}"], capture_output=True, text=True,
                         check=True).stdout.replace("\\\n", " ")  # fmt: skip
    (line,) = [w for w in (shlex.split(x) for x in out.splitlines()) if "compare" in w and "--agents" in w]
    ns = build_parser().parse_args(line[line.index("compare") :])
    assert ns.protocol == "v2" and ns.preset == "quick"
    learned = [a for a in ns.agents.split(",") if "/" in a]
    assert learned and {"paper", "oracle-touch", "anti-oracle"} <= set(ns.agents.split(","))
    for workspace, _group in parse_datasets(ns.datasets):
        for seed in parse_seeds(ns.seeds):
            for agent in learned:
                fold = model_for_seed(ROOT / agent, seed, env_id="LCD-v2", workspace=workspace)
                meta = json.loads((fold / "model.json").read_text())
                assert seed not in meta["train_seeds"] and workspace not in meta["train_workspaces"]


def test_a_model_of_another_preset_is_refused_before_any_episode(tmp_path, capsys):
    """The quick models' 256 slots against LCD-Tiny-v2's 64: one error naming both, before generation 1."""
    from agents.cli import main

    cache = tmp_path / "cache"
    code = main(["compare", "--protocol", "v2", "--preset", "tiny", "--datasets", "LR-1", "--seeds", "2",
                 "--agents", f"paper,{IMITATION}", "--cache", str(cache), "--out", str(tmp_path / "out"),
                 "--quiet"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1 and "256 candidate slots" in err and "LCD-Tiny-v2" in err and "has 64" in err
    assert not list(cache.glob("gen1-*")) and not (tmp_path / "out" / "episodes").exists()
