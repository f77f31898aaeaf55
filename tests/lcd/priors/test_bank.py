"""The embedded generic bank: determinism, categories, masks, studio and parts."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lcd.priors.bank import build_generic_bank, contact_sheet, generic_bank
from lcd.priors.categories import GENERIC_CATEGORIES
from lcd.priors.objects import build_object

SIZE = 48  # small renders keep the tests fast


@pytest.fixture(scope="module")
def bank():
    return build_generic_bank(2, np.random.default_rng(7), size=SIZE)


def test_every_category_with_clean_masks(bank):
    assert [p.category for p in bank] == [c for c in GENERIC_CATEGORIES for _ in range(2)]
    for prior in bank:
        assert prior.source == "generic" and prior.filter_score is None
        h, w = prior.mask.shape
        assert h <= SIZE and w <= SIZE
        assert prior.area >= 20, prior.category  # a visible object, not a speck
        assert not prior.meta["touches_border"]
        # The crop is the mask's box plus the studio's 2-pixel margin.
        rows, cols = np.flatnonzero(prior.mask.any(1)), np.flatnonzero(prior.mask.any(0))
        assert rows[0] <= 2 and cols[0] <= 2 and rows[-1] >= h - 3 and cols[-1] >= w - 3
        # Away from the object the background is the studio's uniform grey; only pixels next
        # to the mask may blend with the object (anti-aliasing by supersampling).
        near = cv2.dilate(prior.mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        assert (prior.rgb[~near] == 236).all()


def test_same_seed_gives_identical_bytes(bank):
    again = build_generic_bank(2, np.random.default_rng(7), size=SIZE)
    for a, b in zip(bank, again, strict=True):
        assert a.rgb.tobytes() == b.rgb.tobytes() and a.mask.tobytes() == b.mask.tobytes()
    other = build_generic_bank(1, np.random.default_rng(8), size=SIZE, categories=["apple"])
    assert other[0].rgb.tobytes() != bank[0].rgb.tobytes()


def test_cached_bank_is_shared_and_read_only():
    a = generic_bank(1, seed=3, size=32, categories=("cup", "fork"))
    b = generic_bank(1, seed=3, size=32, categories=("cup", "fork"))
    assert a[0] is b[0] and [p.category for p in a] == ["cup", "fork"]
    with pytest.raises(ValueError, match="read-only"):
        a[0].rgb[0, 0] = 0


def test_contact_sheet_shape(bank):
    sheet = contact_sheet(bank, columns=6, cell=40)
    assert sheet.shape == (3 * 40, 6 * 40 * 2, 3) and sheet.dtype == np.uint8


@pytest.mark.parametrize("category", GENERIC_CATEGORIES)
def test_builders_are_deterministic(category):
    a = build_object(category, np.random.default_rng(1))
    b = build_object(category, np.random.default_rng(1))
    assert len(a.parts) == len(b.parts) >= 1
    assert [p.position for p in a.parts] == [p.position for p in b.parts]
    assert a.textures.keys() == b.textures.keys() == {p.texture for p in a.parts} - {None}
    assert all(np.array_equal(a.textures[k], b.textures[k]) for k in a.textures)


def test_bad_arguments():
    with pytest.raises(ValueError, match="unknown categories"):
        build_generic_bank(1, np.random.default_rng(0), categories=["phone"])
    with pytest.raises(ValueError, match="n_per_category"):
        build_generic_bank(0, np.random.default_rng(0))
    with pytest.raises(TypeError, match="Generator"):
        build_generic_bank(1, 0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="valid ones"):
        build_object("phone", np.random.default_rng(0))
