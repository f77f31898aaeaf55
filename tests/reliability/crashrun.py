"""A small lifelong run executed in a child process, and the checks of what a crash left.

Children are forked from a multiprocessing forkserver that imported torch and
lcd once (a fresh interpreter costs ~2 s, a fork ~50 ms). Each child is a real
process: ``lcd.faults`` SIGKILLs it from inside at the point named by
``LCD_FAULT_KILL``. One thread per child: on 2 shared cores the tiny preset
runs ~20x faster on one thread than on two, and CPU results are bit-identical
only for one thread count (the generation-1 cache key holds it).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import shutil
import sqlite3
import traceback
from pathlib import Path
from typing import Any

import torch

from lcd.data.types import Dataset, Round
from lcd.detect.cache import cache_bytes_per_pair
from lcd.detect.checkpoint import load_checkpoint
from lcd.detect.config import detector_config
from lcd.faults import ENV_KILL, ENV_TRACE
from lcd.kb import KnowledgeBase, verify
from lcd.lifelong import LifelongRun, lifelong_config, paper_policy
from lcd.sim import Workspace

FRAMES = 4  # frames kept per round: a generation costs ~1 s on one thread
CFG = lifelong_config(
    "tiny", threshold=0.2, synthetic_pairs=8, bank_per_category=1, max_candidates_per_frame=2,
    filter_min_positives=2, retrain_iterations=10, filter_epochs=1,
)  # fmt: skip
DET_CFG = dataclasses.replace(detector_config("tiny"), retrain_iterations=10)  # as LifelongRun makes it
# The forkserver imports this module: the detector's feature shapes (a trace of the model, memoised per
# process, ~0.3 s) are traced once there, and every child forked from it finds them instead of tracing again.
cache_bytes_per_pair(DET_CFG)
SEED = 0
CHILD_TIMEOUT = 300.0  # seconds; a child that hangs fails its test instead of the suite


def small_dataset() -> Dataset:
    """The tiny living room (LR-1, one extra drive), every round cut to its first FRAMES frames."""
    with Workspace("living_room", seed=0, preset="tiny") as ws:
        ds = ws.dataset(test_group=1, extra_rounds=1)

    def cut(r: Round) -> Round:
        return dataclasses.replace(r, frames=r.frames[:FRAMES])

    return dataclasses.replace(
        ds, reference=cut(ds.reference), retrain=cut(ds.retrain), validation=cut(ds.validation),
        test=cut(ds.test), extra=tuple(cut(r) for r in ds.extra),
    )  # fmt: skip


def forkserver() -> multiprocessing.context.BaseContext:
    ctx = multiprocessing.get_context("forkserver")
    # torch._dynamo: the first optimiser of a process imports it (3-4 s), once in the server instead
    ctx.set_forkserver_preload(["__main__", "torch", "torch._dynamo", "lcd.lifelong", "lcd.sim", "crashrun"])
    return ctx


# -- in the child ---------------------------------------------------------------------
def _child(
    run_dir: str, cache: str, ds: Dataset, env: dict[str, str], snapshots: str | None, log: str
) -> None:
    os.environ.update(env)
    torch.set_num_threads(1)
    try:
        with LifelongRun(run_dir, ds, CFG, seed=SEED, cache_dir=cache) as run:
            if snapshots is None:
                run.run(paper_policy)
                return
            for name in [None, ds.retrain.name, *(r.name for r in ds.extra)]:  # run() step by step
                if name is not None:
                    run.step(name, paper_policy)
                # between two steps no transaction is open: kb.sqlite plus its WAL are a consistent
                # copy (the -shm index is rebuilt by whoever opens it)
                shutil.copytree(run_dir, Path(snapshots) / f"gen{run.generation}",
                                ignore=shutil.ignore_patterns("*-shm"))  # fmt: skip
    except BaseException:
        Path(log).write_text(traceback.format_exc())
        os._exit(1)


def run_child(
    ctx: Any,
    run_dir: Path,
    cache: Path,
    ds: Dataset,
    *,
    kill: str | None = None,
    trace: Path | None = None,
    snapshots: Path | None = None,
) -> int:
    """Run the lifelong run in ``run_dir`` in a child; its exit code (-9: killed by SIGKILL)."""
    env = {ENV_KILL: kill or "", ENV_TRACE: str(trace) if trace else ""}
    log = run_dir.parent / f"{run_dir.name}.child-error.txt"
    log.unlink(missing_ok=True)
    proc = ctx.Process(target=_child, args=(str(run_dir), str(cache), ds, env,
                                            None if snapshots is None else str(snapshots), str(log)))  # fmt: skip
    proc.start()
    proc.join(CHILD_TIMEOUT)
    if proc.is_alive():
        proc.kill()
        proc.join()
        raise AssertionError(f"child on {run_dir} ran over {CHILD_TIMEOUT} s (kill={kill})")
    if proc.exitcode not in (0, -9):
        detail = log.read_text() if log.exists() else "(no traceback)"
        raise AssertionError(f"child on {run_dir} failed (exit {proc.exitcode}, kill={kill}):\n{detail}")
    return int(proc.exitcode)


# -- in the parent: what a crash may leave, and what a finished run must be -------------
def metrics_lines(run_dir: Path) -> list[str]:
    path = run_dir / "metrics.jsonl"
    return path.read_text().splitlines() if path.exists() else []


def kb_rows(kb_dir: Path) -> dict[str, list[tuple[Any, ...]]]:
    """Every row of the knowledge base's tables (what two equal runs must share, byte for byte)."""
    conn = sqlite3.connect(f"{(kb_dir / 'kb.sqlite').resolve().as_uri()}?mode=ro", uri=True)
    try:
        rows = {
            t: conn.execute(f"SELECT * FROM {t} ORDER BY 1").fetchall()
            for t in ("generations", "blobs", "entries")
        }
    finally:
        conn.close()
    return rows


def latest_generation(run_dir: Path) -> int | None:
    if not (run_dir / "kb" / "kb.sqlite").exists():
        return None
    with KnowledgeBase(run_dir / "kb", readonly=True) as kb:
        return kb.latest


def check_crash_state(run_dir: Path, reference: list[str]) -> int | None:
    """What a SIGKILL may leave: the last committed generation whole, nothing later half there.

    Returns the last committed generation (None: nothing committed yet).
    """
    kb_dir = run_dir / "kb"
    if (kb_dir / "kb.sqlite").exists():
        report = verify(kb_dir)  # before any writer reopens it: leftovers of the dead commit show
        assert report.database == report.missing == report.corrupted == report.unexpected == (), str(report)
    latest = latest_generation(run_dir)
    last = latest or 0
    gens = sorted(int(p.stem[4:]) for p in (run_dir / "checkpoints").glob("gen_*.pt"))
    assert gens in (list(range(1, last + 1)), list(range(1, last))), (gens, latest)
    for g in gens:  # every checkpoint there is whole
        load_checkpoint(run_dir / "checkpoints" / f"gen_{g:03d}.pt", expected_config=DET_CFG, device="cpu")
    lines = metrics_lines(run_dir)
    assert len(lines) in (last, max(last - 1, 0)), (len(lines), latest)
    assert lines == reference[: len(lines)], "a metrics line written before the crash differs"
    for d in (run_dir / "filters").glob("gen_*"):  # a filter saved before its commit may exist, whole
        assert int(d.name[4:]) <= last + 1 and {p.name for p in d.iterdir()} == {"filter.pt", "filter.json"}
    return latest


def check_finished(run_dir: Path, reference_dir: Path) -> None:
    """A finished run equals the uninterrupted reference: metrics, knowledge base, weights; no leftovers."""
    assert metrics_lines(run_dir) == metrics_lines(reference_dir)
    report = verify(run_dir / "kb", decode=True)
    assert report.ok, str(report)
    assert kb_rows(run_dir / "kb") == kb_rows(reference_dir / "kb")
    ckpts = sorted(p.name for p in (run_dir / "checkpoints").iterdir())
    assert ckpts == sorted(p.name for p in (reference_dir / "checkpoints").iterdir()), ckpts
    last = ckpts[-1]
    a = load_checkpoint(run_dir / "checkpoints" / last, device="cpu")[0].state_dict()
    b = load_checkpoint(reference_dir / "checkpoints" / last, device="cpu")[0].state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), f"{last} differs"
    filters = sorted(p.name for p in (run_dir / "filters").iterdir())
    assert filters == sorted(p.name for p in (reference_dir / "filters").iterdir()), filters
    stray = [str(p.relative_to(run_dir)) for p in run_dir.rglob("*") if p.name.endswith(".tmp")]
    assert not stray, f"temporary files left: {stray}"
