"""50 generations at the tiny preset in a fresh process: memory and knowledge-base growth stay bounded.

Slow (about 1 minute on one thread): ``make test-slow``.
long_run.py does the run and measures after every generation; this test judges the figures. The run learns from
the detections of its last ``long_run.RECENT`` generations (``recent_generations``): what
bounds a generation's memory however long the robot runs.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

import pytest

from lcd.kb import verify
from lcd.lifelong import lifelong_config

HERE = Path(__file__).resolve().parent
GENERATIONS = 50
WARMUP = 5  # generations after which memory must stay within 10 %
FRAMES = 12  # frames per tiny drive


@pytest.fixture(scope="module")
def measures(tmp_path_factory):
    out = tmp_path_factory.mktemp("long-run")
    env = {**os.environ, "PYTHONPATH": str(HERE.parents[1])}
    proc = subprocess.run([sys.executable, str(HERE / "long_run.py"), str(out), str(GENERATIONS)],
                          env=env, capture_output=True, text=True, timeout=3600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-4000:]
    lines = [json.loads(x) for x in (out / "measures.jsonl").read_text().splitlines()]
    assert [m["generation"] for m in lines] == list(range(1, GENERATIONS + 1))
    return out, lines


@pytest.mark.slow
def test_the_knowledge_base_grows_by_a_bounded_amount_per_generation(measures):
    out, m = measures
    cfg = lifelong_config("tiny")
    cap = FRAMES * cfg.max_candidates_per_frame + 9 * cfg.bank_per_category  # detections + the bank's verdict
    added = [b["entries"] - a["entries"] for a, b in zip(m, m[1:])]
    assert max(added) <= cap, (max(added), cap)
    sizes = [x["db_bytes"] + x["blob_bytes"] for x in m]
    grow = [b - a for a, b in zip(sizes, sizes[1:])]
    early, late = statistics.mean(grow[1:11]), statistics.mean(grow[-10:])
    assert late <= 1.5 * early, (early, late)  # linear in generations, not faster
    assert max(grow[1:]) <= 3 * statistics.median(grow[1:]), grow
    report = verify(out / "run" / "kb", decode=True)
    assert report.ok and report.n_generations == GENERATIONS, str(report)


@pytest.mark.slow
def test_peak_memory_grows_less_than_ten_percent_after_the_first_generations(measures):
    _, m = measures
    base, end = m[WARMUP - 1]["peak_mib"], m[-1]["peak_mib"]
    assert end <= 1.10 * base, f"peak RSS {base:.0f} MiB after generation {WARMUP}, {end:.0f} MiB at the end"
