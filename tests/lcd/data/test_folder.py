import json
import os
import shutil

import cv2
import numpy as np
import pytest

from lcd.data.folder import MANIFEST, read_dataset, read_folder, write_dataset
from lcd.data.png import DatasetError
from lcd.sim.simulator import Workspace


@pytest.fixture(scope="module")
def sim_dataset():
    with Workspace("corridor", seed=1, preset="tiny") as ws:
        return ws.dataset(test_group=2, extra_rounds=1)


@pytest.fixture()
def folder(sim_dataset, tmp_path):
    root = tmp_path / "ds"
    write_dataset(root, sim_dataset, meta={"note": "test"})
    return root


def _manifest(root):
    return json.loads((root / MANIFEST).read_text())


def _save(root, manifest):
    (root / MANIFEST).write_text(json.dumps(manifest))


def test_round_trip_is_lossless(sim_dataset, folder):
    back = read_dataset(folder)
    assert back.name == sim_dataset.name and back.workspace == sim_dataset.workspace
    for name, rnd in sim_dataset.rounds().items():
        got = back.rounds()[name]
        assert got.groups == rnd.groups and got.objects == rnd.objects and got.meta == rnd.meta
        for a, b in zip(rnd.frames, got.frames, strict=True):
            assert a.index == b.index and a.reference_index == b.reference_index
            assert a.intrinsics == b.intrinsics
            for key in ("rgb", "pose", "change_mask", "instance_ids", "depth"):
                x, y = getattr(a, key), getattr(b, key)
                assert x.dtype == y.dtype and np.array_equal(x, y), key


def test_unlabelled_recordings_load_with_none(folder):
    m = _manifest(folder)
    for rnd in m["rounds"].values():
        for f in rnd["frames"]:
            f["mask"] = f["instances"] = f["depth"] = None
    _save(folder, m)
    ds = read_dataset(folder)
    f = ds.test.frames[0]
    assert f.change_mask is None and f.depth is None and not ds.test.labelled


def test_refuses_to_overwrite(sim_dataset, folder):
    with pytest.raises(FileExistsError):
        write_dataset(folder, sim_dataset)


def _first_frame(m, round_name="group2"):
    return m["rounds"][round_name]["frames"][0]


def test_missing_image(folder):
    rel = _first_frame(_manifest(folder))["rgb"]
    os.remove(folder / rel)
    with pytest.raises(DatasetError, match=f"{rel}: file is missing"):
        read_dataset(folder)


def test_missing_mask(folder):
    rel = _first_frame(_manifest(folder))["mask"]
    os.remove(folder / rel)
    with pytest.raises(DatasetError, match="mask/000000.png: file is missing"):
        read_dataset(folder)


def test_image_and_mask_of_different_sizes(folder):
    rel = _first_frame(_manifest(folder))["mask"]
    cv2.imwrite(str(folder / rel), np.zeros((10, 10), np.uint8))
    with pytest.raises(DatasetError, match="mask is 10x10 but its image is 64x48"):
        read_dataset(folder)


def test_image_size_must_match_intrinsics(folder):
    rel = _first_frame(_manifest(folder))["rgb"]
    cv2.imwrite(str(folder / rel), np.zeros((20, 30, 3), np.uint8))
    with pytest.raises(DatasetError, match="image is 30x20 but the intrinsics say 64x48"):
        read_dataset(folder)


def test_mask_that_is_not_binary(folder):
    rel = _first_frame(_manifest(folder))["mask"]
    m = np.zeros((48, 64), np.uint8)
    m[3, 3] = 128
    cv2.imwrite(str(folder / rel), m)
    with pytest.raises(DatasetError, match="mask is not binary"):
        read_dataset(folder)


def test_zero_one_masks_are_accepted(folder):
    rel = _first_frame(_manifest(folder))["mask"]
    m = np.zeros((48, 64), np.uint8)
    m[3:6, 3:6] = 1
    cv2.imwrite(str(folder / rel), m)
    ds = read_dataset(folder)
    assert ds.test.frames[0].change_mask.sum() == 9


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty"])
def test_unreadable_png(folder, damage):
    rel = _first_frame(_manifest(folder))["rgb"]
    path = folder / rel
    data = path.read_bytes()
    if damage == "garbage":
        path.write_bytes(b"this is not a png at all, sorry" * 4)
        match = "not a PNG file"
    elif damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
        match = "unreadable PNG"
    else:
        path.write_bytes(b"")
        match = "not a PNG file"
    with pytest.raises(DatasetError, match=match):
        read_dataset(folder)


def test_invalid_json_manifest(folder):
    (folder / MANIFEST).write_text('{"format": "lcd-dataset", "version": 1,, }')
    with pytest.raises(DatasetError, match=r"invalid JSON at line 1 column"):
        read_folder(folder)


def test_manifest_missing(tmp_path):
    with pytest.raises(DatasetError, match="no manifest.json"):
        read_folder(tmp_path)


def test_manifest_from_a_newer_version(folder):
    m = _manifest(folder)
    m["version"] = 99
    _save(folder, m)
    with pytest.raises(DatasetError, match="version 99 is newer"):
        read_folder(folder)


@pytest.mark.parametrize("key", ["rounds", "workspace"])
def test_manifest_missing_keys(folder, key):
    m = _manifest(folder)
    del m[key]
    _save(folder, m)
    with pytest.raises(DatasetError, match=f"missing key '{key}'"):
        read_folder(folder)


def test_manifest_wrong_types(folder):
    m = _manifest(folder)
    _first_frame(m)["pose"] = [[1, 2], [3, 4]]
    _save(folder, m)
    with pytest.raises(DatasetError, match="pose must be a finite 4x4"):
        read_dataset(folder)


def test_dataset_naming_a_missing_round(folder):
    m = _manifest(folder)
    next(iter(m["datasets"].values()))["test"] = "nope"
    _save(folder, m)
    with pytest.raises(DatasetError, match="names round 'nope'"):
        read_folder(folder)


@pytest.mark.parametrize("path", ["../outside.png", "/etc/passwd", "group2/rgb/../../../x.png"])
def test_paths_that_leave_the_root(folder, path):
    m = _manifest(folder)
    _first_frame(m)["rgb"] = path
    _save(folder, m)
    with pytest.raises(DatasetError, match="absolute|outside the dataset root"):
        read_dataset(folder)


def test_symlink_that_leaves_the_root(folder, tmp_path):
    outside = tmp_path / "outside.png"
    rel = _first_frame(_manifest(folder))["rgb"]
    shutil.copy(folder / rel, outside)
    os.remove(folder / rel)
    os.symlink(outside, folder / rel)
    with pytest.raises(DatasetError, match="outside the dataset root"):
        read_dataset(folder)


def test_reference_index_out_of_range(folder):
    m = _manifest(folder)
    _first_frame(m)["reference_index"] = 10_000
    _save(folder, m)
    with pytest.raises(DatasetError, match="reference_index 10000 is not a frame of the reference round"):
        read_dataset(folder)
