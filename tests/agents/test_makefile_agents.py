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
            assert args.protocol == "v1" and tuple(args.train_seeds) == (0, 1)
