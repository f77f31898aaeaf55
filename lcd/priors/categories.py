"""The generic object categories of the paper (its COCO prior) in one place."""

from __future__ import annotations

__all__ = ["GENERIC_CATEGORIES", "check_categories"]

GENERIC_CATEGORIES: tuple[str, ...] = (
    "apple",
    "bottle",
    "fork",
    "spoon",
    "toothbrush",
    "banana",
    "cup",
    "handbag",
    "sports ball",
)
"""The nine MS-COCO categories the paper uses as generic object priors, in its order."""


def check_categories(categories: tuple[str, ...] | list[str], valid: tuple[str, ...]) -> tuple[str, ...]:
    """Validate requested category names against ``valid``.

    Args:
        categories: requested names; must be non-empty, without duplicates.
        valid: the names that exist.

    Returns:
        The requested names as a tuple, in the order given.

    Raises:
        ValueError: if ``categories`` is empty, has duplicates or names an unknown category
            (the message lists the valid ones).
    """
    if isinstance(categories, str):
        raise ValueError(f"categories must be a list of names, got the string {categories!r}")
    names = tuple(categories)
    if not names:
        raise ValueError("categories must name at least one category")
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"categories has duplicates: {duplicates}")
    unknown = [n for n in names if n not in valid]
    if unknown:
        raise ValueError(f"unknown categories {unknown}; valid ones: {sorted(valid)}")
    return names
