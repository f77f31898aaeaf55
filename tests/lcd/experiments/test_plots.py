import cv2
import numpy as np
import pytest

from lcd.experiments.plots import Figure4Column, figure3, figure4, pick_columns

from .conftest import make_row


def _png_shape(path):
    img = cv2.imread(str(path))
    assert img is not None, f"{path} is not a readable PNG"
    return img.shape


def test_figure3_from_rows(tmp_path):
    rows = [make_row(ds, s, m, 10.0 * (i + 1) + s)
            for ds in ("CS-1", "LR-2") for s in (0, 1)
            for i, m in enumerate(("supervised", "generic", "paper-no-filter", "paper"))]  # fmt: skip
    path = figure3(rows, tmp_path / "f3.png")
    h, w, _ = _png_shape(path)
    assert 400 <= h <= 1200 and 700 <= w <= 2000
    assert path.stat().st_size > 10_000


def test_figure3_needs_rows(tmp_path):
    with pytest.raises(ValueError, match="at least one"):
        figure3([], tmp_path / "f3.png")


def _column(k, methods=("supervised", "generic", "paper")):
    rng = np.random.default_rng(k)
    img = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
    change = np.zeros((48, 64), bool)
    change[10:14, 20:26] = True
    valid = np.ones((48, 64), bool)
    valid[:, :4] = False
    preds = {m: np.roll(change, i, axis=1) for i, m in enumerate(methods)}
    return Figure4Column("LR-1", 0, k, img, img, change, valid, preds)


def test_figure4_rows_per_method_columns_per_frame(tmp_path):
    path = figure4([_column(k) for k in range(3)], tmp_path / "f4.png")
    h, w, _ = _png_shape(path)
    assert h > w  # 6 rows (reference, live, truth, 3 methods) of 3 frames
    assert 600 <= h <= 2500 and 400 <= w <= 1500


def test_figure4_needs_a_column(tmp_path):
    with pytest.raises(ValueError, match="at least one column"):
        figure4([], tmp_path / "f4.png")


def test_pick_columns_round_robin_over_datasets():
    cands = {"A": [_column(0), _column(1)], "B": [_column(2)]}
    assert [c.frame for c in pick_columns(cands, 3)] == [0, 2, 1]
    assert [c.frame for c in pick_columns(cands, 9)] == [0, 2, 1]  # no more than there are
    with pytest.raises(ValueError, match=">= 1"):
        pick_columns(cands, 0)
