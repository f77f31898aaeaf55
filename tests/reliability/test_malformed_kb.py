"""Damaged knowledge bases: every reader names the file and the problem; verify finds every change.

Adds what tests/lcd/test_kb.py does not cover: a missing blobs folder, an
empty, truncated or header-damaged database, rows altered on disk (caught by
the per-generation row digests), broken JSON in a row, a blob column naming
the wrong kind of blob, damaged meta rows, a garbage WAL file, a byte-flip
sweep over the whole database, and a real SQLite "disk full" and a failing
rename during a commit.
"""

from __future__ import annotations

import errno
import os
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

import lcd.kb.blobs as blobs_mod
from lcd.kb import (
    BlobError,
    CommitError,
    KnowledgeBase,
    KnowledgeBaseError,
    ReferenceEntry,
    entries_equal,
    verify,
)

H, W = 24, 32


def _entries(seed: int) -> list:
    """The sweep's entries (one reference, one generic prior, one detection), so the two test the same files."""
    from bench.reliability_sweep import kb_entries

    return kb_entries(seed)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("kb") / "kb"
    with KnowledgeBase(root, create=True) as kb:
        kb.commit(1, _entries(1), policy="init", note={"round": None})
        kb.commit(2, _entries(2), policy="paper", note={"round": "group2"})
    assert not (root / "kb.sqlite-wal").exists()  # a clean close checkpoints the WAL into kb.sqlite
    return root


@pytest.fixture()
def kb_dir(pristine, tmp_path) -> Path:
    root = tmp_path / "kb"
    shutil.copytree(pristine, root)
    return root


def _read_all(root: Path) -> list:
    with KnowledgeBase(root, readonly=True) as kb:
        kb.generations()
        return kb.entries()


def _sql(root: Path, *statements: str) -> None:
    """Change rows behind the store's back (dropping the immutability triggers first)."""
    conn = sqlite3.connect(root / "kb.sqlite")
    for t in ("generations", "blobs", "entries"):
        for op in ("update", "delete"):
            conn.execute(f"DROP TRIGGER IF EXISTS {t}_no_{op}")
    for s in statements:
        conn.execute(s)
    conn.commit()
    conn.close()


def test_a_missing_blobs_folder(kb_dir):
    shutil.rmtree(kb_dir / "blobs")
    with pytest.raises(KnowledgeBaseError, match=r"the blobs folder .*blobs is missing"):
        KnowledgeBase(kb_dir)
    with pytest.raises(BlobError, match="blob file is missing"):
        _read_all(kb_dir)
    report = verify(kb_dir)
    assert not report.ok and report.unexpected == (f"{kb_dir / 'blobs'}: the blobs folder is missing",)
    assert len(report.missing) == report.n_blobs > 0


@pytest.mark.parametrize("damage", ["empty", "half", "header"])
def test_an_empty_truncated_or_header_damaged_database(kb_dir, damage):
    db = kb_dir / "kb.sqlite"
    data = db.read_bytes()
    if damage == "empty":
        db.write_bytes(b"")
    elif damage == "half":
        db.write_bytes(data[: len(data) // 2])
    else:
        db.write_bytes(data[:16] + b"\x00\x07" + data[18:])  # page size 7: not a power of two
    with pytest.raises(KnowledgeBaseError, match="kb.sqlite"):
        _read_all(kb_dir)
    with pytest.raises(KnowledgeBaseError, match="kb.sqlite"):
        KnowledgeBase(kb_dir)
    try:
        report = verify(kb_dir)
    except KnowledgeBaseError as err:
        assert "kb.sqlite" in str(err)
    else:
        assert not report.ok and report.database


@pytest.mark.parametrize(
    "statement",
    [
        "UPDATE entries SET frame_id = 4 WHERE id = 1",
        "UPDATE entries SET confidence = 0.5 WHERE kind = 'detected' AND generation = 2",
        "UPDATE entries SET round = 'group3' WHERE kind = 'detected' AND generation = 2",
        "UPDATE generations SET policy = 'admit_none' WHERE generation = 2",
        "DELETE FROM entries WHERE kind = 'prior' AND generation = 2",
    ],
)
def test_a_row_altered_on_disk_is_found_by_verify(kb_dir, statement):
    assert verify(kb_dir).ok
    _sql(kb_dir, statement)
    report = verify(kb_dir)
    assert any("rows differ from the digest recorded at commit" in p for p in report.database), str(report)


def test_a_missing_or_orphan_digest(kb_dir):
    _sql(kb_dir, "DELETE FROM meta WHERE key = 'digest:2'", "INSERT INTO meta VALUES ('digest:9', 'x')")
    problems = verify(kb_dir).database
    assert "generation 2 has no row digest (meta digest:2 is missing)" in problems
    assert "meta digest:9 names a generation never committed" in problems


@pytest.mark.parametrize(
    ("statement", "match"),
    [
        (
            "UPDATE entries SET meta = '{broken' WHERE id = 2",
            r"entry 2 \(generation 1, prior\) is malformed: column meta",
        ),
        (
            "UPDATE entries SET bbox = '[1, 2' WHERE kind = 'detected'",
            r"\(generation 1, detected\) is malformed: column bbox",
        ),
        (
            "UPDATE entries SET mask = frame_rgb WHERE kind = 'detected'",
            "column mask names blob .* not a mask blob row",
        ),
        ("UPDATE entries SET confidence = 7.0 WHERE kind = 'detected'", r"is malformed: .*confidence"),
        (
            "UPDATE generations SET note = 'not json' WHERE generation = 2",
            "generation 2: note is not valid JSON",
        ),
    ],
)
def test_broken_values_in_rows_are_named(kb_dir, statement, match):
    _sql(kb_dir, statement)
    with pytest.raises(KnowledgeBaseError, match=match):
        _read_all(kb_dir)


@pytest.mark.parametrize(
    ("statement", "match"),
    [
        (
            "UPDATE meta SET value = 'one' WHERE key = 'schema_version'",
            "meta schema_version 'one' is not a number",
        ),
        (
            "UPDATE meta SET value = 'other' WHERE key = 'format'",
            "not a knowledge base .meta format is 'other'",
        ),
        ("DROP TABLE meta", "not a knowledge base .cannot read its meta table"),
    ],
)
def test_damaged_meta_rows(kb_dir, statement, match):
    _sql(kb_dir, statement)
    for opener in (
        lambda: KnowledgeBase(kb_dir),
        lambda: KnowledgeBase(kb_dir, readonly=True),
        lambda: verify(kb_dir),
    ):
        with pytest.raises(KnowledgeBaseError, match=match):
            opener()


def test_a_garbage_wal_file_is_ignored(kb_dir):
    before = _read_all(kb_dir)
    (kb_dir / "kb.sqlite-wal").write_bytes(os.urandom(8192))
    with KnowledgeBase(kb_dir) as kb:
        after = kb.entries()
    assert all(entries_equal(a, b) for a, b in zip(after, before, strict=True))
    assert verify(kb_dir).ok


# figures of `python bench/reliability_sweep.py kb` (docs/reliability.md): every byte of this database
# flipped, none changed what is read while verify passed, none crashed a reader; 20 % or more of all flips
# were refused or flagged (the rest fall in free space and unused header bytes)
SWEEP_DETECTED_SHARE = 0.2


def test_no_byte_flip_in_the_database_goes_unnoticed(tmp_path):
    """A stride of the sweep's flips: each refused on reading, flagged by verify, or changing nothing read."""
    from bench.reliability_sweep import build_kb, kb_flip_outcome, read_all

    root = build_kb(tmp_path / "kb")  # the sweep's database
    data = (root / "kb.sqlite").read_bytes()
    before = read_all(root)
    outcomes = {"refused": 0, "flagged": 0, "harmless": 0, "silent": 0, "crashed": 0}
    for i in range(0, len(data), len(data) // 200):
        outcome, _ = kb_flip_outcome(root, data, i, before)
        outcomes[outcome] += 1
        assert outcome not in ("silent", "crashed"), f"a flip at byte {i}: {outcome}"
    detected = outcomes["refused"] + outcomes["flagged"]
    assert detected >= 0.5 * SWEEP_DETECTED_SHARE * sum(outcomes.values()), outcomes


def _blob_files(root: Path) -> list[str]:
    return sorted(p.name for p in (root / "blobs").rglob("*") if p.is_file())


def test_a_real_sqlite_disk_full_during_a_commit(kb_dir):
    with KnowledgeBase(kb_dir) as kb:
        before, files = kb.entries(), _blob_files(kb_dir)
        pages = kb.conn.execute("PRAGMA page_count").fetchone()[0]
        kb.conn.execute(f"PRAGMA max_page_count = {pages}")  # no room for one more page
        big = _entries(3) + [ReferenceEntry(rgb=np.zeros((H, W, 3), np.uint8), round="r", frame_id=k,
                                            meta={"pad": "x" * 3000}) for k in range(20)]  # fmt: skip
        with pytest.raises(CommitError, match=r"(full|disk).*still at generation 2") as err:
            kb.commit(3, big, policy="paper")
        assert isinstance(err.value.__cause__, sqlite3.Error)
        assert kb.latest == 2 and all(map(entries_equal, kb.entries(), before))
        assert _blob_files(kb_dir) == files  # its new blob files removed
        kb.conn.execute("PRAGMA max_page_count = 1073741823")  # room again: the same session commits
        kb.commit(3, big, policy="paper")
    assert verify(kb_dir, decode=True).ok


def test_a_failing_rename_during_a_commit(kb_dir, monkeypatch):
    real, calls = os.replace, []

    def failing(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise OSError(errno.EIO, os.strerror(errno.EIO), str(dst))
        real(src, dst)

    monkeypatch.setattr(blobs_mod.os, "replace", failing)
    with KnowledgeBase(kb_dir) as kb:
        with pytest.raises(CommitError, match=r"Input/output error.*still at generation 2"):
            kb.commit(3, _entries(3), policy="paper")
        assert kb.latest == 2
    monkeypatch.undo()
    report = verify(kb_dir)
    assert report.ok, str(report)  # no temporary file, no orphan: the failed commit cleaned up after itself
