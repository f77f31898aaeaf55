"""Tests of lcd.candidates extraction: components, order, truncation, priors, errors."""

from __future__ import annotations

import numpy as np
import pytest

from lcd.candidates import (
    FEATURE_NAMES,
    NEUTRAL_FILTER_SCORE,
    Candidate,
    extract_candidates,
    feature_matrix,
    to_prior,
)
from lcd.priors.types import ObjectPrior

from .helpers import mask, pair, prob_from

TWO_BLOBS = mask(
    [
        "..........",
        ".xxx......",
        ".xxx...xx.",
        ".......xx.",
        ".......xx.",
        "..........",
    ]
)


def _extract(m: np.ndarray, **kwargs):
    live, ref = pair(*m.shape)
    return extract_candidates(prob_from(m), live, ref, **kwargs)


def test_two_blobs_give_two_candidates_with_areas_and_bboxes() -> None:
    cs = _extract(TWO_BLOBS)
    assert len(cs) == 2 and cs.n_components == 2 and cs.n_small == 0 and cs.n_dropped == 0
    by_bbox = {c.bbox: c for c in cs}
    assert set(by_bbox) == {(1, 1, 3, 2), (7, 2, 2, 3)}
    assert by_bbox[(1, 1, 3, 2)].area == 6 and by_bbox[(7, 2, 2, 3)].area == 6
    assert by_bbox[(1, 1, 3, 2)].mask.all()
    for c in cs:
        np.testing.assert_array_equal(c.full_mask() & TWO_BLOBS, c.full_mask())
    union = cs[0].full_mask() | cs[1].full_mask()
    np.testing.assert_array_equal(union, TWO_BLOBS)


def test_diagonal_neighbours_are_one_component() -> None:
    cs = _extract(mask(["x...", ".x..", "..x.", "...."]))
    assert len(cs) == 1 and cs[0].area == 3 and cs[0].bbox == (0, 0, 3, 3)
    assert cs[0].feature("fill_ratio") == pytest.approx(3 / 9)


def test_one_pixel_blob_and_min_area() -> None:
    m = mask(["....", ".x..", "....", "...."])
    kept = _extract(m, min_area=1)
    assert len(kept) == 1 and kept[0].area == 1 and kept[0].bbox == (1, 1, 1, 1)
    dropped = _extract(m, min_area=2)
    assert len(dropped) == 0 and dropped.n_small == 1 and dropped.n_components == 0


def test_threshold_is_strict() -> None:
    live, ref = pair(4, 4)
    prob = np.full((4, 4), 0.5, np.float32)
    assert len(extract_candidates(prob, live, ref, threshold=0.5)) == 0
    assert len(extract_candidates(prob, live, ref, threshold=0.49)) == 1


def test_invalid_pixels_never_form_candidates() -> None:
    live, ref = pair(20, 30)
    prob = np.full((20, 30), 0.95, np.float32)
    valid = np.ones((20, 30), bool)
    valid[:, 14:16] = False  # splits the all-change map into two
    valid[:3] = False
    cs = extract_candidates(prob, live, ref, valid)
    assert len(cs) == 2
    for c in cs:
        assert not (c.full_mask() & ~valid).any()
    assert sum(c.area for c in cs) == int(valid.sum())
    assert extract_candidates(prob, live, ref, np.zeros((20, 30), bool)).n_components == 0


def test_order_by_max_probability_then_area_then_position() -> None:
    live, ref = pair(12, 12)
    prob = np.full((12, 12), 0.1, np.float32)
    prob[1, 1] = 0.6  # A: weakest
    prob[1, 8] = 0.9  # B: as strong as C and D, but one pixel
    prob[8, 8:10] = 0.9  # C: two pixels
    prob[8, 1:3] = 0.9  # D: like C, further left
    prob[5, 5] = 0.99  # E: strongest
    cs = extract_candidates(prob, live, ref)
    assert [c.bbox[:2] for c in cs] == [(5, 5), (1, 8), (8, 8), (8, 1), (1, 1)]  # E D C B A
    assert [c.index for c in cs] == [0, 1, 2, 3, 4]
    again = extract_candidates(prob.copy(), live.copy(), ref.copy())
    assert [c.bbox for c in again] == [c.bbox for c in cs]
    np.testing.assert_array_equal(feature_matrix(again), feature_matrix(cs))


def test_max_candidates_keeps_the_top_and_reports_drops() -> None:
    live, ref = pair(12, 12)
    prob = np.full((12, 12), 0.1, np.float32)
    for i, (y, x) in enumerate([(1, 1), (1, 6), (6, 1), (6, 6), (10, 10)]):
        prob[y, x] = 0.55 + 0.08 * i
    full = extract_candidates(prob, live, ref)
    top = extract_candidates(prob, live, ref, max_candidates=2)
    assert len(full) == 5 and full.n_dropped == 0
    assert len(top) == 2 and top.n_dropped == 3 and top.n_components == 5
    assert [c.bbox for c in top] == [c.bbox for c in full[:2]]
    np.testing.assert_array_equal(feature_matrix(top), feature_matrix(full)[:2])
    none = extract_candidates(prob, live, ref, max_candidates=0)
    assert len(none) == 0 and none.n_dropped == 5


def test_empty_map_gives_empty_set() -> None:
    live, ref = pair(8, 8)
    cs = extract_candidates(np.zeros((8, 8), np.float32), live, ref)
    assert len(cs) == 0 and list(cs) == [] and cs.n_components == 0
    assert feature_matrix(cs).shape == (0, len(FEATURE_NAMES))
    assert feature_matrix(cs).dtype == np.float32


def test_feature_matrix_rows_are_candidate_features() -> None:
    cs = _extract(TWO_BLOBS)
    fm = feature_matrix(cs)
    assert fm.shape == (2, len(FEATURE_NAMES)) and fm.dtype == np.float32
    for row, c in zip(fm, cs):
        np.testing.assert_array_equal(row, c.features)


def test_candidate_arrays_are_read_only() -> None:
    c = _extract(TWO_BLOBS)[0]
    with pytest.raises(ValueError):
        c.features[0] = 1.0
    with pytest.raises(ValueError):
        c.mask[0, 0] = False


def test_to_prior_crop_equals_live_pixels() -> None:
    live, ref = pair(6, 10, seed=3)
    cs = extract_candidates(prob_from(TWO_BLOBS), live, ref, frame_id=7, round_name="retrain-2")
    for c in cs:
        p = to_prior(c, live)
        x0, y0, w, h = c.bbox
        assert p.source == "detected" and p.filter_score is None
        np.testing.assert_array_equal(p.rgb, live[y0 : y0 + h, x0 : x0 + w])
        np.testing.assert_array_equal(p.mask, c.mask)
        np.testing.assert_array_equal(p.rgb[p.mask], live[c.full_mask()])
        assert p.meta["frame_id"] == 7 and p.meta["round"] == "retrain-2" and p.meta["index"] == c.index
        assert p.meta["confidence"] == pytest.approx(0.9) and p.meta["bbox"] == list(c.bbox)
    with pytest.raises(ValueError, match="live"):
        to_prior(cs[0], live[:, :5])


def test_filter_scorer_sees_priors_of_kept_candidates() -> None:
    seen: list[list[ObjectPrior]] = []

    def scorer(priors: list[ObjectPrior]) -> np.ndarray:
        seen.append(priors)
        return np.linspace(0.2, 0.8, len(priors))

    live, ref = pair(*TWO_BLOBS.shape)
    cs = extract_candidates(prob_from(TWO_BLOBS), live, ref, filter_scorer=scorer, max_candidates=1)
    assert len(seen) == 1 and len(seen[0]) == 1
    np.testing.assert_array_equal(seen[0][0].mask, cs[0].mask)
    assert cs[0].feature("filter_score") == pytest.approx(0.2) and cs[0].feature("has_filter_score") == 1.0
    assert to_prior(cs[0], live).filter_score == pytest.approx(0.2)
    plain = _extract(TWO_BLOBS)
    assert plain[0].feature("filter_score") == NEUTRAL_FILTER_SCORE
    assert plain[0].feature("has_filter_score") == 0.0


def test_filter_scorer_wrong_output_is_an_error() -> None:
    live, ref = pair(*TWO_BLOBS.shape)
    with pytest.raises(ValueError, match="filter_scorer"):
        extract_candidates(prob_from(TWO_BLOBS), live, ref, filter_scorer=lambda p: np.zeros(3))
    with pytest.raises(ValueError, match="filter_scorer"):
        extract_candidates(prob_from(TWO_BLOBS), live, ref, filter_scorer=lambda p: np.full(len(p), np.nan))


def _good() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    live, ref = pair(6, 8)
    return np.zeros((6, 8), np.float32), live, ref


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda a: {"prob": a["prob"][None]}, "prob must be a non-empty"),
        (lambda a: {"prob": a["prob"].astype(np.uint8)}, "float"),
        (lambda a: {"prob": np.where(np.eye(6, 8, dtype=bool), np.nan, 0.1).astype(np.float32)}, "NaN"),
        (lambda a: {"prob": a["prob"] + 1.5}, r"\[0, 1\]"),
        (lambda a: {"live": a["live"][:, :4]}, "live must be"),
        (lambda a: {"ref": a["ref"].astype(np.float32)}, "ref must be a uint8"),
        (lambda a: {"ref": a["ref"][..., 0]}, "ref must be"),
        (lambda a: {"valid": np.ones((6, 8), np.uint8)}, "valid"),
        (lambda a: {"valid": np.ones((6, 7), bool)}, "valid"),
        (lambda a: {"residual": np.zeros((5, 8), np.float32)}, "residual"),
        (lambda a: {"residual": -1.0}, "residual"),
        (lambda a: {"residual": float("nan")}, "residual"),
        (lambda a: {"residual": "big"}, "residual"),
        (lambda a: {"threshold": 1.0}, "threshold"),
        (lambda a: {"min_area": 0}, "min_area"),
        (lambda a: {"max_candidates": -1}, "max_candidates"),
        (lambda a: {"ring_px": 0}, "ring_px"),
    ],
)
def test_bad_input_is_a_clear_error(change, match: str) -> None:
    prob, live, ref = _good()
    args = {"prob": prob, "live": live, "ref": ref}
    args.update(change(args))
    pos = [args.pop("prob"), args.pop("live"), args.pop("ref")]
    with pytest.raises(ValueError, match=match):
        extract_candidates(*pos, **args)


def test_candidate_checks_its_fields() -> None:
    good = np.zeros(len(FEATURE_NAMES), np.float32)
    Candidate(0, "r", 0, 1, (1, 1, 2, 2), np.ones((2, 2), bool), good, (4, 4))
    with pytest.raises(ValueError, match="bbox"):
        Candidate(0, "r", 0, 1, (3, 1, 2, 2), np.ones((2, 2), bool), good, (4, 4))
    with pytest.raises(ValueError, match="mask"):
        Candidate(0, "r", 0, 1, (1, 1, 2, 2), np.ones((2, 3), bool), good, (4, 4))
    with pytest.raises(ValueError, match="features"):
        Candidate(0, "r", 0, 1, (1, 1, 2, 2), np.ones((2, 2), bool), good[:-1], (4, 4))
    with pytest.raises(ValueError, match="finite"):
        Candidate(0, "r", 0, 1, (1, 1, 2, 2), np.ones((2, 2), bool), good + np.inf, (4, 4))
