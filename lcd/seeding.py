"""One seed decides everything: derive independent, named random streams from it.

Every function that needs randomness takes an explicit ``np.random.Generator``;
this module is the one place that turns a seed plus a path of keys into one.
The same ``(seed, *keys)`` gives the same stream in any process.
"""

from __future__ import annotations

import hashlib
import zlib

import numpy as np

__all__ = ["child_rng", "child_seed", "stable_hash"]


def stable_hash(text: str) -> int:
    """A 32-bit hash of ``text`` that, unlike ``hash()``, is the same in every process."""
    return zlib.crc32(text.encode("utf-8")) & 0xFFFFFFFF


def _entropy(seed: int, keys: tuple[int | str, ...]) -> list[int]:
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    words = [int(seed)]
    for key in keys:
        if isinstance(key, str):
            words.append(stable_hash(key))
        elif isinstance(key, (int, np.integer)) and not isinstance(key, bool) and key >= 0:
            words.append(int(key))
        else:
            raise ValueError(f"rng keys must be str or non-negative int, got {key!r}")
    return words


def child_rng(seed: int, *keys: int | str) -> np.random.Generator:
    """A generator for the stream named by ``keys`` under ``seed``.

    Example: ``child_rng(7, "round", 3, "noise")`` is independent of
    ``child_rng(7, "round", 3, "placement")`` and of every other path.
    """
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(_entropy(seed, keys))))


def child_seed(seed: int, *keys: int | str) -> int:
    """A 63-bit integer seed for the stream named by ``keys`` (e.g. for ``torch.manual_seed``)."""
    digest = hashlib.sha256(repr(_entropy(seed, keys)).encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1
