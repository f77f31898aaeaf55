"""``write_sidecar`` (agents.common.sidecar): ``model.json`` is written atomically, so a failed write leaves no
torn sidecar (the Makefile's learned-agents rules take a model.json's existence for 'trained'), with the bytes it
always had."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from agents.common.sidecar import write_sidecar

RECORD = {"agent": "reinforce", "model_file": "model.pt", "train_seeds": [0, 1], "pad": "x" * 20_000}
# a child writes the sidecar with files limited to 4096 bytes: the write fails half way with EFBIG
TORN = """
import resource, signal, sys
from pathlib import Path
from agents.common.sidecar import write_sidecar
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails instead of killing the process
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
try:
    write_sidecar(Path(sys.argv[1]), {"agent": "reinforce", "model_file": "model.pt", "pad": "x" * 20_000})
except OSError as exc:
    print(f"{exc.filename}: {exc.strerror}")  # the file the failed write names
    sys.exit(3)
"""


def test_the_sidecar_is_the_json_it_always_was_and_leaves_no_temporary_file(tmp_path):
    path = write_sidecar(tmp_path, RECORD)
    meta = json.loads(path.read_text())
    assert path == tmp_path / "model.json" and path.read_bytes() == json.dumps(meta, indent=1).encode()
    assert {k: meta[k] for k in RECORD} == RECORD and meta["format"] == "lcd.agent/1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.json"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs RLIMIT_FSIZE and SIGXFSZ")
@pytest.mark.parametrize("before", [None, b'{"old": 1}'])
def test_a_write_that_fails_half_way_leaves_no_torn_sidecar(tmp_path, before):
    """The sidecar a failed write leaves is the one before it (none, or the old one whole), never a part."""
    if before is not None:
        (tmp_path / "model.json").write_bytes(before)
    root = Path(__file__).resolve().parents[3]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", TORN, str(tmp_path)], capture_output=True, text=True, env=env,
                         cwd=root, timeout=120)  # fmt: skip
    assert out.returncode == 3 and f"{tmp_path / 'model.json'}: File too large" in out.stdout, out
    if before is None:
        assert not (tmp_path / "model.json").exists()
    else:
        assert (tmp_path / "model.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if before is None else ["model.json"])


def test_the_sidecar_names_the_commit_the_run_started_from(tmp_path, monkeypatch):
    """HEAD read when the run starts is its ``commit``; where HEAD moved by the save, ``commit_at_save`` too."""
    from agents.common import sidecar

    monkeypatch.setattr(sidecar, "_COMMIT", [])  # this test's run only
    monkeypatch.setattr(sidecar, "_CLOCK", [])
    heads = iter(["a" * 40, "b" * 40, "b" * 40, "b" * 40])
    monkeypatch.setattr(sidecar, "code_commit", lambda: next(heads))
    sidecar.start_clock()
    moved = json.loads(write_sidecar(tmp_path, RECORD).read_text())
    assert moved["commit"] == "a" * 40 and moved["commit_at_save"] == "b" * 40
    sidecar.start_clock()
    still = json.loads(write_sidecar(tmp_path, RECORD).read_text())
    assert still["commit"] == "b" * 40 and "commit_at_save" not in still


def test_sidecars_and_compare_provenance_name_the_machine(tmp_path):
    from agents.evaluation.compare import EpisodeSpec, provenance
    from lcd.machine import cpu_kernels, machine

    meta = json.loads(write_sidecar(tmp_path, {"agent": "reinforce"}).read_text())
    assert meta["machine"] == machine() and meta["machine"]["kernels"] == cpu_kernels()
    prov = provenance(EpisodeSpec("paper", "LR-1", 0), {"id": "LCD-v0", "rounds": 1}, 1)
    assert prov["machine"] == machine() and prov["threads"] == 1
