"""The one experiment harness: independent units of work -> one JSON record each, resumable.

``lcd paper`` (:mod:`lcd.experiments.jobs`), ``lcd compare``
(:mod:`agents.evaluation.compare`) and the protocol tool
(:mod:`lcd.experiments.protocol`) each have a list of units (a method on a
dataset and seed, an episode) whose records do not depend on one another:

- :class:`RecordStore`: where a unit's record lives, its atomic write, its
  read-back (an unreadable file is refused by name) and, when the store has an
  ``identity``, the check that a record was made under the current settings
  (refused naming the keys that differ);
- an executor runs ``work(unit)`` for every unit and yields ``(unit, record)``
  as they finish: :class:`InProcess` one after the other, :class:`ProcessPool`
  in a local process pool (``forkserver`` or ``spawn``); Ray's lives in
  :mod:`agents.evaluation.backends` (``lcd`` never imports ray);
- :meth:`RecordStore.run`: the units without a record through an executor, each
  record written the moment it arrives, so an interrupted run resumes where it
  stopped and a second one only reads (:meth:`RecordStore.split`).
"""

from __future__ import annotations

import json
import multiprocessing
from collections.abc import Callable, Hashable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar

from lcd.atomic import write_text_atomic

__all__ = ["Executor", "InProcess", "ProcessPool", "RecordStore", "differing_keys", "write_record"]

U = TypeVar("U", bound=Hashable)
Record = dict[str, Any]


class Executor(Protocol):
    """Runs ``work`` on every unit; ``(unit, work(unit))`` in the order they finish."""

    @property
    def name(self) -> str:
        """What the progress bar and messages call it ("inprocess", "pool", ...)."""
        ...

    def __call__(self, work: Callable[[U], Record], units: Sequence[U]) -> Iterator[tuple[U, Record]]: ...


@dataclass(frozen=True)
class InProcess:
    """One unit after the other, in this process, in the order given."""

    name: str = "inprocess"

    def __call__(self, work: Callable[[U], Record], units: Sequence[U]) -> Iterator[tuple[U, Record]]:
        for unit in units:
            yield unit, work(unit)


@dataclass(frozen=True)
class ProcessPool:
    """``workers`` processes of a local pool started by ``start_method``; ``work`` and units must pickle.

    ``forkserver`` or ``spawn``: a process forked from one that ran torch hangs in its first torch call.
    """

    workers: int
    start_method: str
    name: str = "pool"

    def __call__(self, work: Callable[[U], Record], units: Sequence[U]) -> Iterator[tuple[U, Record]]:
        ctx = multiprocessing.get_context(self.start_method)
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx) as pool:
            pending = {pool.submit(work, u): u for u in units}
            try:
                while pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        yield pending.pop(fut), fut.result()
            finally:  # interrupted: what has not started is not wanted any more
                for fut in pending:
                    fut.cancel()


def write_record(path: Path, record: Any) -> None:
    """``record`` as indented JSON at ``path`` (folders made), atomically and durably."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(record, indent=1))


def _json_native(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` as a record read back holds it (tuples as lists, keys as strings)."""
    return dict(json.loads(json.dumps(data)))


def differing_keys(got: dict[str, Any], want: dict[str, Any]) -> list[str]:
    """The keys of either mapping whose values differ (a missing key counts as None), sorted."""
    return sorted(k for k in set(got) | set(want) if got.get(k) != want.get(k))


@dataclass(frozen=True)
class RecordStore(Generic[U]):
    """One JSON record per unit: where, written how, read back with which checks.

    With ``identity``, a record holds ``identity(unit)`` under ``key``; read
    back, one holding something else is refused naming the keys that differ,
    one holding nothing there is refused when ``require`` (else read as it is:
    the caller may warn). ``aliases(unit)``: older paths of the unit's record,
    read when the current one does not exist. ``noun`` and ``hint`` (what to do about a refused one) word the errors.
    """

    path: Callable[[U], Path]
    identity: Callable[[U], dict[str, Any]] | None = None
    key: str = "identity"
    require: bool = True
    aliases: Callable[[U], Sequence[Path]] | None = None
    noun: str = "unit"
    hint: str = "delete it to rerun"

    def find(self, unit: U) -> Path | None:
        """The file holding ``unit``'s record (its path, else the first alias that exists), or None."""
        paths = [self.path(unit), *(self.aliases(unit) if self.aliases else ())]
        return next((p for p in paths if p.exists()), None)

    def read(self, unit: U) -> Record | None:
        """``unit``'s record, checked; None when it has none. ValueError naming the file when refused."""
        path = self.find(unit)
        if path is None:
            return None
        try:
            record = json.loads(path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(
                f"{path}: not a readable {self.noun} record ({exc}); delete it to rerun"
            ) from None
        if not isinstance(record, dict):
            raise ValueError(
                f"{path}: not a readable {self.noun} record (not a JSON object); delete it to rerun"
            )
        got = record.get(self.key)
        if got is not None and not isinstance(got, dict):
            raise ValueError(
                f"{path}: not a readable {self.noun} record ({self.key!r} is not a JSON object); delete it to rerun"
            )
        if self.identity is not None and (got is not None or self.require):
            self.check(path, got or {}, self.identity(unit))
        return record

    def check(self, path: Path, got: dict[str, Any], want: dict[str, Any]) -> None:
        """Refuse (ValueError) a record at ``path`` holding ``got`` where ``want`` is wanted."""
        want = _json_native(want)
        if got != want:
            diff = "; ".join(
                f"{k}: recorded {got.get(k)!r}, now {want.get(k)!r}" for k in differing_keys(got, want)
            )
            raise ValueError(
                f"{path}: this {self.noun} was recorded under other settings ({diff}); {self.hint}"
            )

    def write(self, unit: U, record: Record) -> Record:
        """Write ``record`` as ``unit``'s (atomically) and return it."""
        write_record(self.path(unit), record)
        return record

    def split(self, units: Sequence[U]) -> tuple[dict[U, Record], list[U]]:
        """(the records of the units that have one, checked; the units still to run, in order)."""
        done: dict[U, Record] = {}
        todo: list[U] = []
        for unit in units:
            record = self.read(unit)
            if record is None:
                todo.append(unit)
            else:
                done[unit] = record
        return done, todo

    def run(
        self,
        units: Sequence[U],
        work: Callable[[U], Record],
        executor: Executor | None = None,
        *,
        stamp: bool = True,
        progress: str | None = None,
        label: Callable[[U], str] = str,
    ) -> Iterator[tuple[U, Record]]:
        """``work`` on every unit in ``executor`` (default in-process); each record written as it arrives.

        ``stamp``: the unit's identity is added under ``key`` (last) before the
        write. ``progress``: a progress bar with this description, ``label(unit)``
        naming the unit that finished last. Yields (unit, record as written).
        """
        from tqdm.auto import tqdm

        runner = executor or InProcess()
        bar = tqdm(total=len(units), desc=progress, disable=progress is None)
        try:
            for unit, record in runner(work, units):
                if stamp and self.identity is not None:
                    record = {**record, self.key: _json_native(self.identity(unit))}
                yield unit, self.write(unit, record)
                bar.set_postfix_str(label(unit))
                bar.update()
        finally:
            bar.close()
