"""Edge images: shape, range, flat crops, box cropping."""

from __future__ import annotations

import numpy as np
import pytest

from lcd.priors.edges import (
    EDGE_SIZES,
    crop_to_mask,
    edge_image,
    edge_images,
    mask_box,
    sobel_magnitude,
)
from lcd.priors.types import ObjectPrior


def _square(h=30, w=40) -> np.ndarray:
    rgb = np.full((h, w, 3), 40, np.uint8)
    rgb[8:22, 10:30] = 220
    return rgb


@pytest.mark.parametrize("size", sorted(EDGE_SIZES.values()))
def test_shape_dtype_range(size):
    out = edge_image(_square(), size=size)
    assert out.shape == (size, size) and out.dtype == np.float32
    assert 0.0 <= out.min() and out.max() <= 1.0 and out.max() > 0.5


def test_flat_crop_has_no_edges():
    flat = np.full((17, 23, 3), 123, np.uint8)
    assert not sobel_magnitude(flat).any()
    assert not edge_image(flat, size=32).any()


def test_edges_sit_on_the_square_outline():
    mag = sobel_magnitude(_square())
    assert mag.max() == pytest.approx(1.0)
    assert mag[15, 20] == 0.0 and mag[2, 2] == 0.0  # inside and outside the square
    assert mag[8, 20] > 0.5 and mag[15, 10] > 0.5  # on its top and left sides


def test_crop_by_mask_box():
    rgb = _square()
    mask = np.zeros(rgb.shape[:2], bool)
    mask[5:12, 7:19] = True
    assert mask_box(mask) == (5, 12, 7, 19)
    crop, cmask = crop_to_mask(rgb, mask)
    assert crop.shape == (7, 12, 3) and cmask.all()
    np.testing.assert_array_equal(edge_image(rgb, mask, 32), edge_image(rgb[5:12, 7:19], None, 32))


def test_masked_mode_keeps_only_object_edges():
    rgb = np.zeros((20, 20, 3), np.uint8)
    rgb[:, 10:] = 255  # a strong edge in the background, at column 10
    mask = np.zeros((20, 20), bool)
    mask[:, :8] = True  # the object: the dark left part ...
    mask[19, 19] = True  # ... and one bright pixel, so the box is the whole image
    plain, masked = edge_image(rgb, mask, 20), edge_image(rgb, mask, 20, masked=True)
    assert plain[5:15, 9:11].min() > 0.5
    assert masked[5:15, 9:11].max() < 0.05 and not masked[:, :6].any()


def test_batch_of_priors_and_crops():
    prior = ObjectPrior(_square(), np.ones((30, 40), bool), "cup", "generic")
    out = edge_images([prior, _square()], 32)
    assert out.shape == (2, 32, 32)
    np.testing.assert_array_equal(out[0], out[1])


@pytest.mark.parametrize(
    ("rgb", "match"),
    [(np.zeros((4, 4), np.uint8), r"\(h, w, 3\)"), (np.zeros((4, 4, 3), np.float32), "uint8")],
)
def test_bad_input(rgb, match):
    with pytest.raises(ValueError, match=match):
        edge_image(rgb)
    with pytest.raises(ValueError, match="size"):
        edge_image(_square(), size=0)
    with pytest.raises(ValueError, match="empty"):
        mask_box(np.zeros((3, 3), bool))
