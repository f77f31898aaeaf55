"""Content-addressed PNG blobs: encoding, crash-safe writing, checked reading.

A blob is one PNG file named by the SHA-256 of its bytes::

    DIR/blobs/ab/abcdef0123....png      ab = the first two hex digits of the name

Two kinds: ``"rgb"`` ((H, W, 3) uint8, stored as an 8-bit colour PNG) and
``"mask"`` ((H, W) bool, stored as an 8-bit grey PNG, 0 = False, 255 = True).
Encoding is deterministic (OpenCV, compression level 3), so equal arrays give
equal files and are stored once. Reading checks the hash before decoding, and
the decoded image against the kind and size its row records.
"""

from __future__ import annotations

import errno
import hashlib
import os
import struct
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from lcd.kb.errors import BlobError

__all__ = [
    "BLOB_KINDS",
    "BlobScan",
    "TEMP_PREFIX",
    "blob_path",
    "decode_blob",
    "encode_blob",
    "fsync_dir",
    "is_blob_name",
    "read_blob",
    "scan_blobs",
    "sha256_file",
    "write_blobs",
]

BLOB_KINDS = ("rgb", "mask")
TEMP_PREFIX = ".tmp-"  # blob files being written; the only temporary files in blobs/
WRITE_WORKERS = 8  # threads writing and fsyncing blob files of one commit
MAX_PIXELS = 64_000_000  # refuse to decode larger images
_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_HEX = frozenset("0123456789abcdef")


def encode_blob(arr: np.ndarray, kind: str) -> bytes:
    """PNG bytes of ``arr``: ``kind`` "rgb" for (H, W, 3) uint8 RGB, "mask" for (H, W) bool."""
    if kind == "rgb":
        data = np.ascontiguousarray(arr[:, :, ::-1])
    elif kind == "mask":
        data = arr.astype(np.uint8) * np.uint8(255)
    else:
        raise ValueError(f"blob kind must be one of {BLOB_KINDS}, got {kind!r}")
    ok, buf = cv2.imencode(".png", data, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise ValueError(f"could not encode a {arr.shape} {arr.dtype} array as a PNG")
    return buf.tobytes()


def blob_name(data: bytes) -> str:
    """The blob's name: the SHA-256 hex digest of its file bytes."""
    return hashlib.sha256(data).hexdigest()


def is_blob_name(name: str) -> bool:
    """True for a file name of the form ``<64 lowercase hex digits>.png``."""
    return len(name) == 68 and name.endswith(".png") and set(name[:64]) <= _HEX


def blob_path(blobs_dir: Path, sha: str) -> Path:
    """Where the blob named ``sha`` lives under ``blobs_dir``."""
    return blobs_dir / sha[:2] / f"{sha}.png"


def sha256_file(path: Path) -> str:
    """SHA-256 hex digest of the file at ``path`` (read in 1 MiB chunks)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# -- writing ---------------------------------------------------------------------------
def _write_all(fd: int, data: bytes) -> None:
    """Write every byte of ``data`` to ``fd`` (the one place blob bytes hit the disk; tests patch it)."""
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def fsync_dir(path: Path) -> None:
    """fsync the directory ``path`` so that renames and new entries in it are durable."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError as exc:  # some file systems cannot fsync a directory; nothing more can be done there
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP):
            raise
    finally:
        os.close(fd)


def _write_temp(path: Path, data: bytes, fault: Callable[[str], None]) -> None:
    """Write ``data`` to the new temporary file ``path`` and fsync it."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        _write_all(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)
    fault("blob_temp_written")


def write_blobs(
    blobs_dir: Path, blobs: dict[str, bytes], fault: Callable[[str], None], workers: int = WRITE_WORKERS
) -> None:
    """Make ``blobs`` (name -> PNG bytes) durable under ``blobs_dir`` before any row names them.

    Sequence: every blob goes to a temporary file in its final folder, written
    and fsynced (``workers`` threads in parallel: fsyncs that overlap share
    the file system's journal commits); only when all are durable is each
    renamed into place; then every folder that changed is fsynced, so the
    renames are durable too. ``fault`` is called with "blob_temp_written"
    after each temporary file and "blob_written" after each rename.

    Raises:
        OSError: a write, fsync or rename failed (e.g. ENOSPC); every temporary
            file is removed, blobs already renamed stay for the caller to remove.
    """
    folders = sorted({blob_path(blobs_dir, sha).parent for sha in blobs})
    new_folders = [f for f in folders if not f.is_dir()]
    for folder in new_folders:
        folder.mkdir()
    if new_folders:
        fsync_dir(blobs_dir)
    temps = {
        sha: blob_path(blobs_dir, sha).with_name(f"{TEMP_PREFIX}{sha}-{os.getpid()}.png") for sha in blobs
    }
    try:
        with ThreadPoolExecutor(max_workers=max(1, min(workers, len(blobs)))) as pool:
            futures = [pool.submit(_write_temp, temps[sha], data, fault) for sha, data in blobs.items()]
        for future in futures:  # every write has finished; raise the first failure
            future.result()
        for sha, tmp in temps.items():
            os.replace(tmp, blob_path(blobs_dir, sha))
            fault("blob_written")
        for folder in folders:
            fsync_dir(folder)
    except BaseException:
        for tmp in temps.values():
            tmp.unlink(missing_ok=True)
        raise


# -- scanning --------------------------------------------------------------------------
@dataclass(frozen=True)
class BlobScan:
    """The files under ``blobs/`` that are not committed blobs."""

    orphans: tuple[Path, ...]  # blob-named files that no blob row names
    temp_files: tuple[Path, ...]  # temporary files of an interrupted write
    unexpected: tuple[Path, ...]  # anything else (misplaced or foreign files and folders)


def scan_blobs(blobs_dir: Path, known: set[str]) -> BlobScan:
    """Sort the files under ``blobs_dir`` that are not among the ``known`` blob names (sorted paths)."""
    orphans, temp, unexpected = [], [], []
    for sub in sorted(blobs_dir.iterdir()):
        if not sub.is_dir() or len(sub.name) != 2:
            unexpected.append(sub)
            continue
        for path in sorted(sub.iterdir()):
            name = path.name
            if name.startswith(TEMP_PREFIX) and path.is_file():
                temp.append(path)
            elif not (is_blob_name(name) and name[:2] == sub.name and path.is_file()):
                unexpected.append(path)
            elif name[:64] not in known:
                orphans.append(path)
    return BlobScan(tuple(orphans), tuple(temp), tuple(unexpected))


# -- reading ---------------------------------------------------------------------------
def _png_size(data: bytes, path: Path) -> tuple[int, int]:
    if len(data) < 24 or data[:8] != _SIGNATURE or data[12:16] != b"IHDR":
        raise BlobError(f"{path}: not a PNG file (bad signature or header)")
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


def decode_blob(data: bytes, kind: str, path: Path) -> np.ndarray:
    """Decode PNG ``data`` (read from ``path``) as a blob of ``kind``; BlobError names ``path`` if it is not one."""
    width, height = _png_size(data, path)
    if width == 0 or height == 0 or width * height > MAX_PIXELS:
        raise BlobError(f"{path}: image size {width}x{height} is outside 1..{MAX_PIXELS} pixels")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise BlobError(f"{path}: undecodable PNG (truncated or corrupt)")
    if kind == "rgb":
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise BlobError(f"{path}: expected an 8-bit RGB PNG, got shape {img.shape} {img.dtype}")
        return np.ascontiguousarray(img[:, :, ::-1])
    if img.ndim != 2 or img.dtype != np.uint8:
        raise BlobError(f"{path}: expected an 8-bit grey mask PNG, got shape {img.shape} {img.dtype}")
    values = np.unique(img)
    if not set(values.tolist()) <= {0, 255}:
        raise BlobError(f"{path}: a mask PNG holds only 0 and 255, found values {values[:8].tolist()}")
    return img == 255


def read_blob(blobs_dir: Path, sha: str, kind: str, shape: tuple[int, int], owner: str) -> np.ndarray:
    """Read, hash-check and decode blob ``sha``; ``owner`` (e.g. "entry 7 (generation 2) rgb") goes in errors.

    Raises:
        BlobError: the file is missing, unreadable, its bytes do not hash to
            its name, or it does not decode to a ``kind`` image of ``shape`` (H, W).
    """
    path = blob_path(blobs_dir, sha)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise BlobError(f"{path}: blob file is missing (named by {owner})") from None
    except OSError as exc:
        raise BlobError(f"{path}: blob file cannot be read ({exc}; named by {owner})") from None
    got = blob_name(data)
    if got != sha:
        raise BlobError(f"{path}: blob file is corrupted: its bytes hash to {got} (named by {owner})")
    arr = decode_blob(data, kind, path)
    if arr.shape[:2] != tuple(shape):
        raise BlobError(
            f"{path}: decoded size {arr.shape[:2]} differs from its row's {tuple(shape)} ({owner})"
        )
    return arr
