"""Ctrl-C during `lcd compare`: a clean exit saying what was saved, and a rerun that resumes from it."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agents.cli import main

AGENTS = "paper,paper-no-filter,generic-only,random"
LIFELONG = {"threshold": 0.2, "retrain_iterations": 4, "filter_epochs": 1, "synthetic_pairs": 8}


def compare(out: Path, cache: str) -> list[str]:
    return [sys.executable, "-m", "agents.cli", *compare_args(out, cache)]


def compare_args(out: Path, cache: str) -> list[str]:
    return ["compare", "--preset", "tiny", "--agents", AGENTS,
            "--datasets", "LR-1", "--seeds", "0", "--rounds", "1", "--cache", cache, "--out", str(out),
            "--lifelong", json.dumps(LIFELONG), "--quiet"]  # fmt: skip


def records(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted((out / "episodes").rglob("*.json"))}


def test_ctrl_c_in_lcd_compare_exits_130_and_the_rerun_reads_the_finished_episodes_back(
    tmp_path, gen1_cache, capsys, monkeypatch
):
    import lcd.experiments.harness as harness

    out, write = tmp_path / "cmp", harness.write_record

    def save_then_ctrl_c(path: Path, data: object) -> None:
        write(path, data)
        if (out / "episodes") in path.parents:  # Ctrl-C lands right after the first episode is saved
            monkeypatch.setattr(harness, "write_record", write)
            raise KeyboardInterrupt

    monkeypatch.setattr(harness, "write_record", save_then_ctrl_c)
    rc = main(compare_args(out, gen1_cache))
    saved = records(out)
    err = capsys.readouterr().err
    assert rc == 130 and err.splitlines()[-1].startswith(
        "lcd compare: interrupted; the episodes finished so far"
    )
    assert 1 <= len(saved) < 4, sorted(saved)
    assert main(compare_args(out, gen1_cache)) == 0
    done = records(out)
    assert len(done) == 4 and all(done[name] == body for name, body in saved.items())


@pytest.mark.slow  # two interpreters and four episodes; the in-process test above covers the same
def test_ctrl_c_during_a_comparison_leaves_records_the_rerun_resumes_from(tmp_path, gen1_cache):
    out = tmp_path / "cmp"
    proc = subprocess.Popen(
        compare(out, gen1_cache), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 300
    while not (out / "episodes").exists() or not any((out / "episodes").rglob("*.json")):
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        assert time.monotonic() < deadline, "no episode finished in 300 s"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)  # what Ctrl-C sends
    _, err = proc.communicate(timeout=120)
    saved = records(out)
    assert proc.returncode == 130 and "Traceback" not in err, err[-2000:]
    assert err.splitlines()[-1] == (
        f"lcd compare: interrupted; the episodes finished so far are saved in {out / 'episodes'}; "
        "the same command resumes from them"
    )
    assert 1 <= len(saved) < 4, sorted(saved)  # interrupted part-way
    for body in saved.values():
        assert "test" in json.loads(body)  # whole records, no half-written file
    assert not list(out.rglob("*.tmp"))

    again = subprocess.run(compare(out, gen1_cache), capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr[-2000:]
    done = records(out)
    assert len(done) == 4 and all(done[name] == body for name, body in saved.items())  # read back, not rerun
    assert (out / "table.md").is_file()
