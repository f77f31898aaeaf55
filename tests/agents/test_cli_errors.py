"""`lcd`'s error contract: exit 2 for usage, 1 for runtime failures, one line naming what is wrong, no traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from agents.cli import main

MODEL = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "agents",
                     "models", "imitation-v2")  # a saved model, spelt twice below  # fmt: skip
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
        (
            ["compare", "--agents", "paper,oracle,paper", "--preset", "tiny"],
            "--agents names paper more than once",
        ),
        (
            ["compare", "--agents", f"paper,{MODEL},{MODEL}/.//", "--preset", "tiny"],
            f"names {MODEL} more than once",
        ),
        (["compare", "--datasets", "LR-3", "--preset", "tiny"], "--datasets: unknown dataset 'LR-3'"),
        (
            ["compare", "--seeds", "0,x", "--preset", "tiny"],
            "--seeds: seeds must be comma-separated integers",
        ),
        (["compare", "--lifelong", "{bad", "--preset", "tiny"], "--lifelong must be a JSON object"),
        (["compare", "--workers", "0", "--preset", "tiny"], "--backend: backend workers must be an int >= 1"),
        (["run", "--agent", "random:x", "--preset", "tiny"], "--agent: agent parameter of 'random:x'"),
        (["paper", "--methods", "paper,nope"], "--methods: unknown method(s) ['nope']"),
        ([*TOY_TRAIN, "--eval-seeds", "1", "--train-seeds", "1"], "eval_seeds must be held out"),
        (["train", "--agent", "reinforce", "--n-steps", "8"], "--n-steps: not an option of agent reinforce"),
    ],
)
def test_a_bad_flag_value_exits_2_with_one_line_naming_it(argv, names, capsys, tmp_path):
    out = "--run-dir" if argv[0] == "run" else "--out"
    assert main([*argv, out, str(tmp_path / "out")]) == 2
    assert names in one_error_line(capsys, argv[0])
    assert not (tmp_path / "out").exists()  # refused before any work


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


def lcd(*argv: str) -> subprocess.CompletedProcess[str]:
    """The command line as a user runs it: a fresh interpreter, ``python -m agents.cli ARGV``."""
    return subprocess.run(
        [sys.executable, "-m", "agents.cli", *argv], capture_output=True, text=True, timeout=300
    )


def damaged_sidecar(tmp_path) -> str:
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "model.json").write_text(json.dumps({"format": "lcd.agent/1", "agent": "nope"}))
    return str(tmp_path / "m")


CASES = {  # name -> (argv from tmp_path, exit status, the one line lcd prints)
    "missing file": (lambda t: ["kb", "info", str(t / "nowhere")], 1, "lcd kb: error: {t}/nowhere: not a knowledge base ({t}/nowhere/kb.sqlite is missing)"),
    "bad JSON": (lambda t: ["run", "--agent", damaged_sidecar(t), "--preset", "tiny"], 1,
                 "lcd run: error: {t}/m/model.json: not an lcd agent sidecar (format 'lcd.agent/1', agent 'nope')"),
    "usage": (lambda t: ["train", "--agent", "reinforce", "--timesteps", "abc"], 2,
              "lcd train: error: argument --timesteps: invalid int value: 'abc'"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_installed_command_exits_with_its_status_and_one_line_no_traceback(case, tmp_path):
    """Runtime failures exit 1 and usage errors 2, each with one ``lcd ...: error:`` line on stderr, no traceback."""
    argv, status, line = CASES[case]
    out = lcd(*argv(tmp_path))
    assert out.returncode == status and "Traceback" not in out.stderr, out.stderr
    ours = [x for x in out.stderr.splitlines() if x.startswith("lcd")]
    assert ours == [line.format(t=tmp_path)], out.stderr


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (writes fail with ENOSPC)")
def test_a_full_disk_exits_1_naming_the_sidecar_and_leaves_none(tmp_path, capsys):
    """The sidecar is written to a temporary file beside it (lcd.atomic, named after the process) and renamed:
    that file on /dev/full gets a real ENOSPC, and no model.json is left for make to take for a trained model."""
    out = tmp_path / "toy"
    out.mkdir()
    (out / f".model.json.{os.getpid()}.tmp").symlink_to("/dev/full")
    assert main([*TOY_TRAIN, "--out", str(out)]) == 1
    assert (
        one_error_line(capsys, "train")
        == f"lcd train: error: {out / 'model.json'}: No space left on device\n"
    )
    left = sorted(p.name for p in out.iterdir())
    assert "model.pt" in left and not [
        n for n in left if "model.json" in n
    ]  # no sidecar, the temporary removed


def test_version_prints_the_distributions_version(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"lcd {version('lcd')}"


def test_python_m_lcd_is_the_lcd_command():
    from importlib.metadata import version

    out = subprocess.run(
        [sys.executable, "-m", "lcd", "--version"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0 and out.stdout.strip() == f"lcd {version('lcd')}", out.stderr
    bad = subprocess.run([sys.executable, "-m", "lcd", "nosuch"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "usage: lcd " in bad.stderr, bad.stderr
