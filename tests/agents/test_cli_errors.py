"""`lcd`'s error contract: exit 2 for usage, 1 for runtime failures, one line naming what is wrong, no traceback."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
from dataclasses import dataclass

import pytest

from agents.cli import main
from agents.training import CommonArgs, _parse, add_train_arguments

TOY_TRAIN = ["train", "--agent", "reinforce", "--env", "toy", "--timesteps", "8", "--no-progress-bar",
             "--no-tensorboard"]  # fmt: skip


def one_error_line(capsys, command: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"lcd {command}: error: ") and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    "argv, names",
    [
        (["compare", "--agents", "paper,nosuch", "--preset", "tiny"], "--agents: unknown agent 'nosuch'"),
        (["compare", "--datasets", "LR-3", "--preset", "tiny"], "--datasets: unknown dataset 'LR-3'"),
        (
            ["compare", "--seeds", "0,x", "--preset", "tiny"],
            "--seeds: seeds must be comma-separated integers",
        ),
        (["compare", "--lifelong", "{bad", "--preset", "tiny"], "--lifelong must be a JSON object"),
        (["compare", "--workers", "0", "--preset", "tiny"], "--backend: backend workers must be an int >= 1"),
        (["run", "--agent", "random:x", "--preset", "tiny"], "--agent: agent parameter of 'random:x'"),
        (["paper", "--methods", "proposed,nope"], "--methods: unknown method(s) ['nope']"),
        ([*TOY_TRAIN, "--eval-seeds", "1", "--train-seeds", "1"], "eval_seeds must be held out"),
        (
            ["train", "--agent", "reinforce", "--timesteps", "abc"],
            "--timesteps abc: invalid literal for int()",
        ),
        (["train", "--agent", "reinforce", "--n-steps", "8"], "--n-steps: not an option of agent reinforce"),
    ],
)
def test_a_bad_flag_value_exits_2_with_one_line_naming_it(argv, names, capsys, tmp_path):
    out = "--run-dir" if argv[0] == "run" else "--out"
    assert main([*argv, out, str(tmp_path / "out")]) == 2
    assert names in one_error_line(capsys, argv[0])
    assert not (tmp_path / "out").exists()  # refused before any work


def test_a_missing_file_exits_1_naming_it(tmp_path, capsys):
    assert main(["kb", "info", str(tmp_path / "nowhere")]) == 1
    assert f"{tmp_path / 'nowhere'}: not a knowledge base" in one_error_line(capsys, "kb")


@pytest.mark.parametrize(
    "content, problem",
    [(b"{not json", "unreadable sidecar (Expecting property name"), (b"\xff\xfe\x00", "unreadable sidecar"),
     (b"[1, 2]", "not an lcd agent sidecar (a JSON list"), (b'{"format": "lcd.agent/1", "agent": "reinforce"}',
     "model_file must name the model file, got None")],
)  # fmt: skip
def test_a_damaged_sidecar_exits_1_naming_the_file(tmp_path, capsys, content, problem):
    model = tmp_path / "model"
    model.mkdir()
    (model / "model.json").write_bytes(content)
    assert main(["run", "--agent", str(model), "--preset", "tiny", "--cache", str(tmp_path / "cache")]) == 1
    err = one_error_line(capsys, "run")
    assert f"{model / 'model.json'}: {problem}" in err
    assert not (tmp_path / "cache").exists()  # refused before any drive


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (writes fail with ENOSPC)")
def test_a_full_disk_exits_1_naming_the_file(tmp_path, capsys):
    out = tmp_path / "toy"
    out.mkdir()
    (out / "model.json").symlink_to("/dev/full")  # the sidecar's write gets a real ENOSPC
    assert main([*TOY_TRAIN, "--out", str(out)]) == 1
    assert f"{out / 'model.json'}: No space left on device" in one_error_line(capsys, "train")


def test_lcd_train_flags_parse_optional_fields_and_refuse_types_without_a_parser():
    @dataclass(frozen=True)
    class WithOptionals(CommonArgs):
        clip: float | None = None
        """an optional float"""
        warm: bool | None = None
        """an optional switch"""
        names: list[str] = dataclasses.field(default_factory=list)
        """a type without a parser"""

    parser = argparse.ArgumentParser()
    add_train_arguments(parser, (WithOptionals,))  # no KeyError for a type outside a fixed table
    ns = parser.parse_args(["--agent", "reinforce", "--clip", "0.25", "--warm", "--names", "a"])
    types = {f.name: str(f.type) for f in dataclasses.fields(WithOptionals)}
    assert _parse(types["clip"], ns.clip) == 0.25 and ns.warm is True
    assert _parse(types["rounds"], "3") == 3 and _parse(types["train_seeds"], "0,2") == (0, 2)
    with pytest.raises(ValueError, match=r"no parser for a field of type 'list\[str\]'"):
        _parse(types["names"], ns.names)
    with pytest.raises(ValueError, match="could not convert string to float"):
        _parse(types["clip"], "x")


def test_a_traceback_never_reaches_the_terminal_for_an_expected_failure(tmp_path):
    """The installed entry point, as a user runs it: one line on stderr, exit 1."""
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "model.json").write_text(json.dumps({"format": "lcd.agent/1", "agent": "nope"}))
    out = subprocess.run([sys.executable, "-m", "agents.cli", "run", "--agent", str(tmp_path / "m"),
                          "--preset", "tiny"], capture_output=True, text=True, timeout=120)  # fmt: skip
    assert out.returncode == 1 and "Traceback" not in out.stderr
    ours = [line for line in out.stderr.splitlines() if line.startswith("lcd")]
    assert ours == [
        f"lcd run: error: {tmp_path / 'm' / 'model.json'}: not an lcd agent sidecar "
        "(format 'lcd.agent/1', agent 'nope')"
    ]


def test_version_prints_the_distributions_version(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"lcd {version('lcd')}"
