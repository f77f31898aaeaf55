"""Knowledge base: provenance round trips, versioned reads, atomic commits, crash safety, verify, CLI."""

from __future__ import annotations

import errno
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lcd.kb.blobs as blobs_mod
from lcd.kb import (
    FAULT_STEPS,
    SCHEMA_VERSION,
    BlobError,
    CommitError,
    DetectedEntry,
    GenerationError,
    KnowledgeBase,
    KnowledgeBaseError,
    LockedError,
    PriorEntry,
    ReferenceEntry,
    SchemaVersionError,
    entries_equal,
    info,
    verify,
)
from lcd.kb.blobs import decode_blob, encode_blob

ROOT = Path(__file__).resolve().parents[2]
H, W = 48, 64


# -- entry factories -----------------------------------------------------------------
def _rgb(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    return rng.integers(0, 256, (h, w, 3), dtype=np.uint8)


def _blob_mask(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    mask = rng.random((h, w)) < 0.5
    mask[h // 2, w // 2] = True
    return mask


def make_entries(seed: int, n_detected: int = 2) -> list:
    """One entry of every kind and source (reference, generic, coco) plus ``n_detected`` detections."""
    rng = np.random.default_rng(seed)
    out: list = [
        ReferenceEntry(rgb=_rgb(rng, H, W), round="reference", frame_id=seed, meta={"pose": [[1.0, 0.5]]}),
        PriorEntry(
            rgb=_rgb(rng, 7, 5),
            mask=_blob_mask(rng, 7, 5),
            category="cup",
            source="generic",
            filter_score=0.25,
            kept=False,
            meta={"bank": "embedded", "index": seed},
        ),
        PriorEntry(rgb=_rgb(rng, 6, 9), mask=_blob_mask(rng, 6, 9), category="book", source="coco"),
    ]
    frame = _rgb(rng, H, W)
    for k in range(n_detected):
        h, w = 5 + k, 6
        frame_mask = np.zeros((H, W), bool)
        crop_mask = _blob_mask(rng, h, w)
        frame_mask[10 : 10 + h, 20 + 8 * k : 26 + 8 * k] = crop_mask
        out.append(
            DetectedEntry(
                rgb=frame[10 : 10 + h, 20 + 8 * k : 26 + 8 * k].copy(),
                mask=crop_mask,
                frame_rgb=frame,  # two detections on one frame: its blob is stored once
                frame_mask=frame_mask,
                round=f"extra_{seed:03d}",
                frame_id=3,
                confidence=0.875,
                policy="paper",
                filter_score=0.6 if k else None,
                bbox=(20 + 8 * k, 10, w, h),
                features={"area": int(crop_mask.sum()), "mean_prob": 0.5} if k else None,
                meta={"note": "x"},
            )
        )
    return out


def _same(got: list, want: list) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert entries_equal(g, w, ignore_ids=True), (g, w)


@pytest.fixture
def kb_dir(tmp_path: Path) -> Path:
    """A knowledge base with generations 0 and 1 committed."""
    root = tmp_path / "kb"
    with KnowledgeBase(root, create=True) as kb:
        kb.commit(0, make_entries(0), policy="init", note={"stage": "generic"})
        kb.commit(1, make_entries(1), policy="paper")
    return root


def _files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in (root / "blobs").rglob("*") if p.is_file())


# -- entries -------------------------------------------------------------------------
def test_every_entry_kind_round_trips_with_its_provenance(tmp_path):
    entries = make_entries(4, n_detected=3)
    with KnowledgeBase(tmp_path / "kb", create=True) as kb:
        info_ = kb.commit(5, entries, policy="paper", note={"f": 0.5})
    assert info_.counts == {"reference": 1, "prior": 2, "detected": 3}
    with KnowledgeBase(tmp_path / "kb", readonly=True) as kb:
        got = kb.entries()
        assert [g.generation for g in got] == [5] * 6 and [g.entry_id for g in got] == [1, 2, 3, 4, 5, 6]
        _same(got, entries)
        assert [g.kind for g in got] == ["reference", "prior", "prior", "detected", "detected", "detected"]
        assert type(got[3].confidence) is float and got[4].bbox == (28, 10, 6, 6)
        assert got[1].kept is False and got[2].kept is None and got[2].filter_score is None
        assert kb.generations()[0].note == {"f": 0.5} and kb.generations()[0].policy == "paper"
    # reference 1 + two priors 2 x 2 + three detections 3 x 3 (crop, crop mask, frame mask) + their
    # shared frame once
    assert len(_files(tmp_path / "kb")) == 15


def test_object_prior_and_frame_conversions():
    from lcd.data.types import CameraIntrinsics, Frame
    from lcd.priors.types import ObjectPrior

    rng = np.random.default_rng(0)
    prior = ObjectPrior(_rgb(rng, 4, 4), _blob_mask(rng, 4, 4), "cup", "coco", 0.5, {"image_id": 7})
    back = PriorEntry.from_prior(prior, kept=True).to_prior()
    assert back.category == "cup" and back.source == "coco" and back.filter_score == 0.5
    assert (
        back.meta == {"image_id": 7}
        and np.array_equal(back.rgb, prior.rgb)
        and np.array_equal(back.mask, prior.mask)
    )

    det = make_entries(0)[3]
    as_prior = det.to_prior()
    assert as_prior.source == "detected" and as_prior.meta["round"] == "extra_000"
    assert as_prior.meta["bbox"] == [20, 10, 6, 5] and as_prior.meta["policy"] == "paper"
    again = DetectedEntry.from_prior(
        ObjectPrior(det.rgb, det.mask, "unknown", "detected", det.filter_score, det.meta),
        frame_rgb=det.frame_rgb, frame_mask=det.frame_mask, round=det.round, frame_id=det.frame_id,
        confidence=det.confidence, policy=det.policy, bbox=det.bbox, features=det.features,
    )  # fmt: skip
    assert entries_equal(again, det)
    with pytest.raises(ValueError, match="source 'detected'"):
        DetectedEntry.from_prior(prior, frame_rgb=det.frame_rgb, frame_mask=det.frame_mask, round="r",
                                 frame_id=0, confidence=0.5, policy="p")  # fmt: skip

    intr = CameraIntrinsics(50.0, 50.0, 32.0, 24.0, W, H)
    frame = Frame(index=3, rgb=_rgb(rng, H, W), pose=np.eye(4), intrinsics=intr)
    ref = ReferenceEntry.from_frame(frame, "reference")
    assert ref.frame_id == 3 and ref.to_array() is frame.rgb and ref.meta["intrinsics"]["width"] == W


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"meta": {"pose": (1, 2)}}, "JSON round trip"),
        ({"meta": {1: "a"}}, "JSON round trip"),
        ({"features": {"x": float("nan")}}, "not JSON-serialisable"),
        ({"confidence": float("nan")}, "confidence must be a finite number"),
        ({"confidence": 1.5}, "confidence must be a finite number"),
        ({"bbox": (0, 0, 3, 3)}, "bbox"),
        ({"frame_mask": np.zeros((H, W), np.uint8)}, "frame_mask must be"),
        ({"policy": ""}, "policy must be a non-empty str"),
        ({"frame_id": -1}, "frame_id must be an int"),
    ],
)
def test_invalid_entries_are_refused_with_the_field_named(kwargs, message):
    import dataclasses

    det = make_entries(0)[3]
    fields = {f.name: getattr(det, f.name) for f in dataclasses.fields(det)}
    with pytest.raises(ValueError, match=message):
        DetectedEntry(**(fields | kwargs))


def test_prior_entry_checks_its_source_and_mask():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="source must be one of"):
        PriorEntry(rgb=_rgb(rng, 3, 3), mask=np.ones((3, 3), bool), category="cup", source="detected")
    with pytest.raises(ValueError, match="mask is empty"):
        PriorEntry(rgb=_rgb(rng, 3, 3), mask=np.zeros((3, 3), bool), category="cup", source="coco")


# -- generations ---------------------------------------------------------------------
def test_past_generations_read_back_exactly_what_was_committed(tmp_path):
    batches = {0: make_entries(0), 2: make_entries(2, n_detected=1), 7: make_entries(7, n_detected=3)}
    with KnowledgeBase(tmp_path / "kb", create=True) as kb:
        assert kb.latest is None and kb.entries() == []
        for g, batch in batches.items():
            kb.commit(g, batch, policy=f"p{g}")
        assert kb.commit(9, [], policy="nothing admitted").n_entries == 0
    with KnowledgeBase(tmp_path / "kb") as kb:
        assert kb.latest == 9 and [g.generation for g in kb.generations()] == [0, 2, 7, 9]
        _same(kb.entries(generation=0), batches[0])
        _same(kb.entries(generation=2), batches[0] + batches[2])
        _same(kb.entries(), batches[0] + batches[2] + batches[7])
        assert [e.generation for e in kb.entries(kind="detected")] == [0, 0, 2, 7, 7, 7]
        _same(kb.entries(since=2), batches[2] + batches[7])  # a window of recent generations
        _same(kb.entries(generation=2, since=1), batches[2])
        assert kb.count(kind="detected", since=3) == 3 and kb.entries(generation=0, since=1) == []
        with pytest.raises(ValueError, match="since must be an int generation or None, got '2'"):
            kb.entries(since="2")
        assert kb.count(generation=2, kind="prior") == 4 and kb.count(source="coco") == 3
        assert [e.category for e in kb.entries(generation=2, source="generic")] == ["cup", "cup"]
        with pytest.raises(
            GenerationError, match=r"generation 5 was never committed \(committed: \[0, 2, 7, 9\]\)"
        ):
            kb.entries(generation=5)
        with pytest.raises(ValueError, match="kind must be one of"):
            kb.entries(kind="frames")


def test_generations_must_increase(kb_dir):
    with KnowledgeBase(kb_dir) as kb:
        with pytest.raises(GenerationError, match="generation 1 is already committed"):
            kb.commit(1, make_entries(5), policy="p")
        with pytest.raises(GenerationError, match="increasing order: 0 after 1"):
            kb.commit(0, make_entries(5), policy="p")
        for bad in (-1, True, 2.0):
            with pytest.raises(GenerationError, match="int >= 0"):
                kb.commit(bad, [], policy="p")
        committed = kb.entries()[0]
        with pytest.raises(ValueError, match="already committed"):
            kb.commit(2, [committed], policy="p")
        with pytest.raises(ValueError, match="JSON-native"):
            kb.commit(2, [], policy="p", note={"t": (1,)})
        assert kb.latest == 1 and kb.count() == 10
    assert verify(kb_dir).ok


def test_committed_rows_are_immutable_and_one_writer_at_a_time(kb_dir):
    conn = sqlite3.connect(kb_dir / "kb.sqlite")
    for sql in ("UPDATE entries SET category = 'x'", "DELETE FROM blobs", "DELETE FROM generations"):
        with pytest.raises(sqlite3.IntegrityError, match="immutable"):
            conn.execute(sql)
    conn.close()
    with KnowledgeBase(kb_dir):
        with pytest.raises(LockedError, match="open for writing by another process"):
            KnowledgeBase(kb_dir)
        with KnowledgeBase(kb_dir, readonly=True) as reader:  # readers need no lock
            assert reader.latest == 1
            with pytest.raises(KnowledgeBaseError, match="read-only"):
                reader.commit(2, [], policy="p")


def test_equal_commits_give_identical_stores(tmp_path):
    dumps = []
    for name in ("a", "b"):
        with KnowledgeBase(tmp_path / name, create=True) as kb:
            kb.commit(0, make_entries(0), policy="init")
            kb.commit(1, make_entries(1), policy="paper")
        conn = sqlite3.connect(tmp_path / name / "kb.sqlite")
        rows = [
            conn.execute(f"SELECT * FROM {t} ORDER BY 1").fetchall()
            for t in ("generations", "blobs", "entries")
        ]
        conn.close()
        dumps.append((rows, _files(tmp_path / name)))
    assert dumps[0] == dumps[1]


# -- atomic commits ------------------------------------------------------------------
class Injected(Exception):
    pass


@pytest.mark.parametrize("step", FAULT_STEPS)
def test_a_commit_interrupted_at_any_step_leaves_the_previous_generation(kb_dir, step):
    with KnowledgeBase(kb_dir) as kb:
        before = kb.entries()
        files = _files(kb_dir)

        def fault(name: str) -> None:
            if name == step:
                raise Injected(name)

        with pytest.raises(Injected):
            kb.commit(2, make_entries(2), policy="paper", _fault=fault)
        if step == "committed":  # the hook ran after COMMIT: generation 2 is durable
            assert kb.latest == 2
            return
        assert kb.latest == 1 and _files(kb_dir) == files
        _same(kb.entries(), before)
        kb.commit(2, make_entries(2), policy="paper")  # the same session commits fine afterwards
    with KnowledgeBase(kb_dir) as kb:
        assert kb.cleanup.count == 0 and kb.latest == 2
        _same(kb.entries(generation=1), before)
    assert verify(kb_dir, decode=True).ok


def test_a_staged_generation_is_seen_inside_its_block_and_rolled_back_unless_committed(kb_dir):
    with KnowledgeBase(kb_dir) as kb:
        before, files = kb.entries(), _files(kb_dir)
        n = len(make_entries(2))
        with kb.stage(2, make_entries(2), policy="paper") as staged:  # the block ends without commit()
            assert kb.latest == 2 and len(kb.entries(generation=2)) == len(before) + n
        assert kb.latest == 1 and _files(kb_dir) == files and not staged.committed
        with pytest.raises(FloatingPointError) as exc:  # what the block raises rolls it back, with a note
            with kb.stage(2, make_entries(2), policy="paper"):
                raise FloatingPointError("diverged")
        assert "rolled back; the knowledge base is still at generation 1" in str(exc.value.__notes__)
        with pytest.raises(CommitError, match="still at generation 1") as err:  # an OSError is a CommitError
            with kb.stage(2, make_entries(2), policy="paper"):
                raise OSError(28, "No space left on device")
        assert isinstance(err.value.__cause__, OSError)
        assert kb.latest == 1 and _files(kb_dir) == files
        _same(kb.entries(), before)
        with kb.stage(2, make_entries(2), policy="paper") as staged:
            info = staged.commit()
            with pytest.raises(RuntimeError, match="already committed"):
                staged.commit()
        assert info.generation == 2 and kb.latest == 2
    with KnowledgeBase(kb_dir) as kb:
        assert kb.latest == 2 and kb.cleanup.count == 0
    assert verify(kb_dir, decode=True).ok


def test_leftovers_of_an_interrupted_commit_are_cleaned_on_open(kb_dir, caplog):
    data = encode_blob(np.zeros((4, 4), bool) | np.eye(4, dtype=bool), "mask")
    sha = blobs_mod.blob_name(data)
    orphan = blobs_mod.blob_path(kb_dir / "blobs", sha)
    orphan.parent.mkdir(exist_ok=True)
    orphan.write_bytes(data)
    temp = orphan.parent / f"{blobs_mod.TEMP_PREFIX}{sha}-123.png"
    temp.write_bytes(data[:10])
    report = verify(kb_dir)
    assert not report.ok and report.orphans == (str(orphan),) and report.temp_files == (str(temp),)
    assert "orphan blob files" in str(report) and str(temp) in str(report)
    with KnowledgeBase(kb_dir) as kb:
        assert kb.cleanup.orphan_blobs == (str(orphan),) and kb.cleanup.temp_files == (str(temp),)
    assert "removed 1 temporary file(s) and 1 orphan blob(s)" in caplog.text
    assert not orphan.exists() and not temp.exists() and verify(kb_dir).ok


_CHILD = """
import os, signal, sys
sys.path.insert(0, {tests!r})
from test_kb import make_entries
from lcd.kb import KnowledgeBase

def fault(step):
    if step == {step!r}:
        os.kill(os.getpid(), signal.SIGKILL)

kb = KnowledgeBase({root!r})
kb.commit(2, make_entries(2, n_detected=3), policy="paper", _fault=fault)
print("not killed")
"""


@pytest.mark.parametrize("step", FAULT_STEPS)
def test_a_process_killed_mid_commit_leaves_the_previous_generation(kb_dir, step):
    with KnowledgeBase(kb_dir, readonly=True) as kb:
        before = kb.entries()
    script = _CHILD.format(tests=str(Path(__file__).parent), step=step, root=str(kb_dir))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    if step != "committed":
        left = verify(kb_dir)  # before any writer opens it: the dead commit's files are visible
        assert left.database == () and (left.orphans or left.temp_files)
    with KnowledgeBase(kb_dir) as kb:
        if step == "committed":
            assert kb.latest == 2 and kb.generations()[-1].n_entries == 6 and kb.cleanup.count == 0
            _same(kb.entries(generation=2), before + make_entries(2, n_detected=3))
        else:
            assert kb.latest == 1 and kb.cleanup.count > 0
            _same(kb.entries(), before)
    report = verify(kb_dir, decode=True)
    assert report.ok, str(report)


def test_a_full_disk_during_a_blob_write_leaves_the_previous_generation(kb_dir, monkeypatch):
    real, calls = blobs_mod._write_all, []

    def fill_up(fd: int, data: bytes) -> None:
        calls.append(len(data))
        if len(calls) == 3:
            os.write(fd, data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd, data)

    monkeypatch.setattr(blobs_mod, "_write_all", fill_up)
    with KnowledgeBase(kb_dir) as kb:
        before, files = kb.entries(), _files(kb_dir)
        with pytest.raises(CommitError, match=r"No space left on device.*still at generation 1") as err:
            kb.commit(2, make_entries(2), policy="paper")
        assert isinstance(err.value.__cause__, OSError) and err.value.__cause__.errno == errno.ENOSPC
        assert kb.latest == 1 and len(calls) >= 3 and _files(kb_dir) == files  # no temp file, no orphan
        _same(kb.entries(), before)
        monkeypatch.setattr(blobs_mod, "_write_all", real)
        kb.commit(2, make_entries(2), policy="paper")
    assert verify(kb_dir).ok


# -- damaged stores ------------------------------------------------------------------
def _blob_of(kb_dir: Path, column: str, entry_id: int) -> Path:
    conn = sqlite3.connect(kb_dir / "kb.sqlite")
    (sha,) = conn.execute(f"SELECT {column} FROM entries WHERE id = ?", (entry_id,)).fetchone()
    conn.close()
    return blobs_mod.blob_path(kb_dir / "blobs", sha)


def test_verify_and_reads_name_a_deleted_and_a_corrupted_blob(kb_dir, capsys):
    from agents.cli import main

    assert main(["kb", "verify", str(kb_dir)]) == 0 and "OK" in capsys.readouterr().out
    deleted, flipped = _blob_of(kb_dir, "rgb", 1), _blob_of(kb_dir, "mask", 2)
    deleted.unlink()
    data = bytearray(flipped.read_bytes())
    data[len(data) // 2] ^= 0x01
    flipped.write_bytes(bytes(data))

    report = verify(kb_dir)
    assert not report.ok and report.problems == 2
    assert report.missing == (f"{deleted} (named by entry 1 (generation 0, reference))",)
    assert report.corrupted[0].startswith(f"{flipped}: corrupted: its bytes hash to")
    with KnowledgeBase(kb_dir, readonly=True) as kb:
        with pytest.raises(BlobError, match=rf"{deleted}: blob file is missing \(named by entry 1"):
            kb.entries(kind="reference")
        with pytest.raises(BlobError, match=rf"{flipped}: blob file is corrupted.*entry 2 .*column mask"):
            kb.entries(kind="prior")
        assert len(kb.entries(generation=1, kind="detected")) == 4  # the rest reads fine
    assert main(["kb", "verify", str(kb_dir)]) == 1
    out = capsys.readouterr().out
    assert "NOT OK: 2 problem(s)" in out and str(deleted) in out and str(flipped) in out
    with KnowledgeBase(kb_dir) as kb:  # committing the same image again restores its missing file
        kb.commit(2, make_entries(0)[:1], policy="repair")
    assert verify(kb_dir).missing == () and len(verify(kb_dir).corrupted) == 1


def test_reads_come_from_a_bounded_cache_of_verified_read_only_blobs(kb_dir):
    with KnowledgeBase(kb_dir, readonly=True) as kb:
        first = kb.entries(kind="reference")
        again = kb.entries(kind="reference")
        assert first[0].rgb is again[0].rgb and not first[0].rgb.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            first[0].rgb[0, 0, 0] = 1
        _blob_of(kb_dir, "rgb", 1).unlink()  # verified at its first read: served from memory
        assert np.array_equal(kb.entries(kind="reference")[0].rgb, first[0].rgb)
    with KnowledgeBase(kb_dir, readonly=True, blob_cache_bytes=0) as kb:  # no cache: every read checks
        with pytest.raises(BlobError, match="blob file is missing"):
            kb.entries(kind="reference")


def test_blob_cache_evicts_least_recently_used_and_refuses_a_negative_size():
    from lcd.kb.blob_cache import BlobCache

    cache, reads = BlobCache(max_bytes=250), []

    def reader(n: int):
        return lambda: reads.append(n) or np.full(100, n, np.uint8)

    for n in (1, 2, 1, 3):  # 1 is used again before 3 arrives, so 2 goes
        cache.get(str(n), "rgb", reader(n))
    assert reads == [1, 2, 3] and len(cache) == 2 and cache.nbytes == 200
    cache.get("2", "rgb", reader(2))
    assert reads == [1, 2, 3, 2]
    assert cache.get("big", "rgb", lambda: np.zeros(300, np.uint8)).flags.writeable  # too big: not kept
    assert len(cache) == 2
    with pytest.raises(ValueError, match="max_bytes must be >= 0"):
        BlobCache(-1)


def test_verify_reports_a_damaged_database_page(kb_dir, capsys):
    from agents.cli import main

    conn = sqlite3.connect(kb_dir / "kb.sqlite")
    page_size = conn.execute("PRAGMA page_size").fetchone()[0]
    (root_page,) = conn.execute("SELECT rootpage FROM sqlite_master WHERE name = 'entries'").fetchone()
    conn.close()
    with open(kb_dir / "kb.sqlite", "r+b") as fh:
        fh.seek((root_page - 1) * page_size)  # the page header and its cell pointers
        fh.write(b"\xff" * 40)
    report = verify(kb_dir)
    # SQLite words the damage by what it meets first ("malformed", "btreeInitPage", "Tree N page M"):
    # what holds everywhere is that integrity_check names it and the report is not ok
    found = [p for p in report.database if "integrity_check" in p.split(" (")[0]]
    assert not report.ok and found, report.database
    assert main(["kb", "verify", str(kb_dir)]) == 1 and "database problems" in capsys.readouterr().out


def test_undecodable_pngs_are_named():
    path = Path("/kb/blobs/ab/x.png")
    good = encode_blob(np.ones((3, 4), bool), "mask")
    with pytest.raises(BlobError, match="x.png: not a PNG file"):
        decode_blob(b"garbage" * 10, "rgb", path)
    with pytest.raises(BlobError, match="x.png: undecodable PNG"):
        decode_blob(good[:40], "mask", path)
    with pytest.raises(BlobError, match="x.png: expected an 8-bit RGB PNG"):
        decode_blob(good, "rgb", path)
    gray = encode_blob(np.full((2, 2, 3), 7, np.uint8), "rgb")
    with pytest.raises(BlobError, match="expected an 8-bit grey mask"):
        decode_blob(gray, "mask", path)
    import cv2

    ok, buf = cv2.imencode(".png", np.full((2, 2), 7, np.uint8))
    with pytest.raises(BlobError, match="holds only 0 and 255"):
        decode_blob(buf.tobytes(), "mask", path)


@settings(max_examples=25, deadline=None)
@given(h=st.integers(1, 40), w=st.integers(1, 40), seed=st.integers(0, 2**32 - 1))
def test_blob_encoding_round_trips_exactly(h, w, seed):
    rng = np.random.default_rng(seed)
    rgb, mask = _rgb(rng, h, w), rng.random((h, w)) < 0.5
    path = Path("x.png")
    assert decode_blob(encode_blob(rgb, "rgb"), "rgb", path).tobytes() == rgb.tobytes()
    back = decode_blob(encode_blob(mask, "mask"), "mask", path)
    assert back.dtype == np.bool_ and np.array_equal(back, mask)
    assert encode_blob(rgb.copy(), "rgb") == encode_blob(
        rgb, "rgb"
    )  # deterministic: equal arrays, equal names


def test_a_newer_schema_version_is_refused_naming_file_and_versions(kb_dir, capsys):
    from agents.cli import main

    conn = sqlite3.connect(kb_dir / "kb.sqlite")
    conn.execute("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    conn.commit()
    conn.close()
    db = kb_dir / "kb.sqlite"
    want = rf"{db}: written with knowledge base schema version 99, newer than version {SCHEMA_VERSION}"
    for opener in (
        lambda: KnowledgeBase(kb_dir),
        lambda: KnowledgeBase(kb_dir, readonly=True),
        lambda: verify(kb_dir),
    ):
        with pytest.raises(SchemaVersionError, match=want):
            opener()
    assert main(["kb", "info", str(kb_dir)]) == 1 and "schema version 99" in capsys.readouterr().err


def test_what_is_not_a_knowledge_base_is_named(tmp_path, capsys):
    from agents.cli import main

    with pytest.raises(KnowledgeBaseError, match=r"not a knowledge base \(.*kb.sqlite is missing\)"):
        KnowledgeBase(tmp_path)
    assert not (tmp_path / "kb.sqlite").exists()  # a failed open creates nothing
    (tmp_path / "kb.sqlite").write_bytes(b"not sqlite at all" * 100)
    with pytest.raises(KnowledgeBaseError, match="kb.sqlite"):
        KnowledgeBase(tmp_path)
    other = tmp_path / "other"
    other.mkdir()
    sqlite3.connect(other / "kb.sqlite").execute("CREATE TABLE t (x)").connection.close()
    with pytest.raises(KnowledgeBaseError, match="not a knowledge base"):
        KnowledgeBase(other, create=True)
    assert main(["kb", "verify", str(tmp_path / "missing")]) == 1  # a runtime failure, not a usage error
    assert "not a knowledge base" in capsys.readouterr().err


def test_lcd_kb_info_summarises_generations_kinds_and_sizes(kb_dir, capsys):
    from agents.cli import main

    assert main(["kb", "info", str(kb_dir)]) == 0
    out = capsys.readouterr().out
    assert "generations: 2 (0 .. 1); latest 1" in out and "init  {'stage': 'generic'}" in out
    assert "detected  detected        4" in out and "prior     coco            2" in out
    assert "kept by the filter: 0, rejected: 2, not filtered: 2" in out and "blobs/ 24 files" in out
    assert info(kb_dir) in out
