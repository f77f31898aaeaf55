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
