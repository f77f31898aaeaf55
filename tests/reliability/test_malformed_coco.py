"""Malformed COCO annotation files: a clear CocoFormatError, never a crash inside pycocotools.

Adds what tests/lcd/priors/test_coco.py does not cover. Measured before the
checks existed: a polygon vertex at 1e9 px segfaulted the process, a NaN
coordinate and a garbage RLE string decoded to arbitrary masks, an RLE list
not covering the image raised pycocotools' bare "Invalid RLE mask
representation", a duplicated annotation id silently dropped an instance,
and ``file_name`` could read any file on the machine.
"""

from __future__ import annotations

import json
import os
import warnings

import cv2
import numpy as np
import pytest
from pycocotools import mask as mask_utils

from lcd.priors.coco import CocoFormatError, MissingCategoryWarning, load_coco_priors
from lcd.priors.coco_geometry import clip_polygon, far_outside, rle_string_counts

H, W = 40, 60
SQUARE = [20.0, 10.0, 40.0, 10.0, 40.0, 30.0, 20.0, 30.0]


def _valid() -> dict:
    return {
        "images": [{"id": 1, "file_name": "a.png", "height": H, "width": W}],
        "categories": [{"id": 47, "name": "cup"}],
        "annotations": [{"id": 5, "image_id": 1, "category_id": 47, "bbox": [20, 10, 20, 20],
                         "segmentation": [list(SQUARE)], "iscrowd": 0}],
    }  # fmt: skip


def _load(tmp_path, data, **kwargs):
    images = tmp_path / "images"
    images.mkdir(exist_ok=True)
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[10:30, 20:40] = (200, 50, 30)
    cv2.imwrite(str(images / "a.png"), rgb)
    path = tmp_path / "instances.json"
    path.write_text(json.dumps(data))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingCategoryWarning)
        return load_coco_priors(path, images, ["cup"], min_area=1, **kwargs)


def _ann(data):
    return data["annotations"][0]


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda d: _ann(d).__setitem__("segmentation", [[0, 0, float("nan"), 0, 30, 30]]),
            "non-finite coordinate",
        ),
        (lambda d: _ann(d).__setitem__("bbox", [0, 0, float("inf"), 4]), "bbox .* must be finite"),
        (lambda d: _ann(d).__setitem__("bbox", [0, 0, -3, 4]), "width and height >= 0"),
        (lambda d: d["annotations"].append(dict(_ann(d))), "annotations id 5 is used twice"),
        (lambda d: d["images"].append(dict(d["images"][0])), "images id 1 is used twice"),
        (lambda d: d["categories"].append({"id": 47, "name": "bottle"}), "categories id 47 is used twice"),
        (lambda d: d["images"][0].update(height=100_000, width=100_000), "more than 64000000 pixels"),
        (lambda d: _ann(d).__setitem__("category_id", 999), "category_id 999 is not in 'categories'"),
        (lambda d: _ann(d).__setitem__("id", "5"), r"annotations\[0\]: key 'id' must be an int, got str"),
        (lambda d: d.pop("categories"), "missing top-level key 'categories'"),
    ],
)
def test_inconsistent_or_non_finite_annotations(tmp_path, edit, match):
    data = _valid()
    edit(data)
    with pytest.raises(CocoFormatError, match=match):
        _load(tmp_path, data)


def test_a_list_at_top_level_and_no_categories(tmp_path):
    path = tmp_path / "instances.json"
    path.write_text("[]")
    with pytest.raises(CocoFormatError, match="top level must be an object, got list"):
        load_coco_priors(path, tmp_path, ["cup"])
    data = _valid()
    data["categories"], data["annotations"] = [], []
    with pytest.raises(ValueError, match=r"unknown categories \['cup'\]"):
        _load(tmp_path, data)


def _rle(counts):
    return {"size": [H, W], "counts": counts}


@pytest.mark.parametrize(
    ("segm", "match"),
    [
        (_rle([10, H * W]), f"add up to {10 + H * W} pixels, the image has {H}x{W}"),
        (_rle([10, 20]), "add up to 30 pixels"),
        (_rle([10, -5, H * W - 5]), "negative run length"),
        (_rle("o" * 10), "run length longer than 7 characters"),
        (_rle("zz"), "invalid character 'z'"),
        (_rle("ab~c"), "invalid character '~'"),
        (_rle("0" * 3 + "h"), "ends inside a run length"),
    ],
)
def test_rles_that_do_not_cover_the_image(tmp_path, segm, match):
    data = _valid()
    _ann(data)["segmentation"] = segm
    with pytest.raises(CocoFormatError, match=match):
        _load(tmp_path, data)


def test_a_valid_compressed_rle_loads_exactly(tmp_path):
    mask = np.zeros((H, W), np.uint8, order="F")
    mask[12:25, 22:37] = 1
    rle = mask_utils.encode(mask)
    counts = rle["counts"].decode()
    assert sum(rle_string_counts(counts, "x")) == H * W
    data = _valid()
    _ann(data)["segmentation"] = _rle(counts)
    (prior,) = _load(tmp_path, data).priors
    assert prior.mask.sum() == 13 * 15


def test_a_polygon_a_billion_pixels_out_does_not_crash_pycocotools(tmp_path):
    data = _valid()
    _ann(data)["segmentation"] = [[20.0, 10.0, 1e9, 10.0, 1e9, 1e9, 20.0, 1e9]]
    _ann(data)["bbox"] = [20, 10, 1e9, 1e9]
    result = _load(tmp_path, data)
    (prior,) = result.priors
    assert prior.meta["box"] == (20, 10, W, H) and prior.mask.all()  # the image part, clipped
    assert result.report.clipped == {"cup": 1}
    with pytest.raises(ValueError, match="reaches outside the image"):
        _load(tmp_path, data, out_of_image="error")


def test_a_polygon_wholly_outside_is_counted_empty(tmp_path):
    data = _valid()
    _ann(data)["segmentation"] = [[-50.0, -50.0, -10.0, -50.0, -10.0, -10.0]]
    result = _load(tmp_path, data)
    assert result.priors == [] and result.report.skipped_empty == {"cup": 1}


def _raster(polys):
    return mask_utils.decode(mask_utils.merge(mask_utils.frPyObjects(polys, H, W))).astype(bool)


def test_polygons_near_the_image_are_not_touched_and_far_ones_barely_move():
    rng = np.random.default_rng(0)
    near = rng.uniform([-40, -40], [W + 40, H + 40], (8, 2)).ravel().tolist()
    assert not far_outside(near, H, W)  # real COCO overshoots: pycocotools sees them unchanged
    worst = 0
    for _ in range(200):  # far out, but not so far that pycocotools itself fails: compare
        poly = (
            rng.uniform([-20 * W, -20 * H], [21 * W, 21 * H], (int(rng.integers(3, 7)), 2)).ravel().tolist()
        )
        want = _raster([poly])
        clipped = clip_polygon(poly, H, W)
        got = _raster([clipped]) if clipped else np.zeros((H, W), bool)
        worst = max(worst, int((got != want).sum()))
    # `python bench/reliability_sweep.py coco` (docs/reliability.md): at most 5 pixels for these polygons
    assert worst <= 2 * 5, worst  # rounding along an edge, never a different shape


@pytest.mark.parametrize("name", ["../outside.png", "/etc/hostname", "sub/../../outside.png", "link.png"])
def test_a_file_name_that_leaves_the_image_folder(tmp_path, name):
    (tmp_path / "outside.png").write_bytes(b"x")
    (tmp_path / "images").mkdir()
    os.symlink(tmp_path / "outside.png", tmp_path / "images" / "link.png")
    data = _valid()
    data["images"][0]["file_name"] = name
    with pytest.raises(CocoFormatError, match="file_name (leaves the image folder|must be relative)"):
        _load(tmp_path, data)


def test_a_file_name_that_is_a_folder(tmp_path):
    (tmp_path / "images" / "a_dir").mkdir(parents=True)
    data = _valid()
    data["images"][0]["file_name"] = "a_dir"
    with pytest.raises(FileNotFoundError, match=r"'a_dir' \(id 1\) not found .* \(or not a file\)"):
        _load(tmp_path, data)
