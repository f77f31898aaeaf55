"""Tests of lcd.candidates.candidate_truth on hand-made masks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lcd.candidates import Candidate, CandidateTruth, candidate_truth, extract_candidates

from .helpers import mask, pair, prob_from

PRED = mask(
    [
        "xx........",
        "xx........",
        "..........",
        "......xxx.",
        "......xxx.",
        "x.........",
    ]
)
GT = mask(
    [
        ".xx.......",
        ".xx.......",
        ".xx.......",
        "......xx..",
        "........xx",
        "..........",
    ]
)


def _candidates(pred: np.ndarray = PRED):
    live, ref = pair(*pred.shape)
    return extract_candidates(prob_from(pred), live, ref, frame_id=3)


def _by_corner(truths: list[CandidateTruth], cands) -> dict[tuple[int, int], CandidateTruth]:
    return {c.bbox[:2]: t for c, t in zip(cands, truths)}


def test_precision_iou_and_coverage_exact() -> None:
    cands = _candidates()
    truths = _by_corner(candidate_truth(cands, GT), cands)
    left = truths[(0, 0)]  # 4 pixels, 2 on the 6-pixel gt block
    assert (
        left.precision == 0.5
        and left.iou == pytest.approx(2 / 8)
        and left.gt_coverage == pytest.approx(2 / 6)
    )
    assert left.is_real and left.gt_label > 0 and left.frame_id == 3
    right = truths[(6, 3)]  # 6 pixels; gt (6..7, 3) and (8..9, 4) are 8-connected: one 4-pixel component
    assert right.precision == pytest.approx(3 / 6) and right.iou == pytest.approx(3 / 7)
    assert right.gt_coverage == pytest.approx(3 / 4)
    stray = truths[(0, 5)]
    assert stray.precision == 0.0 and stray.iou == 0.0 and stray.gt_label == 0 and not stray.is_real
    assert [t.index for t in candidate_truth(cands, GT)] == [c.index for c in cands]


def test_best_overlap_is_the_highest_iou_component() -> None:
    gt = mask(["x.....x", "x.....x", "x.....x", "x.....x"])
    pred = mask(["xxxx...", "xxxx...", "xxxxxxx", "......."])
    cands = _candidates(pred)
    t = candidate_truth(cands, gt)[0]
    assert cands[0].area == 15
    assert t.precision == pytest.approx(4 / 15)  # 3 on the left column, 1 on the right
    assert t.iou == pytest.approx(3 / 16) and t.gt_coverage == pytest.approx(3 / 4)
    assert not t.is_real
    assert candidate_truth(cands, gt, real_precision=0.25)[0].is_real


def test_valid_cuts_the_ground_truth() -> None:
    cands = _candidates()
    valid = np.ones(GT.shape, bool)
    valid[2] = False  # the left gt block loses its third row: 4 pixels left
    left = _by_corner(candidate_truth(cands, GT, valid), cands)[(0, 0)]
    assert left.iou == pytest.approx(2 / 6) and left.gt_coverage == pytest.approx(2 / 4)


def test_truth_is_not_part_of_a_candidate() -> None:
    fields = {f.name for f in dataclasses.fields(Candidate)}
    assert not fields & {"precision", "iou", "is_real", "gt_label", "gt_coverage"}


def test_truth_errors() -> None:
    cands = _candidates()
    with pytest.raises(ValueError, match="gt_mask"):
        candidate_truth(cands, GT.astype(np.uint8))
    with pytest.raises(ValueError, match="gt_mask"):
        candidate_truth(cands, GT[:, :5])
    with pytest.raises(ValueError, match="valid"):
        candidate_truth(cands, GT, np.ones((2, 2), bool))
    with pytest.raises(ValueError, match="real_precision"):
        candidate_truth(cands, GT, real_precision=0.0)
    assert candidate_truth([], GT) == []
