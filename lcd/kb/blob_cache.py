"""A bounded in-memory cache of decoded, hash-checked blobs.

Blobs are content-addressed (a file's name is the SHA-256 of its bytes) and
never change once committed, so a blob decoded and verified once can be
handed out again without reading, hashing and decoding its file: a lifelong
run reads the same reference frames and priors every generation. Cached
arrays are read-only, shared by every entry that names the blob.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import numpy as np

__all__ = ["BlobCache", "DEFAULT_BLOB_CACHE_BYTES"]

DEFAULT_BLOB_CACHE_BYTES = 64 * 2**20  # per open knowledge base


class BlobCache:
    """Least-recently-used decoded blobs by SHA-256, at most ``max_bytes`` of arrays (0: off)."""

    def __init__(self, max_bytes: int = DEFAULT_BLOB_CACHE_BYTES) -> None:
        if max_bytes < 0:
            raise ValueError(f"blob cache max_bytes must be >= 0, got {max_bytes}")
        self.max_bytes = int(max_bytes)
        self.nbytes = 0
        self._arrays: OrderedDict[tuple[str, str], np.ndarray] = OrderedDict()

    def __len__(self) -> int:
        return len(self._arrays)

    def get(self, sha: str, kind: str, read: Callable[[], np.ndarray]) -> np.ndarray:
        """The decoded blob ``sha`` of ``kind``, from the cache or else from ``read()`` (then kept)."""
        key = (sha, kind)
        arr = self._arrays.get(key)
        if arr is not None:
            self._arrays.move_to_end(key)
            return arr
        arr = read()
        if arr.nbytes > self.max_bytes:
            return arr
        arr.flags.writeable = False
        self._arrays[key] = arr
        self.nbytes += arr.nbytes
        while self.nbytes > self.max_bytes:
            _, old = self._arrays.popitem(last=False)
            self.nbytes -= old.nbytes
        return arr

    def clear(self) -> None:
        """Drop every cached blob."""
        self._arrays.clear()
        self.nbytes = 0
