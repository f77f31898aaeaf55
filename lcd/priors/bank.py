"""The embedded generic object bank: the nine categories, rendered by the project itself.

So that everything runs on a fresh machine without downloading COCO, each
generic prior is a procedural object (:mod:`lcd.priors.objects`, built of
:mod:`lcd.shapes`) rendered in a pybullet studio (:mod:`lcd.priors.studio`):
random shape, colours, textures and viewpoint, bright frontal light, neutral
background, exact mask from the segmentation buffer. Like COCO for the paper, this look is out of the
workspaces' domain on purpose.

``build_generic_bank`` is deterministic: the same generator state gives
byte-identical priors. ``generic_bank`` keys an in-process cache by
``(n_per_category, seed, size, categories, defects)``; its arrays are read-only.
With ``defects`` (a :class:`~lcd.priors.defects.BankDefects`) a seeded share of the
priors carries COCO-like cut-out defects; None gives the clean bank.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import cv2
import numpy as np

from lcd.priors.categories import GENERIC_CATEGORIES, check_categories
from lcd.priors.defects import BankDefects, apply_defects
from lcd.priors.objects import build_object
from lcd.priors.studio import StudioConfig, StudioRenderer
from lcd.priors.types import ObjectPrior
from lcd.seeding import child_rng

__all__ = ["build_generic_bank", "contact_sheet", "generic_bank"]


def build_generic_bank(
    n_per_category: int,
    rng: np.random.Generator,
    size: int = 128,
    categories: Sequence[str] = GENERIC_CATEGORIES,
    studio: StudioConfig | None = None,
) -> list[ObjectPrior]:
    """Render ``n_per_category`` generic priors of each category.

    Args:
        n_per_category: priors per category (>= 1).
        rng: draws every shape, colour, texture and viewpoint, in a fixed order.
        size: side of the square render (pixels); each crop is at most this big.
        categories: which of the nine generic categories, in output order.
        studio: camera and light; its ``size`` is replaced by ``size``.

    Returns:
        ``len(categories) * n_per_category`` priors (``source="generic"``), grouped by
        category; ``meta`` holds the index and the viewpoint (degrees).
    """
    if not isinstance(n_per_category, (int, np.integer)) or n_per_category < 1:
        raise ValueError(f"n_per_category must be an int >= 1, got {n_per_category!r}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    names = check_categories(list(categories), GENERIC_CATEGORIES)
    base = studio or StudioConfig()
    config = StudioConfig(**{**base.__dict__, "size": int(size)})
    priors: list[ObjectPrior] = []
    with StudioRenderer(config) as renderer:
        for name in names:
            for index in range(n_per_category):
                rgb, mask, view = renderer.render(build_object(name, rng), rng)
                meta = {"index": index, **view}  # no timings: a prior is the same in every process
                priors.append(ObjectPrior(rgb, mask, name, "generic", None, meta))
    return priors


@functools.lru_cache(maxsize=8)
def _cached(
    n: int, seed: int, size: int, categories: tuple[str, ...], defects: BankDefects | None
) -> tuple[ObjectPrior, ...]:
    if defects is None:
        priors = build_generic_bank(n, child_rng(seed, "generic_bank"), size, categories)
    else:
        priors = apply_defects(_cached(n, seed, size, categories, None), defects, seed)
    for prior in priors:
        prior.rgb.flags.writeable = False
        prior.mask.flags.writeable = False
    return tuple(priors)


def generic_bank(
    n_per_category: int,
    seed: int,
    size: int = 128,
    categories: Sequence[str] = GENERIC_CATEGORIES,
    defects: BankDefects | None = None,
) -> list[ObjectPrior]:
    """:func:`build_generic_bank` with ``child_rng(seed, "generic_bank")``, cached in process.

    Calls with the same arguments share one rendering; the priors' arrays are read-only
    (copy before editing). ``defects``: None (the default) is the clean bank; a
    :class:`BankDefects` applies :func:`~lcd.priors.defects.apply_defects` with ``seed``
    to it (every prior's ``meta["defects"]`` then lists its defects, ``[]`` if clean).
    """
    if defects is not None and not isinstance(defects, BankDefects):
        raise TypeError(f"defects must be a BankDefects or None, got {type(defects).__name__}")
    return list(_cached(int(n_per_category), int(seed), int(size), tuple(categories), defects))


def contact_sheet(
    priors: Sequence[ObjectPrior], columns: int, cell: int = 96, show_mask: bool = True
) -> np.ndarray:
    """Tile priors into one RGB image; each cell shows the crop, then (optionally) its mask.

    Args:
        priors: the priors, tiled row by row.
        columns: priors per row.
        cell: side of a square cell (pixels); crops are scaled to fit, keeping aspect.
        show_mask: put each prior's mask (white on black) beside its crop.

    Returns:
        (rows * cell, columns * cell * (2 if show_mask else 1), 3) uint8.
    """
    if not priors or columns < 1:
        raise ValueError("contact_sheet needs at least one prior and columns >= 1")
    rows = -(-len(priors) // columns)
    per = 2 if show_mask else 1
    sheet = np.full((rows * cell, columns * cell * per, 3), 255, np.uint8)
    for i, prior in enumerate(priors):
        h, w = prior.mask.shape
        scale = (cell - 4) / max(h, w)
        dsize = (max(1, round(w * scale)), max(1, round(h * scale)))
        tiles = [cv2.resize(prior.rgb, dsize, interpolation=cv2.INTER_AREA)]
        if show_mask:
            # the third positional is dst, so the mask is resized bilinearly; kept as the sheets were made
            m = cv2.resize(prior.mask.astype(np.uint8) * 255, dsize, cv2.INTER_NEAREST)  # type: ignore[call-overload]
            tiles.append(np.repeat(m[:, :, None], 3, axis=2))
        r, c = divmod(i, columns)
        for k, tile in enumerate(tiles):
            y = r * cell + (cell - tile.shape[0]) // 2
            x = (c * per + k) * cell + (cell - tile.shape[1]) // 2
            sheet[y : y + tile.shape[0], x : x + tile.shape[1]] = tile
    return sheet
