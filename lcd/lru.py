"""A least-recently-used mapping bounded by the bytes of its values (the caches of lcd.kb and lcd.detect)."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

__all__ = ["BytesLRU"]

V = TypeVar("V")


class BytesLRU(Generic[V]):
    """Values with their sizes; the least recently used go first once their sizes pass ``max_bytes`` (0: none kept)."""

    def __init__(self, max_bytes: int, what: str = "cache") -> None:
        if max_bytes < 0:
            raise ValueError(f"{what} max_bytes must be >= 0, got {max_bytes}")
        self.max_bytes = int(max_bytes)
        self.nbytes = 0
        self._items: OrderedDict[Hashable, tuple[V, int]] = OrderedDict()

    def __len__(self) -> int:
        return len(self._items)

    def get(self, key: Hashable) -> V | None:
        """The value of ``key`` (now the most recently used), or None."""
        item = self._items.get(key)
        if item is None:
            return None
        self._items.move_to_end(key)
        return item[0]

    def put(self, key: Hashable, value: V, size: int) -> bool:
        """Keep ``value`` of ``size`` bytes under ``key``, unless it alone is over the bound; True if kept."""
        if size > self.max_bytes:
            return False
        old = self._items.pop(key, None)
        if old is not None:
            self.nbytes -= old[1]
        self._items[key] = (value, size)
        self.nbytes += size
        while self.nbytes > self.max_bytes:
            _, (_, dropped) = self._items.popitem(last=False)
            self.nbytes -= dropped
        return True

    def clear(self) -> None:
        """Drop everything."""
        self._items.clear()
        self.nbytes = 0
