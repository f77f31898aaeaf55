"""Settings shared by every test directory that must be in place before any test starts a process."""

from __future__ import annotations

import multiprocessing

# One forkserver serves the whole test run: the first process pool of any test starts it, and the
# modules it preloads are fixed then (a later ``set_forkserver_preload`` has no effect). The crash
# children of tests/reliability (crashrun.forkserver) need torch and lcd preloaded: without it each
# child imports them afresh (2026-12-17, the default kill sweep after tests/agents/evaluation/test_backends.py's
# process pool had started the server: 177 s without this line, 62 s with it). The server skips the
# modules it cannot import. The list is crashrun.forkserver's.
PRELOAD = ["__main__", "torch", "torch._dynamo", "lcd.lifelong", "lcd.sim", "crashrun"]
multiprocessing.set_forkserver_preload(PRELOAD)
