"""Fork safety of torch's CPU threads: a process forked after torch ran must not deadlock in its first torch call.

torch's CPU operators run on GNU OpenMP (libgomp) threads. libgomp keeps the
thread pool of a parallel region alive for the next one, and a forked child
inherits the pool's bookkeeping but none of its threads: the child's first
parallel region waits at a barrier for threads that do not exist, forever
(seen with gdb in ``gomp_team_barrier_wait_end``). Gymnasium's
``AsyncVectorEnv`` forks by default on Linux, and so does SB3's
``SubprocVecEnv(start_method="fork")``.

:func:`install` (called by ``import lcd_env``) registers two fork hooks:

- before a fork, the parent releases its OpenMP threads
  (``omp_pause_resource_all``, OpenMP 5.0); its next parallel region starts
  them again, so the parent keeps its thread count and its numbers;
- in the child, when that release failed (no libgomp symbol, or a fork from
  inside a parallel region), torch is held to one thread, the only count that
  cannot deadlock on the inherited pool.
"""

from __future__ import annotations

import ctypes
import os
import sys
from typing import Any

OMP_PAUSE_HARD = 2  # omp_pause_resource_t: release the threads and every resource of the runtime
_pause: Any = None  # libgomp's omp_pause_resource_all, once found
_released = True  # whether the last fork of this process released the OpenMP threads first
_installed = False


def _libgomp_paths() -> list[str]:
    """Paths of the GNU OpenMP runtimes loaded in this process (none without /proc: not Linux)."""
    try:
        with open("/proc/self/maps") as maps:
            fields = [line.split(None, 5) for line in maps if "libgomp" in line]
    except OSError:
        return []
    return sorted({f[5].strip() for f in fields if len(f) == 6 and f[5].startswith("/")})


def _find_pause() -> Any:
    """libgomp's ``omp_pause_resource_all``; None when libgomp is loaded without it; False when not loaded."""
    global _pause
    if _pause is not None:
        return _pause
    paths = _libgomp_paths()
    for path in paths:
        try:
            fn = ctypes.CDLL(path).omp_pause_resource_all
        except (OSError, AttributeError):
            continue
        fn.argtypes, fn.restype = [ctypes.c_int], ctypes.c_int
        _pause = fn
        return fn
    return None if paths else False


def release_openmp_threads() -> bool:
    """Stop this thread's GNU OpenMP pool so that a fork cannot inherit it; True when none is left.

    True also when torch is not imported or runs on another OpenMP runtime
    (LLVM's and Intel's handle fork themselves). The pool starts again at the
    next parallel region, with the same thread count.
    """
    if "torch" not in sys.modules:
        return True
    pause = _find_pause()
    if pause is False:
        return True
    return pause is not None and pause(OMP_PAUSE_HARD) == 0


def _before_fork() -> None:
    global _released
    _released = release_openmp_threads()


def _after_fork_in_child() -> None:
    if _released:
        return
    torch = sys.modules.get("torch")
    if torch is not None and torch.get_num_threads() > 1:
        torch.set_num_threads(1)


def install() -> None:
    """Register the fork hooks of this module (once per process)."""
    global _installed
    if not _installed:
        os.register_at_fork(before=_before_fork, after_in_child=_after_fork_in_child)
        _installed = True
