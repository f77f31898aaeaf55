"""The retraining feature cache: a frozen encoder's output for a fixed pair set.

After generation 1 the encoder is frozen, so :meth:`CSCDNet.encode` of a pair
(both branches' five feature maps plus the two correlation volumes) never
changes. :class:`FeatureCache` computes it once per pair and stores it, by
default as float16 (half the bytes, and the retrained F-score stays equal, see
docs/detector.md). Decoder training then gathers mini-batches from the cache
instead of running the encoder each step.

Memory is ``cache_bytes_per_pair(cfg) * len(pairs)``; the fine (1/2
resolution) level dominates, correlation volume included.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import torch

from lcd.data.pairs import PairBatch
from lcd.detect.batching import images_to_tensor
from lcd.detect.config import DetectorConfig
from lcd.detect.cscd import CSCDNet, Features

__all__ = ["FeatureCache", "cache_bytes_per_pair", "feature_shapes"]

_DTYPES = {"float16": torch.float16, "float32": torch.float32}


def feature_shapes(cfg: DetectorConfig) -> list[tuple[int, int, int]]:
    """(C, H, W) of each :meth:`CSCDNet.encode` map for one pair (no compute: meta device).

    Memoised per config: tracing the model on the meta device takes ~0.3 s, which
    every retraining paid once before it.
    """
    return list(_feature_shapes(cfg))


@lru_cache(maxsize=32)
def _feature_shapes(cfg: DetectorConfig) -> tuple[tuple[int, int, int], ...]:
    with torch.device("meta"):
        model = CSCDNet(cfg).eval()
        x = torch.empty(1, 3, cfg.height, cfg.width)
        with torch.no_grad():
            feats = model.encode(x, x)
    return tuple((f.shape[1], f.shape[2], f.shape[3]) for f in feats)  # (C, H, W) per level


def cache_bytes_per_pair(cfg: DetectorConfig) -> int:
    """Bytes one pair takes in the cache, at ``cfg.cache_dtype``."""
    itemsize = torch.empty(0, dtype=_DTYPES[cfg.cache_dtype]).element_size()
    return itemsize * sum(c * h * w for c, h, w in feature_shapes(cfg))


class FeatureCache:
    """Encoder features of N pairs, one (N, H_i, W_i, C_i) channels-last tensor per level.

    Channels-last storage makes :meth:`gather` return NCHW views with
    channels-last strides, the layout the decoder's convs run fastest in on CPU.
    """

    def __init__(self, levels_nhwc: list[torch.Tensor]) -> None:
        if len(levels_nhwc) != 5 or len({len(t) for t in levels_nhwc}) != 1:
            raise ValueError("FeatureCache needs 5 level tensors with one pair count")
        self.levels = levels_nhwc  # each (N, H_i, W_i, C_i)

    @staticmethod
    def build(model: CSCDNet, pairs: PairBatch, batch_size: int, dtype: str) -> FeatureCache:
        """Encode every pair once (eval mode, no grad) and store it as ``dtype``."""
        if dtype not in _DTYPES:
            raise ValueError(f"unknown cache dtype {dtype!r}; valid: {', '.join(_DTYPES)}")
        device = next(model.parameters()).device
        was_training = model.training
        model.eval()
        chunks: list[Features] = []
        with torch.no_grad():
            for start in range(0, len(pairs), batch_size):
                part = pairs.subset(slice(start, start + batch_size))
                ref = images_to_tensor(part.ref, device)
                live = images_to_tensor(part.live, device)
                feats = model.encode(ref, live)  # 5 x (b, C, h, w)
                chunks.append([f.permute(0, 2, 3, 1).to(_DTYPES[dtype]) for f in feats])
        model.train(was_training)
        return FeatureCache([torch.cat([c[i] for c in chunks]).contiguous() for i in range(5)])

    def __len__(self) -> int:
        return int(self.levels[0].shape[0])

    @property
    def nbytes(self) -> int:
        """Total bytes held."""
        return sum(t.numel() * t.element_size() for t in self.levels)

    def gather(self, index: np.ndarray) -> Features:
        """Float32 features of the pairs ``index`` (an int array), in that order."""
        idx = torch.as_tensor(index, dtype=torch.long, device=self.levels[0].device)
        return [t.index_select(0, idx).float().permute(0, 3, 1, 2) for t in self.levels]
