"""Settings and fixtures shared by every test directory (the settings before any test starts a process)."""

from __future__ import annotations

import multiprocessing

import pytest

# One forkserver serves the whole test run: the first process pool of any test starts it, and the
# modules it preloads are fixed then (a later ``set_forkserver_preload`` has no effect). The crash
# children of tests/reliability (crashrun.forkserver) need torch and lcd preloaded: without it each
# child imports them afresh (2026-12-17, the default kill sweep after tests/agents/evaluation/test_backends.py's
# process pool had started the server: 177 s without this line, 62 s with it). The server skips the
# modules it cannot import. The list is crashrun.forkserver's.
PRELOAD = ["__main__", "torch", "torch._dynamo", "lcd.lifelong", "lcd.sim", "crashrun"]
multiprocessing.set_forkserver_preload(PRELOAD)


@pytest.fixture()
def one_thread():
    """Torch on one thread for the test (reproducible sums, the generation-1 cache key's count, a shared CPU)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
