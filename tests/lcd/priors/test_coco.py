"""COCO loader: the real tiny subset, and malformed files written to tmp_path."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from lcd.priors.categories import GENERIC_CATEGORIES
from lcd.priors.coco import (
    CocoFormatError,
    MissingCategoryWarning,
    load_coco_folder,
    load_coco_priors,
)

PROJECT_ROOT = Path(__file__).resolve().parents[3]
TINY_COCO = PROJECT_ROOT / ".." / "shared" / "data" / "tiny_coco"
needs_tiny_coco = pytest.mark.skipif(
    not (TINY_COCO / "annotations" / "instances_train2017.json").is_file(),
    reason=f"real COCO subset not found at {TINY_COCO} (present on dev machines and in CI)",
)

# Annotations (crowd included) of the nine categories in tiny_coco, train2017 + val2017,
# as in its SOURCE.md table.
EXPECTED_ALL = {
    "apple": 3, "bottle": 46, "fork": 6, "spoon": 39, "toothbrush": 2,
    "banana": 1, "cup": 20, "handbag": 8, "sports ball": 0,
}  # fmt: skip


def _load_folder(**kwargs):
    with pytest.warns(MissingCategoryWarning, match="sports ball"):
        return load_coco_folder(TINY_COCO, **kwargs)


@needs_tiny_coco
def test_real_subset_counts_and_missing_category():
    result = _load_folder(min_area=1)
    report = result.report
    assert report.requested == GENERIC_CATEGORIES
    # spoon: 38 annotations in train2017 of which one is a crowd RLE, plus 1 in val2017.
    assert report.skipped_crowd["spoon"] == 1
    candidates = {c: report.candidates[c] + report.skipped_crowd[c] for c in GENERIC_CATEGORIES}
    assert candidates == EXPECTED_ALL
    assert report.missing == ("sports ball",)
    assert "no instance found for: sports ball" in report.summary()
    assert len(result.priors) == report.total
    assert all(p.source == "coco" for p in result.priors)


@needs_tiny_coco
def test_real_subset_masks_match_crops_and_min_area():
    result = _load_folder(min_area=200)
    assert sum(result.report.skipped_small.values()) > 0
    for prior in result.priors:
        assert prior.area >= 200
        assert prior.mask.shape == prior.rgb.shape[:2]
        x0, y0, x1, y1 = prior.meta["box"]
        assert prior.rgb.shape[:2] == (y1 - y0, x1 - x0)
    # The crop is the image region of the box, byte for byte.
    prior = result.priors[0]
    split = prior.meta["annotation_file"].removeprefix("instances_").removesuffix(".json")
    bgr = cv2.imread(str(TINY_COCO / split / prior.meta["file_name"]))
    x0, y0, x1, y1 = prior.meta["box"]
    np.testing.assert_array_equal(prior.rgb, bgr[y0:y1, x0:x1, ::-1])


@needs_tiny_coco
def test_real_subset_order_and_cap_deterministic():
    a = _load_folder(max_per_category=3)
    b = _load_folder(max_per_category=3)
    ids = [[p.meta["annotation_id"] for p in r.priors] for r in (a, b)]
    assert ids[0] == ids[1]
    assert max(a.report.found.values()) == 3
    assert a.report.skipped_cap["bottle"] > 0
    cats = [p.category for p in a.priors]
    assert cats == sorted(cats, key=GENERIC_CATEGORIES.index)


@needs_tiny_coco
def test_single_split_reports_its_missing_categories():
    split = TINY_COCO / "annotations" / "instances_val2017.json"
    with pytest.warns(MissingCategoryWarning) as record:
        result = load_coco_priors(split, TINY_COCO / "val2017", ["banana", "apple"])
    assert result.report.missing == ("apple",)
    assert "apple" in str(record[0].message)
    assert [p.category for p in result.priors] == ["banana"]


# --- malformed files written to tmp_path -------------------------------------------------


def _write_dataset(tmp_path: Path, data: dict, image: bool = True) -> tuple[Path, Path]:
    images = tmp_path / "images"
    images.mkdir(exist_ok=True)
    if image:
        rgb = np.zeros((40, 60, 3), np.uint8)
        rgb[10:30, 20:40] = (200, 50, 30)
        cv2.imwrite(str(images / "a.png"), rgb)
    path = tmp_path / "instances.json"
    path.write_text(json.dumps(data))
    return path, images


def _valid() -> dict:
    square = [20.0, 10.0, 40.0, 10.0, 40.0, 30.0, 20.0, 30.0]
    return {
        "images": [{"id": 1, "file_name": "a.png", "height": 40, "width": 60}],
        "categories": [{"id": 47, "name": "cup"}, {"id": 44, "name": "bottle"}],
        "annotations": [
            {"id": 5, "image_id": 1, "category_id": 47, "bbox": [20, 10, 20, 20],
             "segmentation": [square], "iscrowd": 0, "area": 400.0},
        ],
    }  # fmt: skip


def test_synthetic_file_loads_and_mask_matches_polygon(tmp_path):
    path, images = _write_dataset(tmp_path, _valid())
    with pytest.warns(MissingCategoryWarning, match="bottle"):
        result = load_coco_priors(path, images, ["cup", "bottle"], min_area=10)
    (prior,) = result.priors
    assert prior.rgb.shape == (20, 20, 3) and prior.mask.all()
    assert (prior.rgb == (30, 50, 200)).all()  # written as BGR (200, 50, 30), read back as RGB
    assert result.report.missing == ("bottle",)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d.pop("annotations"), "missing top-level key 'annotations'"),
        (lambda d: d.__setitem__("images", {}), "'images' must be a list"),
        (lambda d: d["images"][0].pop("height"), r"images\[0\]: missing key 'height'"),
        (lambda d: d["categories"][0].__setitem__("name", 3), "key 'name' must be"),
        (lambda d: d["annotations"][0].__setitem__("bbox", "x"), "key 'bbox' must be a list"),
        (lambda d: d["annotations"][0].pop("segmentation"), "missing key 'segmentation'"),
        (lambda d: d["annotations"][0].__setitem__("segmentation", [[1, 2]]), "at least 3"),
        (lambda d: d["annotations"][0].__setitem__("image_id", 9), "image_id 9 is not in"),
        (lambda d: d["annotations"][0].__setitem__("iscrowd", True), "'iscrowd' must be 0 or 1"),
    ],
)
def test_malformed_file_names_the_problem(tmp_path, edit, match):
    data = _valid()
    edit(data)
    path, images = _write_dataset(tmp_path, data)
    with pytest.raises(CocoFormatError, match=match):
        load_coco_priors(path, images, ["cup"])


def test_not_json_and_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="annotation file not found"):
        load_coco_priors(tmp_path / "nope.json", tmp_path)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(CocoFormatError, match="not valid JSON"):
        load_coco_priors(bad, tmp_path)


def test_unknown_category_lists_valid_ones(tmp_path):
    path, images = _write_dataset(tmp_path, _valid())
    with pytest.raises(ValueError, match=r"unknown categories \['sports ball'\].*'bottle', 'cup'"):
        load_coco_priors(path, images, ["cup", "sports ball"])


def test_missing_and_unreadable_image_are_named(tmp_path):
    path, images = _write_dataset(tmp_path, _valid(), image=False)
    with pytest.raises(FileNotFoundError, match="'a.png'"):
        load_coco_priors(path, images, ["cup"])
    (images / "a.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="could not be read"):
        load_coco_priors(path, images, ["cup"])


def test_out_of_image_polygon_clipped_or_error(tmp_path):
    data = _valid()
    ann = data["annotations"][0]
    ann["segmentation"] = [[50.0, 30.0, 70.0, 30.0, 70.0, 50.0, 50.0, 50.0]]
    ann["bbox"] = [50, 30, 20, 20]
    path, images = _write_dataset(tmp_path, data)
    with pytest.raises(ValueError, match="reaches outside the image"):
        load_coco_priors(path, images, ["cup"], min_area=1, out_of_image="error")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = load_coco_priors(path, images, ["cup"], min_area=1)
    (prior,) = result.priors
    assert prior.rgb.shape == (10, 10, 3) and prior.meta["box"] == (50, 30, 60, 40)
    assert result.report.clipped["cup"] == 1


def test_crowd_is_counted_not_loaded(tmp_path):
    data = _valid()
    data["annotations"][0]["iscrowd"] = 1
    path, images = _write_dataset(tmp_path, data)
    with pytest.warns(MissingCategoryWarning):
        result = load_coco_priors(path, images, ["cup"])
    assert result.priors == [] and result.report.skipped_crowd == {"cup": 1}


@pytest.mark.parametrize("kwargs", [{"min_area": 0}, {"max_per_category": 0}, {"out_of_image": "drop"}])
def test_bad_arguments(tmp_path, kwargs):
    path, images = _write_dataset(tmp_path, _valid())
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        load_coco_priors(path, images, ["cup"], **kwargs)


def test_missing_pycocotools_names_the_extra(tmp_path, monkeypatch):
    path, images = _write_dataset(tmp_path, _valid())
    monkeypatch.setitem(sys.modules, "pycocotools.coco", None)  # makes the import fail
    with pytest.raises(ImportError, match=r"pip install 'lcd\[coco\]'"):
        load_coco_priors(path, images, ["cup"])
