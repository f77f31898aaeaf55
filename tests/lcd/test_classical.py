"""Tests of the classical difference baseline (lcd.classical)."""

from __future__ import annotations

import numpy as np
import pytest

from lcd.classical import (
    BaselineConfig,
    classical_change,
    classical_change_batch,
    difference_map,
)
from lcd.metrics import f_score


def _scene(seed: int = 0, height: int = 96, width: int = 128) -> np.ndarray:
    """A smooth, low-contrast background: a gradient plus mild sensor noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:height, :width]
    base = 60 + 40 * xx / width + 20 * yy / height
    img = np.dstack([base, base * 0.9, base * 1.1]) + rng.normal(0, 2, (height, width, 3))
    return np.clip(img, 0, 255).astype(np.uint8)


def _noisy_copy(img: np.ndarray, seed: int) -> np.ndarray:
    noise = np.random.default_rng(seed).normal(0, 2, img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


def _with_square(img: np.ndarray, y: int, x: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    out = img.copy()
    out[y : y + size, x : x + size] = (220, 40, 40)
    gt = np.zeros(img.shape[:2], dtype=bool)
    gt[y : y + size, x : x + size] = True
    return out, gt


def test_pasted_square_is_found() -> None:
    ref = _scene()
    live, gt = _with_square(_noisy_copy(ref, 1), 40, 60, 8)
    mask = classical_change(ref, live)
    assert f_score(mask, gt) > 0.8


@pytest.mark.parametrize("distance", ["max", "l2"])
def test_identical_and_noise_only_images_give_empty_masks(distance: str) -> None:
    config = BaselineConfig(distance=distance)
    ref = _scene()
    assert not classical_change(ref, ref, config=config).any()
    flat = np.full((48, 64, 3), 77, np.uint8)
    assert not classical_change(flat, flat, config=config).any()
    assert not classical_change(ref, _noisy_copy(ref, 3), config=config).any()


def test_invalid_pixels_are_never_flagged() -> None:
    ref = _scene()
    live, gt = _with_square(ref, 40, 0, 12)
    live[:, :10] = 0  # black fill outside an alignment warp
    valid = np.ones(ref.shape[:2], dtype=bool)
    valid[:, :10] = False
    mask = classical_change(ref, live, valid)
    assert not mask[:, :10].any()
    assert mask[42:50, 12:].any()  # the visible part of the square is still found
    score = difference_map(ref, live, valid)
    assert (score[~valid] == 0).all()
    # the black border does not bleed into valid pixels next to it
    assert score[:30, 10:14].max() < 10


def test_min_area_and_opening_drop_specks() -> None:
    ref = _scene()
    live, gt = _with_square(ref, 10, 10, 2)
    live[50:60, 70:80] = (220, 40, 40)
    assert not classical_change(ref, live)[10:12, 10:12].any()
    loose = BaselineConfig(open_radius=0, close_radius=0, min_area_px=1)
    assert classical_change(ref, live, config=loose)[10:12, 10:12].all()


def test_difference_map_peaks_on_change() -> None:
    ref = _scene()
    live, gt = _with_square(ref, 40, 60, 8)
    score = difference_map(ref, live, config=BaselineConfig(blur_sigma=0))
    assert score.dtype == np.float32 and score.shape == gt.shape
    assert score[gt].min() > score[~gt].max()


def test_fixed_threshold() -> None:
    ref = _scene()
    live, gt = _with_square(ref, 40, 60, 8)
    mask = classical_change(ref, live, config=BaselineConfig(threshold="fixed", min_threshold=50))
    assert f_score(mask, gt) > 0.8


def test_batch_matches_single() -> None:
    refs = np.stack([_scene(0), _scene(1)])
    live0, _ = _with_square(refs[0], 40, 60, 8)
    lives = np.stack([live0, refs[1]])
    valids = np.ones(refs.shape[:3], dtype=bool)
    valids[1, :, :5] = False
    masks = classical_change_batch(refs, lives, valids)
    for i in range(2):
        assert np.array_equal(masks[i], classical_change(refs[i], lives[i], valids[i]))
    assert masks[0].any() and not masks[1].any()


def test_input_errors() -> None:
    ref = _scene()
    with pytest.raises(ValueError, match="same size"):
        classical_change(ref, ref[:40])
    with pytest.raises(ValueError, match="uint8"):
        difference_map(ref, ref.astype(np.float32))
    with pytest.raises(ValueError, match="valid must be"):
        classical_change(ref, ref, np.ones((96, 128), dtype=np.uint8))
    with pytest.raises(ValueError, match="refs and lives"):
        classical_change_batch(ref, ref)
    with pytest.raises(ValueError, match="valids"):
        classical_change_batch(ref[None], ref[None], np.ones((2, 96, 128), dtype=bool))
    with pytest.raises(ValueError, match="distance"):
        BaselineConfig(distance="l1")
    with pytest.raises(ValueError, match="open_radius"):
        BaselineConfig(open_radius=-1)
