"""Shared by the reliability tests: the small dataset, the child processes, the uninterrupted reference."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import crashrun
import pytest


@dataclass(frozen=True)
class Reference:
    """An uninterrupted run, the fault points it reached, and copies of it after each generation."""

    run_dir: Path
    trace: list[str]  # every fault point reached, in order
    snapshots: Path  # gen1/, gen2/, gen3/: the run directory after each generation

    def segment(self, g: int) -> list[str]:
        """The fault points reached during generation ``g``, as a run resumed after g - 1 reaches them.

        Generation 1 starts at its "run.trained": before it, the reference trained generation 1
        into the cache, which every later child finds warm.
        """
        ends = [i for i, name in enumerate(self.trace) if name == "run.metrics_written"]
        start = self.trace.index("run.trained") if g == 1 else ends[g - 2] + 1
        return self.trace[start : ends[g - 1] + 1]


@pytest.fixture(scope="session")
def small_dataset():
    return crashrun.small_dataset()


@pytest.fixture(scope="session")
def ctx() -> Any:
    return crashrun.forkserver()


@pytest.fixture(scope="session")
def gen1_cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("gen1-cache")


@pytest.fixture(scope="session")
def reference(ctx, small_dataset, gen1_cache, tmp_path_factory) -> Reference:
    """One child: trains generation 1 into the cache, then the run, traced, copied between its steps."""
    base = tmp_path_factory.mktemp("reference")
    trace = base / "trace.txt"
    assert (
        crashrun.run_child(
            ctx, base / "run", gen1_cache, small_dataset, trace=trace, snapshots=base / "snaps"
        )
        == 0
    )
    ref = Reference(base / "run", trace.read_text().splitlines(), base / "snaps")
    assert ref.trace.count("train.gen1") == crashrun.DET_CFG.gen1_iterations  # trained, not found cached
    assert sorted(p.name for p in ref.snapshots.iterdir()) == ["gen1", "gen2", "gen3"]
    return ref
