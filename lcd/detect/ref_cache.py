"""A cache of the reference branch's feature maps, for repeated predictions on the same reference frames.

A lifelong run predicts on pairs whose reference side is always the same
stack of reference frames (the validation round every generation, each new
drive, the test round), and after generation 1 the encoder never changes.
:class:`RefFeatureCache` keeps ``CSCDNet.encode_ref`` of each batch of
reference images it has seen, keyed by the bytes of that batch and by the
reference branch's weights, so ``predict`` runs only the live branch, the
correlations and the decoder for it. The maps are computed from exactly the
batch a call without the cache would encode, so predictions are
bit-identical either way.
"""

from __future__ import annotations

import hashlib
import weakref
from collections.abc import Callable

import numpy as np
import torch

from lcd.detect.cscd import CSCDNet
from lcd.lru import BytesLRU

__all__ = ["DEFAULT_REF_CACHE_BYTES", "RefFeatureCache"]

DEFAULT_REF_CACHE_BYTES = 256 * 2**20  # quick preset: 0.58 MB per reference frame


class RefFeatureCache:
    """Least-recently-used ``encode_ref`` outputs by (reference weights, batch bytes), at most ``max_bytes``."""

    def __init__(self, max_bytes: int = DEFAULT_REF_CACHE_BYTES) -> None:
        self._lru: BytesLRU[list[torch.Tensor]] = BytesLRU(max_bytes, "reference feature cache")
        self.hits = self.misses = 0
        self._digests: weakref.WeakKeyDictionary[CSCDNet, tuple[tuple[int, ...], str]] = (
            weakref.WeakKeyDictionary()
        )

    def __len__(self) -> int:
        return len(self._lru)

    @property
    def nbytes(self) -> int:
        """Bytes of the maps held."""
        return self._lru.nbytes

    @property
    def max_bytes(self) -> int:
        """The bound on :attr:`nbytes`."""
        return self._lru.max_bytes

    def _weights_digest(self, model: CSCDNet) -> str:
        """SHA-256 of the reference branch's state and device, recomputed when a tensor changed."""
        tensors = [*model.encoder_ref.parameters(), *model.encoder_ref.buffers()]
        # torch bumps a tensor's ``_version`` on every in-place write (optimiser steps, load_state_dict),
        # so the stamp tells whether the weights hashed last time may have changed; a copied model
        # has new storage, so it is hashed once and then hits the same maps as the original
        stamp = tuple(x for t in tensors for x in (t.data_ptr(), t._version))
        known = self._digests.get(model)
        if known is not None and known[0] == stamp:
            return known[1]
        h = hashlib.sha256(str(tensors[0].device).encode())
        for name, t in model.encoder_ref.state_dict().items():
            h.update(name.encode())
            h.update(t.detach().cpu().contiguous().numpy().tobytes())
        digest = h.hexdigest()
        self._digests[model] = (stamp, digest)
        return digest

    def maps(
        self, model: CSCDNet, ref: np.ndarray, compute: Callable[[], list[torch.Tensor]]
    ) -> list[torch.Tensor]:
        """``compute()`` (the model's ``encode_ref`` of the uint8 batch ``ref``), from the cache when seen."""
        batch = np.ascontiguousarray(ref)
        h = hashlib.sha256(repr((batch.shape, batch.dtype.str)).encode())
        h.update(batch.data)  # the array's buffer, as hashing the array itself
        key = (self._weights_digest(model), h.hexdigest())
        hit = self._lru.get(key)
        if hit is not None:
            self.hits += 1
            return hit
        self.misses += 1
        maps = compute()
        self._lru.put(key, maps, sum(m.numel() * m.element_size() for m in maps))
        return maps

    def clear(self) -> None:
        """Drop every cached map."""
        self._lru.clear()
