"""Fixtures and settings shared by every test directory."""

from __future__ import annotations

import os

# One torch thread everywhere in the test session, child processes included: the tests run tiny
# networks, where a second thread only adds synchronisation, and on a shared 2-core machine two
# threads per process were measured 20x slower (docs/reliability.md, "Cost of the tests").
os.environ.setdefault("OMP_NUM_THREADS", "1")
# generation 1 runs at its own thread count (lcd.detect.generic.gen1_threads, 2 by default): one here too
os.environ.setdefault("LCD_GEN1_THREADS", "1")

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def shared_gen1_cache(tmp_path_factory: pytest.TempPathFactory) -> str:
    """One generation-1 detector cache for the whole session: each tiny room trains once.

    Under its own name for the directories whose ``gen1_cache`` is another (tests/reliability).
    """
    return str(tmp_path_factory.mktemp("gen1-cache-shared"))


@pytest.fixture(scope="session")
def gen1_cache(shared_gen1_cache: str) -> str:
    return shared_gen1_cache
