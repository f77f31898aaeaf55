"""The Makefile's training commands are valid ``lcd train`` commands: each line of ``make -n`` builds its Args."""

from __future__ import annotations

import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _train_lines(target: str, runs: Path) -> list[list[str]]:
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    stamp = runs / "installed"  # newer than pyproject.toml: make lists no install lines
    stamp.touch()
    out = subprocess.run(["make", "-n", "-C", str(ROOT), target, f"STAMP={stamp}", f"R={runs}"], capture_output=True,
                         text=True, check=True).stdout  # fmt: skip
    joined = out.replace("\\\n", " ")
    lines = []
    for line in joined.splitlines():
        for part in line.replace("||", ";").split(";"):
            if " train " not in part or part.lstrip().startswith("#"):
                continue
            words = shlex.split(part.replace("$train", "1,2").replace("$k", "0"))
            if "train" in words and "--agent" in words:
                lines.append(words[words.index("train") + 1 :])
    return lines


@pytest.mark.parametrize("target", ["learned-agents", "learned-agents-v0"])
def test_every_training_line_builds_its_args(target, tmp_path):
    from agents.cli import build_parser
    from agents.trainers import args_from_namespace

    lines = _train_lines(target, tmp_path)  # no model there: every rule's command is listed
    assert len(lines) >= (6 if target == "learned-agents" else 2)
    for words in lines:
        ns = build_parser().parse_args(["train", *words])
        args = args_from_namespace(ns)
        assert args.agent == words[words.index("--agent") + 1]
        if target == "learned-agents":
            assert args.protocol == "v2" and tuple(args.train_seeds) == (0, 1)


def test_the_warm_up_covers_every_training_room(tmp_path):
    """`make learned-agents` warms generation 1 first: its `--warm-only` lines name exactly the rooms (kind,
    seed) the trainers draw from: the four kinds x the training seeds."""
    from agents.cli import build_parser
    from lcd.experiments.datasets import parse_datasets
    from lcd.experiments.paper import parse_seeds

    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    stamp = tmp_path / "installed"
    stamp.touch()
    out = subprocess.run(["make", "-n", "-C", str(ROOT), "learned-agents", f"STAMP={stamp}", f"R={tmp_path}"],
                         capture_output=True, text=True, check=True).stdout.replace("\\\n", " ")  # fmt: skip
    rooms = set()
    for line in out.splitlines():
        if "--warm-only" not in line:
            continue
        words = shlex.split(line)
        ns = build_parser().parse_args(words[words.index("compare") :])
        assert ns.warm_only and ns.protocol == "v2" and ns.preset == "quick" and ns.cache == "runs/cache"
        assert words[0] == "LCD_GEN1_THREADS=1"  # the trainers' cache key
        rooms |= {
            (kind, s) for kind, _ in parse_datasets(ns.datasets.split(",")) for s in parse_seeds(ns.seeds)
        }
    train = _train_lines("learned-agents", tmp_path)
    seeds = {int(s) for words in train for s in words[words.index("--train-seeds") + 1].split(",")}
    kinds = {"convenience_store", "living_room", "conference_room", "corridor"}
    assert rooms == {(k, s) for k in kinds for s in seeds}
