"""Tests of lcd.metrics against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis.extra.numpy import arrays

from lcd.metrics import (
    Scores,
    average_precision,
    confusion,
    f_score,
    mean_image_scores,
    pooled_scores,
    scores_from_counts,
    threshold,
)


def _mask(rows: list[str]) -> np.ndarray:
    return np.array([[c == "x" for c in r] for r in rows], dtype=bool)


PRED = _mask(["xx..", "xx..", "...."])
GT = _mask([".x..", ".xx.", "...."])


def test_confusion_hand_computed() -> None:
    # tp at (0,1), (1,1); fp at (0,0), (1,0); fn at (1,2)
    assert confusion(PRED, GT) == (2, 2, 1)


def test_confusion_excludes_invalid_pixels() -> None:
    valid = _mask(["xxxx", ".xxx", "xxxx"])  # hides the fp at (1,0)
    assert confusion(PRED, GT, valid) == (2, 1, 1)
    valid = _mask(["xxxx", "xx.x", "xxxx"])  # hides the fn at (1,2)
    assert confusion(PRED, GT, valid) == (2, 2, 0)


def test_scores_hand_computed() -> None:
    s = scores_from_counts(2, 2, 1)
    assert s.precision == pytest.approx(0.5)
    assert s.recall == pytest.approx(2 / 3)
    assert s.f_score == pytest.approx(2 * 0.5 * (2 / 3) / (0.5 + 2 / 3))
    assert f_score(PRED, GT) == pytest.approx(4 / 7)
    assert s.points() == pytest.approx((50.0, 200 / 3, 400 / 7))


@pytest.mark.parametrize(
    ("counts", "expected"),
    [
        ((0, 0, 0), (1.0, 1.0, 1.0)),  # no change, no prediction
        ((0, 5, 0), (0.0, 1.0, 0.0)),  # false alarm only
        ((0, 0, 5), (1.0, 0.0, 0.0)),  # missed change only
        ((0, 3, 4), (0.0, 0.0, 0.0)),
        ((4, 0, 0), (1.0, 1.0, 1.0)),
    ],
)
def test_zero_denominator_conventions(counts: tuple[int, int, int], expected: tuple) -> None:
    s = scores_from_counts(*counts)
    assert (s.precision, s.recall, s.f_score) == pytest.approx(expected)
    assert not any(math.isnan(v) for v in (s.precision, s.recall, s.f_score))


def test_empty_gt_empty_pred_all_invalid() -> None:
    empty = np.zeros((3, 4), dtype=bool)
    assert f_score(empty, empty) == 1.0
    assert f_score(PRED, empty) == 0.0
    assert f_score(empty, GT) == 0.0
    assert confusion(PRED, GT, empty) == (0, 0, 0)
    assert f_score(PRED, GT, empty) == 1.0


def test_negative_counts_rejected() -> None:
    with pytest.raises(ValueError, match="fp"):
        scores_from_counts(1, -1, 0)


def test_pooled_vs_mean_image() -> None:
    empty = np.zeros((3, 4), dtype=bool)
    preds = np.stack([PRED, empty])
    gts = np.stack([GT, empty])
    pooled = pooled_scores(preds, gts)
    assert pooled == scores_from_counts(2, 2, 1)
    mean = mean_image_scores(preds, gts)
    assert mean.precision == pytest.approx((0.5 + 1.0) / 2)
    assert mean.recall == pytest.approx((2 / 3 + 1.0) / 2)
    assert mean.f_score == pytest.approx((4 / 7 + 1.0) / 2)


def test_pooled_accepts_lists_of_different_sizes() -> None:
    big = np.ones((5, 6), dtype=bool)
    s = pooled_scores([PRED, big], [GT, big], [np.ones_like(PRED), big])
    assert s == scores_from_counts(2 + 30, 2, 1)


def test_confusion_any_leading_dims() -> None:
    preds = np.stack([PRED, PRED])[None]  # (1, 2, 3, 4)
    gts = np.stack([GT, GT])[None]
    assert confusion(preds, gts) == (4, 4, 2)


@pytest.mark.parametrize(
    ("pred", "gt", "valid", "match"),
    [
        (PRED, GT[:2], None, "same shape"),
        (PRED, GT[None], None, "same shape"),  # no broadcasting
        (PRED.astype(np.uint8), GT, None, "pred must be a bool"),
        (PRED, GT.astype(float), None, "gt must be a bool"),
        (PRED, GT, np.ones((3, 1), dtype=bool), "valid must have the shape"),
        (PRED, GT, np.ones((3, 4), dtype=np.uint8), "valid must be a bool"),
    ],
)
def test_confusion_errors(pred, gt, valid, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        confusion(pred, gt, valid)


def test_stack_errors() -> None:
    with pytest.raises(ValueError, match="as many images"):
        pooled_scores([PRED, PRED], [GT])
    with pytest.raises(ValueError, match="empty"):
        mean_image_scores([], [])
    with pytest.raises(ValueError, match="valids"):
        pooled_scores([PRED], [GT], [])


def test_threshold() -> None:
    prob = np.array([0.0, 0.5, 0.51, 1.0])
    assert threshold(prob).tolist() == [False, False, True, True]
    assert threshold(prob, 0.0).tolist() == [False, True, True, True]
    with pytest.raises(ValueError, match="float"):
        threshold(np.array([0, 1]))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        threshold(prob, 1.5)


def test_scores_frozen() -> None:
    s = Scores(1.0, 1.0, 1.0)
    with pytest.raises(AttributeError):
        s.precision = 0.0  # type: ignore[misc]


@settings(max_examples=60, deadline=None)
@given(
    arrays(np.bool_, (2, 3, 5)),
    arrays(np.bool_, (2, 3, 5)),
    arrays(np.bool_, (2, 3, 5)),
)
def test_scores_are_fractions_and_pooling_matches_counts(pred, gt, valid) -> None:
    for s in (pooled_scores(pred, gt, valid), mean_image_scores(pred, gt, valid)):
        for v in (s.precision, s.recall, s.f_score):
            assert 0.0 <= v <= 1.0
    assert pooled_scores(pred, gt, valid) == scores_from_counts(*confusion(pred, gt, valid))
    assert f_score(pred, gt) == f_score(gt, pred)  # F is symmetric in pred and gt


def _ap_by_definition(prob: np.ndarray, gt: np.ndarray) -> float:
    """AP = sum_n (R_n - R_{n-1}) P_n over every distinct threshold, highest first (slow, for checks)."""
    ap, last_recall = 0.0, 0.0
    for t in sorted(set(prob.ravel().tolist()), reverse=True):
        pred = prob >= t
        tp = int((pred & gt).sum())
        recall = tp / gt.sum()
        ap += (recall - last_recall) * tp / pred.sum()
        last_recall = recall
    return ap


def test_average_precision_hand_computed() -> None:
    prob = np.array([0.9, 0.8, 0.7, 0.6], np.float32)
    gt = np.array([True, False, True, False])
    assert average_precision(prob, gt) == pytest.approx(0.5 * 1.0 + 0.5 * (2 / 3))


def test_average_precision_equals_its_definition_with_ties_and_invalid_pixels() -> None:
    rng = np.random.default_rng(3)
    prob = np.round(rng.random((2, 9, 7)), 1).astype(np.float32)  # many ties
    gt, valid = rng.random((2, 9, 7)) < 0.3, rng.random((2, 9, 7)) < 0.8
    assert average_precision(prob, gt, valid) == pytest.approx(_ap_by_definition(prob[valid], gt[valid]))


def test_average_precision_ignores_calibration_and_handles_no_change() -> None:
    gt = np.array([[True, False, False]])
    assert average_precision(np.array([[0.3, 0.2, 0.1]], np.float32), gt) == 1.0  # ranked first, below 0.5
    assert average_precision(np.array([[0.3, 0.2, 0.1]], np.float32), np.zeros((1, 3), bool)) == 1.0
    with pytest.raises(ValueError, match="float"):
        average_precision(np.ones((1, 3), np.int64), gt)
    with pytest.raises(ValueError, match="shape"):
        average_precision(np.ones((1, 2), np.float32), gt)
