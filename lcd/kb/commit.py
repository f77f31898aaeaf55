"""The commit sequence: one generation into the knowledge base, all of it or nothing.

Steps, in order (each name is passed to the ``fault`` hook, so tests can
raise, or kill the process, at any of them):

1. validate the generation number, the entries and the note; encode every
   distinct array as PNG bytes and name it by their SHA-256 (nothing on disk yet);
2. write every blob that is not stored yet to a temporary file and fsync it
   ("blob_temp_written", once per blob);
3. rename each into place ("blob_written", once per blob), then fsync every
   blob folder that changed ("blobs_synced");
4. ``BEGIN IMMEDIATE``; insert the generation row, the new blob rows, the
   entry rows and their digest (:mod:`lcd.kb.digest`) ("rows_inserted"): the
   generation is *staged* (:class:`StagedGeneration`). Reads through the same
   connection see it; the caller may work on it (the lifelong loop trains the
   generation's detector from it, so a diverged training commits nothing) and
   veto it by raising;
5. :meth:`StagedGeneration.commit` ("before_commit"); ``COMMIT`` ("committed").

Each step is also an :func:`lcd.faults.fault_point` named ``kb.<step>``, so a
crash test can SIGKILL a real process at any of them.

A blob is durable before any row names it, and every row of the generation
becomes visible at the one COMMIT, so a crash at any point leaves the
knowledge base at its previous generation, with at most some temporary
files and orphan blobs, which the next writable open removes. A failure
that raises (rather than kills) rolls back and removes those files at once.
"""

from __future__ import annotations

import json
import logging
import sqlite3
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lcd.faults import fault_point
from lcd.kb.blobs import blob_path, write_blobs
from lcd.kb.digest import digest_key, generation_digest
from lcd.kb.errors import CommitError, GenerationError
from lcd.kb.rows import COLUMNS, Blob, dumps, encode_entries
from lcd.kb.types import ENTRY_TYPES, KINDS, Entry

__all__ = [
    "FAULT_STEPS",
    "GenerationInfo",
    "StagedGeneration",
    "commit_generation",
    "no_fault",
    "stage_generation",
]

# the steps of a commit, in order, as passed to its fault hook ("blob_*" once per new blob)
FAULT_STEPS = (
    "blob_temp_written",
    "blob_written",
    "blobs_synced",
    "rows_inserted",
    "before_commit",
    "committed",
)

log = logging.getLogger("lcd.kb")


def no_fault(step: str) -> None:
    """The default fault hook: does nothing."""


@dataclass(frozen=True)
class GenerationInfo:
    """What one committed generation added."""

    generation: int
    policy: str  # name of the policy (or step) that committed it
    note: dict[str, Any]  # free JSON note
    counts: dict[str, int]  # entries added, by kind (every kind present, zeros included)

    @property
    def n_entries(self) -> int:
        return sum(self.counts.values())


def _latest(conn: sqlite3.Connection) -> int | None:
    return conn.execute("SELECT max(generation) FROM generations").fetchone()[0]


def _check_next(root: Path, latest: int | None, generation: Any) -> None:
    if not isinstance(generation, int) or isinstance(generation, bool) or generation < 0:
        raise GenerationError(f"{root}: a generation is an int >= 0, got {generation!r}")
    if latest is not None and generation == latest:
        raise GenerationError(f"{root}: generation {generation} is already committed")
    if latest is not None and generation < latest:
        raise GenerationError(
            f"{root}: generations are committed in increasing order: {generation} after {latest}"
        )


def _counts(generation: int, entries: list[Entry]) -> dict[str, int]:
    counts = dict.fromkeys(KINDS, 0)
    for i, entry in enumerate(entries):
        if not isinstance(entry, tuple(ENTRY_TYPES.values())):
            raise TypeError(f"entries[{i}] is a {type(entry).__name__}, not a knowledge base entry")
        if entry.entry_id is not None:
            raise ValueError(
                f"entries[{i}] is already committed (entry {entry.entry_id}); entries are immutable"
            )
        if entry.generation not in (None, generation):
            raise ValueError(f"entries[{i}] says generation {entry.generation}, committed as {generation}")
        counts[entry.kind] += 1
    return counts


def _note_json(policy: Any, note: Any) -> str:
    if not isinstance(policy, str) or not policy:
        raise ValueError(f"commit policy must be a non-empty str, got {policy!r}")
    note = {} if note is None else note
    try:
        ok = isinstance(note, dict) and json.loads(dumps(note)) == note
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"commit note must be a JSON-native dict, got {note!r}")
    return dumps(note)


def _stored(conn: sqlite3.Connection, blobs_dir: Path, sha: str) -> bool:
    """True when blob ``sha`` has a committed row and its file exists (a missing file is written again)."""
    known = conn.execute("SELECT 1 FROM blobs WHERE sha256 = ?", (sha,)).fetchone()
    return known is not None and blob_path(blobs_dir, sha).is_file()


def _insert(
    conn: sqlite3.Connection,
    info: GenerationInfo,
    note_json: str,
    rows: list[dict[str, Any]],
    new: dict[str, Blob],
    fault: Callable[[str], None],
) -> None:
    conn.execute("BEGIN IMMEDIATE")
    conn.execute(
        "INSERT INTO generations (generation, policy, note, n_reference, n_prior, n_detected) VALUES (?, ?, ?, ?, ?, ?)",
        (info.generation, info.policy, note_json, *(info.counts[k] for k in KINDS)),
    )
    conn.executemany(
        "INSERT OR IGNORE INTO blobs (sha256, kind, height, width, nbytes, generation) VALUES (?, ?, ?, ?, ?, ?)",
        [(b.sha256, b.kind, b.height, b.width, len(b.data), info.generation) for b in new.values()],
    )
    conn.executemany(
        f"INSERT INTO entries ({', '.join(COLUMNS)}) VALUES ({', '.join('?' * len(COLUMNS))})",
        [tuple(row[c] for c in COLUMNS) for row in rows],
    )
    conn.execute(
        "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
        (digest_key(info.generation), generation_digest(conn, info.generation)),
    )
    fault("rows_inserted")


def _abort(conn: sqlite3.Connection, root: Path, new: dict[str, Blob]) -> None:
    """Roll back, then remove the new blob files that no committed row names."""
    try:
        if conn.in_transaction:
            conn.execute("ROLLBACK")
        for sha in new:
            if conn.execute("SELECT 1 FROM blobs WHERE sha256 = ?", (sha,)).fetchone() is None:
                blob_path(root / "blobs", sha).unlink(missing_ok=True)
    except (OSError, sqlite3.Error) as exc:  # the next writable open cleans up
        log.warning("%s: could not clean up after a failed commit (%s); the next open will", root, exc)


class StagedGeneration:
    """A generation whose rows are inserted in the open transaction of ``conn``, not committed yet.

    Reads through the same connection already see it. :meth:`commit` makes it
    durable; :meth:`abort` (or any failure in :meth:`commit`) rolls it back
    and removes its new blob files, leaving the store at its previous generation.
    """

    def __init__(self, conn: sqlite3.Connection, root: Path, info: GenerationInfo, new: dict[str, Blob],
                 step: Callable[[str], None], at: str) -> None:  # fmt: skip
        self.conn, self.root, self.info = conn, root, info
        self._new, self._step, self._at = new, step, at
        self.committed = False
        self._closed = False  # committed or rolled back

    def commit(self) -> GenerationInfo:
        """COMMIT: the generation becomes visible to every reader, all of it at once."""
        if self.committed:
            raise RuntimeError(f"{self.root}: generation {self.info.generation} is already committed")
        if self._closed:
            raise RuntimeError(f"{self.root}: generation {self.info.generation} was rolled back")
        try:
            self._step("before_commit")
            self.conn.execute("COMMIT")
        except BaseException as exc:
            self.abort(exc)
        self.committed = self._closed = True
        self._step("committed")
        return self.info

    def abort(self, exc: BaseException | None = None) -> None:
        """Roll back; then raise ``exc`` (an ``OSError`` or SQLite error as a ``CommitError``; any other
        exception with a note that the store is still at its previous generation), if given. Once rolled
        back, a further call only raises ``exc`` as it is."""
        if self._closed:
            if exc is not None:
                raise exc
            return
        self._closed = True
        _abort(self.conn, self.root, self._new)
        if exc is None:
            return
        g = self.info.generation
        if isinstance(exc, (OSError, sqlite3.Error)):
            raise CommitError(
                f"{self.root}: commit of generation {g} failed ({exc}); the knowledge base is still at {self._at}"
            ) from exc
        if isinstance(exc, Exception):
            exc.add_note(
                f"{self.root}: commit of generation {g} rolled back; the knowledge base is still at {self._at}"
            )
        raise exc


def stage_generation(
    conn: sqlite3.Connection,
    root: Path,
    generation: int,
    entries: list[Entry],
    *,
    policy: str,
    note: dict[str, Any] | None,
    fault: Callable[[str], None] = no_fault,
) -> StagedGeneration:
    """Run the commit sequence for ``entries`` as ``generation`` on the open database ``conn`` of ``root``
    up to the COMMIT (steps 1-4); :meth:`StagedGeneration.commit` finishes it.

    Raises:
        GenerationError: ``generation`` is not greater than the latest one.
        ValueError / TypeError: an entry, the policy or the note is invalid (nothing was written).
        CommitError: an OSError or SQLite error on the way (e.g. ENOSPC); the
            store is at its previous generation and the error is the ``__cause__``.
    """
    latest = _latest(conn)
    _check_next(root, latest, generation)
    note_json = _note_json(policy, note)
    info = GenerationInfo(generation, policy, json.loads(note_json), _counts(generation, entries))
    rows, blobs = encode_entries(entries, generation)
    blobs_dir = root / "blobs"
    new = {sha: b for sha, b in blobs.items() if not _stored(conn, blobs_dir, sha)}

    def step(name: str) -> None:
        fault_point(f"kb.{name}")
        fault(name)

    staged = StagedGeneration(
        conn, root, info, new, step, "no generation" if latest is None else f"generation {latest}"
    )
    try:
        if new:
            write_blobs(blobs_dir, {sha: b.data for sha, b in new.items()}, step)
        step("blobs_synced")
        _insert(conn, info, note_json, rows, new, step)
    except BaseException as exc:
        staged.abort(exc)
    return staged


def commit_generation(
    conn: sqlite3.Connection,
    root: Path,
    generation: int,
    entries: list[Entry],
    *,
    policy: str,
    note: dict[str, Any] | None,
    fault: Callable[[str], None] = no_fault,
) -> GenerationInfo:
    """:func:`stage_generation`, then :meth:`StagedGeneration.commit`: all of ``entries`` or nothing."""
    return stage_generation(conn, root, generation, entries, policy=policy, note=note, fault=fault).commit()
