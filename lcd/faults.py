"""Named fault points: kill this process with SIGKILL at a chosen point, for crash tests.

Code that must survive a crash marks its critical moments with
``fault_point(name)``. The call costs two environment lookups and does nothing
else unless one of two variables is set:

- ``LCD_FAULT_KILL="NAME:K"`` sends SIGKILL to this process the K-th time it
  reaches point ``NAME`` (K >= 1): no ``finally``, no ``atexit``, no flush, as
  the OOM killer or a power cut (less the page cache) would stop it.
- ``LCD_FAULT_TRACE=PATH`` appends the name of every point reached to
  ``PATH``, one a line, written before any kill, so a test learns how often
  each point is reached in an uninterrupted run and where to aim.

Counts are per process (a forked child starts from zero). Every name must be
one of ``POINTS``: a misspelt point or a malformed variable raises
``ValueError`` instead of never firing.

Example::

    LCD_FAULT_KILL=kb.before_commit:2 lcd paper --preset tiny ...   # dies in the 2nd commit
"""

from __future__ import annotations

import os
import signal
import threading

__all__ = ["ENV_KILL", "ENV_TRACE", "POINTS", "fault_point", "parse_kill"]

ENV_KILL = "LCD_FAULT_KILL"
ENV_TRACE = "LCD_FAULT_TRACE"

POINTS: dict[str, str] = {
    # training (lcd.detect.train)
    "train.gen1": "after each optimiser step of generation-1 training",
    "train.retrain": "after each optimiser step of decoder retraining",
    # detection (lcd.detect.train.predict: observing a drive, evaluating a round)
    "detect.predict": "after each batch of change probabilities",
    # knowledge-base commit (lcd.kb.commit; the steps of lcd.kb.FAULT_STEPS)
    "kb.blob_temp_written": "a new blob's temporary file written and fsynced (once per blob)",
    "kb.blob_written": "a new blob renamed into place (once per blob)",
    "kb.blobs_synced": "every new blob and its folder durable, no row written yet",
    "kb.rows_inserted": "the generation's rows inserted, transaction open",
    "kb.before_commit": "the staged generation's work done (the loop's training), just before COMMIT",
    "kb.committed": "COMMIT returned: the generation is durable",
    "kb.cleanup": "a writable open removed one file left by an interrupted commit",
    # checkpoint writing (lcd.detect.checkpoint.save_checkpoint)
    "checkpoint.temp_written": "the checkpoint's temporary file written and fsynced",
    "checkpoint.replaced": "the temporary file renamed onto the checkpoint, folder not yet fsynced",
    # the lifelong loop (lcd.lifelong.run)
    "run.admitted": "apply() entered: the drive observed, the policy decided",
    "run.filter_fitted": "the prior filter of the new generation fitted and saved",
    "run.trained": "the new generation's detector trained (its commit still open)",
    "run.checkpoint_saved": "the new generation's checkpoint saved, not yet evaluated",
    "run.metrics_temp": "metrics.jsonl's temporary file written, not yet renamed",
    "run.metrics_written": "the generation's metrics line durable: the generation is complete",
}

_lock = threading.Lock()
_counts: dict[str, int] = {}
_pid = os.getpid()


def parse_kill(spec: str) -> tuple[str, int]:
    """``"NAME:K"`` -> ``(NAME, K)``; ValueError naming the variable when malformed."""
    name, sep, k = spec.rpartition(":")
    if not sep or name not in POINTS or not k.isdigit() or int(k) < 1:
        raise ValueError(
            f"{ENV_KILL}={spec!r}: expected NAME:K with K >= 1 and NAME one of {', '.join(POINTS)}"
        )
    return name, int(k)


def fault_point(name: str) -> None:
    """Mark a point a crash test may kill at (see the module docstring); free when not armed."""
    kill = os.environ.get(ENV_KILL)
    trace = os.environ.get(ENV_TRACE)
    if not kill and not trace:
        return
    if name not in POINTS:
        raise ValueError(f"fault point {name!r} is not registered in lcd.faults.POINTS")
    global _pid
    with _lock:
        if os.getpid() != _pid:  # a forked child counts from zero
            _counts.clear()
            _pid = os.getpid()
        n = _counts[name] = _counts.get(name, 0) + 1
        if trace:
            with open(trace, "a", encoding="utf-8") as fh:
                fh.write(name + "\n")
        if kill and parse_kill(kill) == (name, n):
            os.kill(os.getpid(), signal.SIGKILL)
