"""Durable small-file writes: a temporary file in the same folder, fsync, rename, fsync the folder.

A crash at any moment leaves either the old file or the new one, never a
partial one (POSIX ``rename`` is atomic within a file system). Used for the
files of a run directory that are not in the knowledge base (``run.json``,
``metrics.jsonl``, a saved filter).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import torch

__all__ = ["fsync_folder", "save_torch_atomic", "write_bytes_atomic", "write_text_atomic"]


def fsync_folder(folder: str | os.PathLike[str]) -> None:
    """fsync ``folder`` so a rename inside it is durable (a no-op where the file system cannot)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Replace ``path`` by ``data`` atomically and durably; returns the path."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if exc.filename is None:  # a failed write or fsync names no file (a full disk): name it
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_folder(path.parent)
    return path


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """:func:`write_bytes_atomic` of UTF-8 ``text``."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def save_torch_atomic(path: str | os.PathLike[str], obj: object) -> Path:
    """``torch.save(obj)`` to ``path`` through :func:`write_bytes_atomic`."""
    buf = io.BytesIO()
    torch.save(obj, buf)
    return write_bytes_atomic(path, buf.getvalue())
