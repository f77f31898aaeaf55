"""Structural checks of an MS-COCO instances annotation file, with errors that say where.

Only what the prior loader relies on is checked: the top-level lists, and per
entry the keys and their types. Every error names the file, the list, the index
and the key, e.g. ``instances.json: annotations[12]: key 'bbox' must be a list
of 4 numbers, got str``.
"""

from __future__ import annotations

import json
from numbers import Real
from pathlib import Path
from typing import Any

__all__ = ["CocoFormatError", "read_coco_json"]


class CocoFormatError(ValueError):
    """The annotation file is not a COCO instances file the loader can use."""


_TOP_LEVEL = ("images", "annotations", "categories")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _require(entry: Any, where: str, key: str, check, expected: str) -> Any:
    if not isinstance(entry, dict):
        raise CocoFormatError(f"{where} must be an object, got {type(entry).__name__}")
    if key not in entry:
        raise CocoFormatError(f"{where}: missing key {key!r}")
    value = entry[key]
    if not check(value):
        got = type(value).__name__
        raise CocoFormatError(f"{where}: key {key!r} must be {expected}, got {got}")
    return value


def _check_segmentation(segm: Any, where: str) -> None:
    if isinstance(segm, list):
        if not segm:
            raise CocoFormatError(f"{where}: 'segmentation' is an empty polygon list")
        for k, poly in enumerate(segm):
            ok = isinstance(poly, list) and all(_is_number(v) for v in poly)
            if not ok or len(poly) < 6 or len(poly) % 2:
                raise CocoFormatError(
                    f"{where}: segmentation[{k}] must be a flat list of at least 3 (x, y) "
                    f"points (an even count >= 6 of numbers)"
                )
    elif isinstance(segm, dict):
        size = segm.get("size")
        if not (isinstance(size, list) and len(size) == 2 and all(_is_int(v) for v in size)):
            raise CocoFormatError(f"{where}: RLE segmentation needs 'size' [height, width] ints")
        if not isinstance(segm.get("counts"), (list, str)):
            raise CocoFormatError(f"{where}: RLE segmentation needs 'counts' (list or string)")
    else:
        raise CocoFormatError(
            f"{where}: 'segmentation' must be a polygon list or an RLE object, got {type(segm).__name__}"
        )


def _check_images(images: list, name: str) -> None:
    for i, img in enumerate(images):
        where = f"{name}: images[{i}]"
        _require(img, where, "id", _is_int, "an int")
        _require(img, where, "file_name", lambda v: isinstance(v, str) and v, "a non-empty string")
        for key in ("height", "width"):
            _require(img, where, key, lambda v: _is_int(v) and v > 0, "a positive int")


def _check_categories(categories: list, name: str) -> None:
    for i, cat in enumerate(categories):
        where = f"{name}: categories[{i}]"
        _require(cat, where, "id", _is_int, "an int")
        _require(cat, where, "name", lambda v: isinstance(v, str) and v, "a non-empty string")


def _is_bbox(value: Any) -> bool:
    return isinstance(value, list) and len(value) == 4 and all(_is_number(v) for v in value)


def _check_annotations(annotations: list, image_ids: set[int], cat_ids: set[int], name: str) -> None:
    for i, ann in enumerate(annotations):
        where = f"{name}: annotations[{i}]"
        _require(ann, where, "id", _is_int, "an int")
        if _require(ann, where, "image_id", _is_int, "an int") not in image_ids:
            raise CocoFormatError(f"{where}: image_id {ann['image_id']} is not in 'images'")
        if _require(ann, where, "category_id", _is_int, "an int") not in cat_ids:
            cat = ann["category_id"]
            raise CocoFormatError(f"{where}: category_id {cat} is not in 'categories'")
        _require(ann, where, "bbox", _is_bbox, "a list of 4 numbers [x, y, width, height]")
        _require(ann, where, "iscrowd", lambda v: _is_int(v) and v in (0, 1), "0 or 1")
        _check_segmentation(_require(ann, where, "segmentation", lambda v: True, ""), where)


def read_coco_json(path: Path) -> dict[str, Any]:
    """Read and check a COCO instances annotation file.

    Args:
        path: the ``instances_*.json`` file.

    Returns:
        The parsed dictionary, with ``images``, ``annotations`` and ``categories`` checked.

    Raises:
        FileNotFoundError: if ``path`` does not exist.
        CocoFormatError: if the file is not JSON, or a required key is missing or has the
            wrong type, or an annotation points at an image or category that is not listed.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"COCO annotation file not found: {path}")
    name = path.name
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CocoFormatError(f"{name}: not valid JSON ({err})") from err
    if not isinstance(data, dict):
        raise CocoFormatError(f"{name}: top level must be an object, got {type(data).__name__}")
    for key in _TOP_LEVEL:
        if key not in data:
            needs = list(_TOP_LEVEL)
            raise CocoFormatError(f"{name}: missing top-level key {key!r} (needs {needs})")
        if not isinstance(data[key], list):
            raise CocoFormatError(f"{name}: {key!r} must be a list, got {type(data[key]).__name__}")
    _check_images(data["images"], name)
    _check_categories(data["categories"], name)
    image_ids = {img["id"] for img in data["images"]}
    cat_ids = {cat["id"] for cat in data["categories"]}
    _check_annotations(data["annotations"], image_ids, cat_ids, name)
    return data
