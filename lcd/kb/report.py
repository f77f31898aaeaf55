"""Checking a knowledge base (``verify``) and describing it (``info``); both only read."""

from __future__ import annotations

import sqlite3
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TypeVar

from lcd.kb import schema
from lcd.kb.blobs import blob_path, decode_blob, scan_blobs, sha256_file
from lcd.kb.digest import DIGEST_FLAG, digest_key, generation_digest
from lcd.kb.errors import BlobError, KnowledgeBaseError
from lcd.kb.rows import BLOB_COLUMNS
from lcd.kb.store import BLOBS, DB_NAME, KnowledgeBase
from lcd.kb.types import KINDS

__all__ = ["VerifyReport", "info", "verify"]

T = TypeVar("T")


@dataclass(frozen=True)
class VerifyReport:
    """What ``verify`` found; every problem is one line naming the file or row."""

    root: str
    n_generations: int
    n_entries: int
    n_blobs: int  # blob rows checked
    database: tuple[str, ...]  # integrity / foreign key / count problems of kb.sqlite
    missing: tuple[str, ...]  # blob files that rows name but that are absent
    corrupted: tuple[str, ...]  # blob files whose bytes do not match their name (or do not decode)
    orphans: tuple[str, ...]  # blob files that no committed row names
    temp_files: tuple[str, ...]  # temporary files of an interrupted commit
    unexpected: tuple[str, ...]  # other files or folders under blobs/

    @property
    def problems(self) -> int:
        return sum(len(getattr(self, k)) for k in _SECTIONS)

    @property
    def ok(self) -> bool:
        """True when nothing is wrong."""
        return self.problems == 0

    def __str__(self) -> str:
        head = (
            f"knowledge base {self.root}: {self.n_generations} generation(s), {self.n_entries} entries, "
            f"{self.n_blobs} blob(s) checked"
        )
        if self.ok:
            return f"{head}\nOK: every blob present and matching its hash, database integrity ok"
        lines = [head, f"NOT OK: {self.problems} problem(s)"]
        for key, title in _SECTIONS.items():
            items = getattr(self, key)
            if items:
                lines.append(f"  {title} ({len(items)}):")
                lines.extend(f"    {item}" for item in items)
        return "\n".join(lines)


_SECTIONS = {
    "database": "database problems",
    "missing": "missing blob files",
    "corrupted": "corrupted blob files",
    "orphans": "orphan blob files (no committed row names them)",
    "temp_files": "temporary files of an interrupted commit",
    "unexpected": "unexpected files under blobs/",
}


def _integrity(conn: sqlite3.Connection) -> list[str]:
    return [
        f"integrity_check: {r}" for (r,) in conn.execute("PRAGMA integrity_check").fetchall() if r != "ok"
    ]


def _blob_rows(conn: sqlite3.Connection) -> list[tuple[str, str, int, int, int]]:
    return conn.execute("SELECT sha256, kind, height, width, nbytes FROM blobs ORDER BY sha256").fetchall()


def _count(conn: sqlite3.Connection, table: str) -> int:
    return int(conn.execute(f"SELECT count(*) FROM {table}").fetchone()[0])


def _row_problems(conn: sqlite3.Connection) -> list[str]:
    """Schema, foreign keys, blob columns without a blob row, blob rows without an entry, digests, counts."""
    out = _schema_problems(conn)
    for table, rowid, parent, _ in conn.execute("PRAGMA foreign_key_check").fetchall():
        out.append(f"{table} row {rowid} names a missing {parent} row")
    for column in BLOB_COLUMNS:
        for (eid,) in conn.execute(
            f"SELECT id FROM entries WHERE {column} NOT IN (SELECT sha256 FROM blobs)"
        ):
            out.append(f"entry {eid} column {column} names no blob row")
    for (sha,) in conn.execute(
        "SELECT sha256 FROM blobs WHERE "
        + " AND ".join(f"sha256 NOT IN (SELECT {c} FROM entries WHERE {c} IS NOT NULL)" for c in BLOB_COLUMNS)
    ):
        out.append(f"blob row {sha} is named by no entry")
    out.extend(_digest_problems(conn))
    counted = "SELECT generation, n_reference, n_prior, n_detected FROM generations ORDER BY generation"
    for g, *want in conn.execute(counted).fetchall():
        got = [conn.execute("SELECT count(*) FROM entries WHERE generation = ? AND kind = ?", (g, k)).fetchone()[0]
               for k in KINDS]  # fmt: skip
        if got != want:
            out.append(
                f"generation {g} row counts {dict(zip(KINDS, want))} but holds {dict(zip(KINDS, got))}"
            )
    return out


def _schema_problems(conn: sqlite3.Connection) -> list[str]:
    """Tables, index and triggers against what this code's schema creates (a renamed column shows here)."""
    fresh = sqlite3.connect(":memory:")
    try:
        for stmt in schema.statements():
            fresh.execute(stmt)
        query = "SELECT type, name, sql FROM sqlite_master WHERE name NOT LIKE 'sqlite_%' ORDER BY name"
        want = {name: (kind, sql) for kind, name, sql in fresh.execute(query)}
    finally:
        fresh.close()
    got = {name: (kind, sql) for kind, name, sql in conn.execute(query)}
    out = [f"schema: {want[n][0]} {n} is missing" for n in sorted(set(want) - set(got))]
    out += [f"schema: unexpected {got[n][0]} {n}" for n in sorted(set(got) - set(want))]
    out += [f"schema: {want[n][0]} {n} differs from schema version {schema.SCHEMA_VERSION}'s definition"
            for n in sorted(set(want) & set(got)) if want[n] != got[n]]  # fmt: skip
    return out


def _digest_problems(conn: sqlite3.Connection) -> list[str]:
    """Each generation's rows against the digest its commit recorded (a row changed on disk shows here)."""
    meta = {k: v for k, v in conn.execute("SELECT key, value FROM meta").fetchall() if isinstance(k, str)}
    gens = [g for (g,) in conn.execute("SELECT generation FROM generations ORDER BY generation")]
    out = []
    for g in gens:
        stored = meta.get(digest_key(g))
        if stored is None:
            if DIGEST_FLAG in meta:
                out.append(f"generation {g} has no row digest (meta {digest_key(g)} is missing)")
        elif stored != generation_digest(conn, g):
            out.append(
                f"generation {g}: its rows differ from the digest recorded at commit (a row was altered)"
            )
    known = {digest_key(g) for g in gens}
    out.extend(f"meta {k} names a generation never committed" for k in sorted(meta)
               if k.startswith("digest:") and k not in known)  # fmt: skip
    return out


def _check_blob(
    blobs_dir: Path, sha: str, kind: str, shape: tuple[int, int], nbytes: int, decode: bool
) -> str:
    """'' when blob ``sha`` is sound, else 'missing' or 'corrupted: <reason>'."""
    path = blob_path(blobs_dir, sha)
    if not path.is_file():
        return "missing"
    size = path.stat().st_size
    if size != nbytes:
        return f"corrupted: {size} bytes, its row says {nbytes}"
    got = sha256_file(path)
    if got != sha:
        return f"corrupted: its bytes hash to {got}"
    if decode:
        try:
            arr = decode_blob(path.read_bytes(), kind, path)
        except BlobError as exc:
            return f"corrupted: {exc}"
        if arr.shape[:2] != shape:
            return f"corrupted: decodes to {arr.shape[:2]}, its row says {shape}"
    return ""


def _named_by(conn: sqlite3.Connection, sha: str) -> str:
    where = " OR ".join(f"{c} = ?" for c in BLOB_COLUMNS)
    rows = conn.execute(
        f"SELECT id, generation, kind FROM entries WHERE {where} ORDER BY id LIMIT 4", (sha,) * 4
    )
    names = [f"entry {i} (generation {g}, {k})" for i, g, k in rows.fetchall()]
    return ", ".join(names) or "no entry"


def verify(root: str | Path, decode: bool = False) -> VerifyReport:
    """Check every blob file against its hash, every row's blobs, orphan files and SQLite integrity.

    Args:
        root: the knowledge base directory.
        decode: also decode every PNG and check its kind and size (slower).

    Raises:
        KnowledgeBaseError: ``root`` is not a knowledge base.
        SchemaVersionError: its schema version is not this code's.
    """
    root = Path(root)
    db_path, blobs_dir = root / DB_NAME, root / BLOBS
    if not db_path.is_file():
        raise KnowledgeBaseError(f"{root}: not a knowledge base ({db_path} is missing)")
    conn = schema.connect(db_path, readonly=True)
    database: list[str] = []

    def guarded(label: str, query: Callable[[], T], default: T) -> T:
        try:
            return query()
        except (sqlite3.DatabaseError, TypeError, ValueError, KeyError) as exc:  # a finding, not a crash
            database.append(f"{db_path}: {label} failed ({type(exc).__name__}: {exc})")
            return default

    try:
        schema.check_schema(conn, db_path)
        database.extend(guarded("integrity_check", partial(_integrity, conn), []))
        database.extend(guarded("row checks", partial(_row_problems, conn), []))
        blobs = guarded("reading the blob rows", partial(_blob_rows, conn), None)
        n_gen = guarded("counting generations", partial(_count, conn, "generations"), 0)
        n_entries = guarded("counting entries", partial(_count, conn, "entries"), 0)
        missing: list[str] = []
        corrupted: list[str] = []
        for sha, kind, h, w, nbytes in blobs or []:
            problem = _check_blob(blobs_dir, sha, kind, (h, w), nbytes, decode)
            if problem:
                named = guarded("finding the rows that name a blob", partial(_named_by, conn, sha), "?")
                line = f"{blob_path(blobs_dir, sha)}{'' if problem == 'missing' else ': ' + problem} (named by {named})"
                (missing if problem == "missing" else corrupted).append(line)
        orphans: tuple[str, ...]
        temp: tuple[str, ...]
        unexpected: tuple[str, ...]
        if not blobs_dir.is_dir():
            orphans, temp, unexpected = (), (), (f"{blobs_dir}: the blobs folder is missing",)
        elif blobs is None:  # without the blob rows every file would look orphaned
            orphans, temp, unexpected = (), (), ()
        else:
            scan = scan_blobs(blobs_dir, {b[0] for b in blobs})
            orphans, temp, unexpected = (
                tuple(map(str, x)) for x in (scan.orphans, scan.temp_files, scan.unexpected)
            )
    finally:
        conn.close()
    blobs = blobs or []
    return VerifyReport(
        str(root), n_gen, n_entries, len(blobs), tuple(database), tuple(missing), tuple(corrupted),
        orphans, temp, unexpected,
    )  # fmt: skip


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


def info(root: str | Path) -> str:
    """A person-readable summary: generations, entries per kind / source / generation, sizes on disk.

    Raises:
        KnowledgeBaseError: ``root`` is not a knowledge base.
    """
    root = Path(root)
    with KnowledgeBase(root, readonly=True) as kb:
        conn = kb.conn
        gens = kb.generations()
        lines = [f"knowledge base {root} (schema version {kb.meta['schema_version']})"]
        if not gens:
            lines.append("no generation committed yet")
        else:
            lines.append(
                f"generations: {len(gens)} ({gens[0].generation} .. {gens[-1].generation}); latest {gens[-1].generation}"
            )
            lines.append(
                f"  {'generation':>10}  {'reference':>9}  {'prior':>6}  {'detected':>8}  policy / note"
            )
            for g in gens:
                c = g.counts
                lines.append(
                    f"  {g.generation:>10}  {c['reference']:>9}  {c['prior']:>6}  {c['detected']:>8}  "
                    f"{g.policy}{'  ' + str(g.note) if g.note else ''}"
                )
        rows = conn.execute(
            "SELECT kind, source, count(*) FROM entries GROUP BY kind, source ORDER BY kind, source"
        )
        lines.append("entries by kind / source (all generations):")
        lines.extend(f"  {k:<9} {s:<9} {n:>7}" for k, s, n in rows.fetchall())
        kept = conn.execute(
            "SELECT kept, count(*) FROM entries WHERE kind = 'prior' GROUP BY kept"
        ).fetchall()
        if kept:
            by = {None: 0, 0: 0, 1: 0} | dict(kept)
            lines.append(
                f"  generic priors kept by the filter: {by[1]}, rejected: {by[0]}, not filtered: {by[None]}"
            )
        n_blobs, blob_bytes = conn.execute("SELECT count(*), coalesce(sum(nbytes), 0) FROM blobs").fetchone()
        by_kind = conn.execute(
            "SELECT kind, count(*), sum(nbytes) FROM blobs GROUP BY kind ORDER BY kind"
        ).fetchall()
        db_bytes = sum(p.stat().st_size for p in root.glob(DB_NAME + "*") if p.is_file())
        lines.append(f"disk: {DB_NAME} {_size(db_bytes)}; {BLOBS}/ {n_blobs} files, {_size(blob_bytes)}")
        lines.extend(f"  {k:<5} {n:>7} files  {_size(b)}" for k, n, b in by_kind)
    return "\n".join(lines)
