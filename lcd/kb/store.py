"""The knowledge base: an SQLite index (WAL) plus content-addressed PNG blobs, versioned by generation.

Layout of a knowledge base directory ``DIR``::

    DIR/kb.sqlite            the index (plus kb.sqlite-wal / -shm while open)
    DIR/kb.lock              held (flock) by the one process that has it open for writing
    DIR/blobs/ab/<sha256>.png

``KnowledgeBase.commit`` runs the crash-safe commit sequence of
:mod:`lcd.kb.commit`; a writable open removes what an interrupted one left
(temporary files, blobs that no committed row names).
"""

from __future__ import annotations

import fcntl
import functools
import json
import logging
import os
import sqlite3
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lcd.faults import fault_point
from lcd.kb import schema
from lcd.kb.blob_cache import DEFAULT_BLOB_CACHE_BYTES, BlobCache
from lcd.kb.blobs import fsync_dir, read_blob, scan_blobs
from lcd.kb.commit import FAULT_STEPS, GenerationInfo, StagedGeneration, no_fault, stage_generation
from lcd.kb.errors import GenerationError, KnowledgeBaseError, LockedError
from lcd.kb.rows import BLOB_COLUMNS, COLUMNS, row_entry
from lcd.kb.types import DETECTED_SOURCES, KINDS, PRIOR_SOURCES, Entry

__all__ = ["BLOBS", "DB_NAME", "FAULT_STEPS", "CleanupReport", "GenerationInfo", "KnowledgeBase"]

DB_NAME = "kb.sqlite"
LOCK_NAME = "kb.lock"
BLOBS = "blobs"
SOURCES = ("reference", *PRIOR_SOURCES, *DETECTED_SOURCES)
log = logging.getLogger("lcd.kb")


@dataclass(frozen=True)
class CleanupReport:
    """Files a writable open removed: left by a commit that never completed."""

    temp_files: tuple[str, ...]  # interrupted blob writes
    orphan_blobs: tuple[str, ...]  # blob files that no committed row names

    @property
    def count(self) -> int:
        return len(self.temp_files) + len(self.orphan_blobs)


class KnowledgeBase:
    """A persistent, versioned store of reference frames, generic priors and detected priors.

    Open with ``KnowledgeBase(path, create=True)`` (or as a context manager).
    A writable open takes an exclusive lock (one writer per directory) and
    removes what an interrupted commit left behind (see ``cleanup``);
    ``readonly=True`` takes no lock and changes nothing.

    Args:
        root: the knowledge base directory.
        create: create an empty knowledge base when ``root`` holds none.
        readonly: open for reading only.
        blob_cache_bytes: decoded blobs kept in memory for later reads (0: none);
            a cached blob was hash-checked when it was first read.

    Raises:
        KnowledgeBaseError: ``root`` is not a knowledge base (and ``create`` is False),
            or its database cannot be read.
        SchemaVersionError: the database has another schema version.
        LockedError: another process has it open for writing.
    """

    def __init__(
        self,
        root: str | os.PathLike[str],
        *,
        create: bool = False,
        readonly: bool = False,
        blob_cache_bytes: int = DEFAULT_BLOB_CACHE_BYTES,
    ) -> None:
        self.root = Path(root)
        self._blobs = BlobCache(blob_cache_bytes)
        self.db_path = self.root / DB_NAME
        self.blobs_dir = self.root / BLOBS
        self.readonly = readonly
        self._lock_fd: int | None = None
        self._conn: sqlite3.Connection | None = None
        if create and not readonly:
            self.root.mkdir(parents=True, exist_ok=True)
        elif not self.db_path.is_file():
            raise KnowledgeBaseError(f"{self.root}: not a knowledge base ({self.db_path} is missing)")
        try:
            if not readonly:
                self._lock()
            self._conn = schema.connect(self.db_path, readonly)
            if create and not readonly and schema.is_empty(self._conn):
                self.blobs_dir.mkdir(exist_ok=True)
                schema.initialize(self._conn)
                fsync_dir(self.root)
            self.meta = schema.check_schema(self._conn, self.db_path)
            self.cleanup = CleanupReport((), ()) if readonly else self._cleanup()
        except BaseException:
            self.close()
            raise

    # -- lifecycle ------------------------------------------------------------------------
    def _lock(self) -> None:
        fd = os.open(self.root / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise LockedError(
                f"{self.root}: open for writing by another process ({LOCK_NAME} is locked)"
            ) from None
        self._lock_fd = fd

    def close(self) -> None:
        """Close the database, release the write lock and drop the cached blobs (idempotent)."""
        self._blobs.clear()
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> KnowledgeBase:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def conn(self) -> sqlite3.Connection:
        if self._conn is None:
            raise KnowledgeBaseError(f"{self.root}: the knowledge base is closed")
        return self._conn

    def _query(self, sql: str, params: Iterable[Any] = ()) -> list[tuple[Any, ...]]:
        try:
            return self.conn.execute(sql, tuple(params)).fetchall()
        except sqlite3.DatabaseError as exc:
            raise KnowledgeBaseError(f"{self.db_path}: query failed ({exc})") from None

    # -- generations ---------------------------------------------------------------------
    @property
    def latest(self) -> int | None:
        """The last committed generation, None before the first commit."""
        return self._query("SELECT max(generation) FROM generations")[0][0]

    def generations(self) -> list[GenerationInfo]:
        """Every committed generation, oldest first."""
        rows = self._query(
            "SELECT generation, policy, note, n_reference, n_prior, n_detected FROM generations ORDER BY generation"
        )
        out = []
        for g, policy, note, *counts in rows:
            try:
                parsed = json.loads(note)
                if not isinstance(parsed, dict):
                    raise ValueError(f"a note is a JSON object, got {type(parsed).__name__}")
            except (TypeError, ValueError) as exc:
                raise KnowledgeBaseError(
                    f"{self.db_path}: generation {g}: note is not valid JSON ({exc})"
                ) from None
            out.append(GenerationInfo(g, policy, parsed, dict(zip(KINDS, counts))))
        return out

    def _resolve(self, generation: int | None) -> int | None:
        if generation is None:
            return self.latest
        committed = [g for (g,) in self._query("SELECT generation FROM generations ORDER BY generation")]
        if generation not in committed:
            raise GenerationError(
                f"{self.root}: generation {generation!r} was never committed (committed: {committed or 'none'})"
            )
        return generation

    # -- reading -----------------------------------------------------------------------------
    def _where(
        self, generation: int | None, kind: str | None, source: str | None, since: int | None = None
    ) -> tuple[str, list[Any]]:
        if since is not None and (not isinstance(since, int) or isinstance(since, bool)):
            raise ValueError(f"since must be an int generation or None, got {since!r}")
        if kind is not None and kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        if source is not None and source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
        g = self._resolve(generation)
        clauses = ["generation <= ?"]
        params: list[Any] = [-1 if g is None else g]
        if since is not None:
            clauses.append("generation >= ?")
            params.append(since)
        for column, value in (("kind", kind), ("source", source)):
            if value is not None:
                clauses.append(f"{column} = ?")
                params.append(value)
        return " AND ".join(clauses), params

    def count(
        self,
        generation: int | None = None,
        kind: str | None = None,
        source: str | None = None,
        since: int | None = None,
    ) -> int:
        """How many entries ``entries`` would return, without reading any blob."""
        where, params = self._where(generation, kind, source, since)
        return int(self._query(f"SELECT count(*) FROM entries WHERE {where}", params)[0][0])

    def entries(
        self,
        generation: int | None = None,
        kind: str | None = None,
        source: str | None = None,
        since: int | None = None,
    ) -> list[Entry]:
        """Every entry committed at generations <= ``generation`` (default: the latest), in commit order.

        Args:
            generation: a committed generation, or None for the latest.
            kind: only entries of this kind ("reference", "prior", "detected").
            source: only entries of this source ("reference", "generic", "coco", "detected", "rejected").
            since: only entries committed at generations >= ``since`` (None: from the first);
                only the selected entries' blobs are read.

        Raises:
            GenerationError: ``generation`` was never committed.
            BlobError: a blob file is missing or corrupted (the message names it).
            KnowledgeBaseError: a row is malformed (the message names it).
        """
        where, params = self._where(generation, kind, source, since)
        names = ["id", *COLUMNS]
        rows = self._query(f"SELECT {', '.join(names)} FROM entries WHERE {where} ORDER BY id", params)
        named = sorted({row[i] for row in rows for i, n in enumerate(names) if n in BLOB_COLUMNS and row[i]})
        shapes: dict[str, tuple[str, tuple[int, int]]] = {}
        for start in range(0, len(named), 500):  # only the blob rows these entries name
            chunk = named[start : start + 500]
            query = f"SELECT sha256, kind, height, width FROM blobs WHERE sha256 IN ({', '.join('?' * len(chunk))})"
            shapes.update((sha, (k, (h, w))) for sha, k, h, w in self._query(query, chunk))
        return [self._entry(dict(zip(names, row)), shapes) for row in rows]

    def _entry(self, row: dict[str, Any], shapes: dict[str, tuple[str, tuple[int, int]]]) -> Entry:
        owner = f"entry {row['id']} (generation {row['generation']}, {row['kind']})"
        arrays: dict[str, np.ndarray] = {}
        for column, blob_kind in BLOB_COLUMNS.items():
            sha = row[column]
            if sha is None:
                continue
            if sha not in shapes or shapes[sha][0] != blob_kind:
                raise KnowledgeBaseError(
                    f"{self.db_path}: {owner} column {column} names blob {sha}, which is not a {blob_kind} blob row"
                )
            read = functools.partial(
                read_blob, self.blobs_dir, sha, blob_kind, shapes[sha][1], f"{owner} column {column}"
            )
            arrays[column] = self._blobs.get(sha, blob_kind, read)
        try:
            return row_entry(row, arrays)
        except (KeyError, TypeError, ValueError) as exc:
            raise KnowledgeBaseError(f"{self.db_path}: {owner} is malformed: {exc}") from None

    # -- committing ---------------------------------------------------------------------------
    def commit(
        self,
        generation: int,
        entries: Iterable[Entry],
        *,
        policy: str,
        note: dict[str, Any] | None = None,
        _fault: Callable[[str], None] | None = None,
    ) -> GenerationInfo:
        """Add ``entries`` as ``generation``, atomically: all of them or, on any failure, none.

        Args:
            generation: an int greater than every committed generation.
            entries: new entries (``generation`` None or equal to it, ``entry_id`` None).
            policy: name of the admission policy (or step) that committed them.
            note: a free JSON-native note stored with the generation.
            _fault: test hook, called with each step name of ``FAULT_STEPS``;
                whatever it raises aborts the commit there.

        Raises:
            GenerationError: ``generation`` is not greater than the latest one.
            ValueError / TypeError: an entry or the note is invalid (nothing was written).
            CommitError: writing failed (e.g. disk full); the knowledge base
                is still at its previous generation. The cause is chained.
        """
        with self.stage(generation, entries, policy=policy, note=note, _fault=_fault) as staged:
            return staged.commit()

    @contextmanager
    def stage(
        self,
        generation: int,
        entries: Iterable[Entry],
        *,
        policy: str,
        note: dict[str, Any] | None = None,
        _fault: Callable[[str], None] | None = None,
    ) -> Iterator[StagedGeneration]:
        """:meth:`commit` in two steps: inside the ``with`` block the generation is staged (reads through
        this object already see it), ``staged.commit()`` makes it durable.

        Whatever the block raises rolls the generation back (the knowledge base
        stays at its previous generation; an ``OSError`` is raised as a
        ``CommitError``) and propagates; a block that ends without
        ``staged.commit()`` rolls it back too. Raises as :meth:`commit` does.
        """
        if self.readonly:
            raise KnowledgeBaseError(f"{self.root}: opened read-only, cannot commit")
        staged = stage_generation(self.conn, self.root, generation, list(entries), policy=policy, note=note,
                                  fault=_fault or no_fault)  # fmt: skip
        try:
            yield staged
        except BaseException as exc:
            if staged.committed:
                raise
            staged.abort(exc)
        if not staged.committed:
            staged.abort()

    def _cleanup(self) -> CleanupReport:
        """Delete temporary files and blob files that no committed row names; log what was removed."""
        if not self.blobs_dir.is_dir():
            raise KnowledgeBaseError(f"{self.root}: the blobs folder {self.blobs_dir} is missing")
        known = {sha for (sha,) in self._query("SELECT sha256 FROM blobs")}
        scan = scan_blobs(self.blobs_dir, known)
        for path in scan.temp_files + scan.orphans:
            path.unlink()
            fault_point("kb.cleanup")
        for folder in sorted({p.parent for p in scan.temp_files + scan.orphans}):
            fsync_dir(folder)
        if scan.temp_files or scan.orphans:
            log.warning(
                "%s: removed %d temporary file(s) and %d orphan blob(s) left by an interrupted commit",
                self.root,
                len(scan.temp_files),
                len(scan.orphans),
            )
        return CleanupReport(tuple(map(str, scan.temp_files)), tuple(map(str, scan.orphans)))
