"""From numpy pairs to torch tensors, and the seeded mini-batch index stream."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["batch_indices", "images_to_tensor", "masks_to_tensor"]


def images_to_tensor(images: np.ndarray, device: torch.device) -> torch.Tensor:
    """(B, H, W, 3) uint8 images -> (B, 3, H, W) float32 in [0, 255] on ``device``."""
    if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
        raise ValueError(f"images must be (B, H, W, 3) uint8, got {images.shape} {images.dtype}")
    t = torch.from_numpy(np.ascontiguousarray(images)).to(device)
    return t.permute(0, 3, 1, 2).float().contiguous()  # (B, 3, H, W)


def masks_to_tensor(masks: np.ndarray, device: torch.device) -> torch.Tensor:
    """(B, H, W) bool masks -> (B, H, W) bool tensor on ``device``."""
    if masks.ndim != 3 or masks.dtype != np.bool_:
        raise ValueError(f"masks must be (B, H, W) bool, got {masks.shape} {masks.dtype}")
    return torch.from_numpy(np.ascontiguousarray(masks)).to(device)


def batch_indices(rng: np.random.Generator, num_pairs: int, batch_size: int, iterations: int) -> np.ndarray:
    """(iterations, batch_size) pair indices: consecutive shuffled epochs, cut into batches.

    Every pair is seen once per epoch; with fewer pairs than ``batch_size`` a
    batch repeats pairs. Cached and naive retraining call this with the same
    generator so they see exactly the same batches.
    """
    if num_pairs < 1:
        raise ValueError(f"need at least one training pair, got {num_pairs}")
    if batch_size < 1 or iterations < 0:
        raise ValueError(f"batch_size must be >= 1 and iterations >= 0, got {batch_size}, {iterations}")
    need = batch_size * iterations
    epochs = -(-need // num_pairs)
    stream = np.concatenate([rng.permutation(num_pairs) for _ in range(epochs)] or [np.zeros(0, int)])
    return stream[:need].reshape(iterations, batch_size).astype(np.int64)
