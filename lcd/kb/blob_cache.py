"""A bounded in-memory cache of decoded, hash-checked blobs.

Blobs are content-addressed (a file's name is the SHA-256 of its bytes) and
never change once committed, so a blob decoded and verified once can be
handed out again without reading, hashing and decoding its file: a lifelong
run reads the same reference frames and priors every generation. Cached
arrays are read-only, shared by every entry that names the blob.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lcd.lru import BytesLRU

__all__ = ["BlobCache", "DEFAULT_BLOB_CACHE_BYTES"]

DEFAULT_BLOB_CACHE_BYTES = 64 * 2**20  # per open knowledge base


class BlobCache:
    """Least-recently-used decoded blobs by SHA-256, at most ``max_bytes`` of arrays (0: off)."""

    def __init__(self, max_bytes: int = DEFAULT_BLOB_CACHE_BYTES) -> None:
        self._lru: BytesLRU[np.ndarray] = BytesLRU(max_bytes, "blob cache")

    def __len__(self) -> int:
        return len(self._lru)

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays held."""
        return self._lru.nbytes

    def get(self, sha: str, kind: str, read: Callable[[], np.ndarray]) -> np.ndarray:
        """The decoded blob ``sha`` of ``kind``, from the cache or else from ``read()`` (then kept)."""
        arr = self._lru.get((sha, kind))
        if arr is not None:
            return arr
        arr = read()
        if arr.nbytes <= self._lru.max_bytes:
            arr.flags.writeable = False
            self._lru.put((sha, kind), arr, arr.nbytes)
        return arr

    def clear(self) -> None:
        """Drop every cached blob."""
        self._lru.clear()
