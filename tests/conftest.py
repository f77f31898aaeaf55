"""Settings shared by every test directory that must be in place before any test starts a process."""

from __future__ import annotations

import multiprocessing

# One forkserver serves the whole test run: the first process pool of any test starts it, and the
# modules it preloads are fixed then (a later ``set_forkserver_preload`` has no effect). The crash
# children of tests/reliability (crashrun.forkserver) need torch and lcd preloaded: without it each
# child imports them afresh (measured: the default kill sweep 177 s instead of 71 s after
# tests/agents/test_backends.py's process pool had started the server). Modules that cannot be
# imported there are skipped by the server.
# the list of crashrun.forkserver
PRELOAD = ["__main__", "torch", "torch._dynamo", "lcd.lifelong", "lcd.sim", "crashrun"]
multiprocessing.set_forkserver_preload(PRELOAD)
