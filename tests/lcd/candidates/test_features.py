"""Tests of the candidate features: exact values on hand-made frames, ranges, object vs shadow."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lcd.candidates import FEATURE_NAMES, FEATURES, extract_candidates, feature_index, feature_matrix
from lcd.candidates.features import gradients, patch_gradients

from .helpers import floor, pair, prob_from


def _in_documented_range(fm: np.ndarray, height: int, width: int) -> None:
    assert np.all(np.isfinite(fm))
    for j, spec in enumerate(FEATURES):
        low, high = spec.low, spec.high
        if spec.name in ("area_px", "n_components"):
            high = height * width
        if spec.name == "aspect_ratio":
            low, high = 1.0 / height, float(width)
        assert np.all(fm[:, j] >= low - 1e-6), (spec.name, fm[:, j].min())
        assert np.all(fm[:, j] <= high + 1e-6), (spec.name, fm[:, j].max())


def test_feature_layout() -> None:
    assert len(set(FEATURE_NAMES)) == len(FEATURE_NAMES) == len(FEATURES)
    assert all(s.low < s.high for s in FEATURES)
    assert feature_index("area_px") == 0
    with pytest.raises(KeyError, match="unknown"):
        feature_index("is_real")
    assert not {"is_real", "precision", "iou"} & set(FEATURE_NAMES)


def test_geometry_and_probability_exact() -> None:
    live, ref = pair(20, 40)
    prob = np.full((20, 40), 0.1, np.float32)
    prob[4:7, 10:15] = 0.8  # 3 x 5 rectangle at x0=10, y0=4
    prob[5, 12] = 1.0
    c = extract_candidates(prob, live, ref, ring_px=2)[0]
    f = c.feature_dict()
    assert c.bbox == (10, 4, 5, 3)
    assert f["area_px"] == 15 and f["area_frac"] == pytest.approx(15 / 800)
    assert f["bbox_x"] == pytest.approx(10 / 40) and f["bbox_y"] == pytest.approx(4 / 20)
    assert f["bbox_w"] == pytest.approx(5 / 40) and f["bbox_h"] == pytest.approx(3 / 20)
    assert f["centroid_x"] == pytest.approx(12.5 / 40) and f["centroid_y"] == pytest.approx(5.5 / 20)
    assert f["aspect_ratio"] == pytest.approx(5 / 3) and f["fill_ratio"] == 1.0
    assert f["border_dist"] == pytest.approx(4 / 9.5)  # gap 4 (top) over (20 - 1) / 2
    values = np.array([0.8] * 14 + [1.0])
    assert f["prob_mean"] == pytest.approx(values.mean(), abs=1e-6)
    assert f["prob_max"] == pytest.approx(1.0)
    assert f["prob_std"] == pytest.approx(values.std(), abs=1e-6)
    assert f["n_components"] == 1 and f["frame_change_frac"] == pytest.approx(15 / 800)
    # unchanged images: no contrast to the reference, identical structure
    for name in ("ref_contrast", "edge_diff", "edge_change", "log_brightness", "ratio_std", "gain_residual"):
        assert f[name] == pytest.approx(0.0, abs=1e-6), name
    assert f["chroma_change"] == pytest.approx(0.0, abs=1e-6)
    assert f["grad_corr"] == pytest.approx(1.0)


def test_border_component_has_zero_border_distance() -> None:
    live, ref = pair(10, 10)
    prob = np.full((10, 10), 0.1, np.float32)
    prob[0:2, 4:6] = 0.9
    c = extract_candidates(prob, live, ref)[0]
    assert c.feature("border_dist") == 0.0


def test_residual_scalar_and_map() -> None:
    live, ref = pair(10, 10)
    prob = np.full((10, 10), 0.1, np.float32)
    prob[4:6, 4:6] = 0.9
    none = extract_candidates(prob, live, ref)[0].feature_dict()
    assert none["has_residual"] == 0 and none["has_residual_map"] == 0 and none["residual_global"] == 0
    scalar = extract_candidates(prob, live, ref, residual=51.0)[0].feature_dict()
    assert scalar["has_residual"] == 1 and scalar["has_residual_map"] == 0
    for name in ("residual_global", "residual_component", "residual_ring"):
        assert scalar[name] == pytest.approx(0.2)
    rmap = np.full((10, 10), 25.5, np.float32)
    rmap[4:6, 4:6] = 102.0
    valid = np.ones((10, 10), bool)
    valid[:, 0] = False
    rmap[:, 0] = 0.0
    f = extract_candidates(prob, live, ref, valid, residual=rmap, ring_px=1)[0].feature_dict()
    assert f["has_residual"] == 1 and f["has_residual_map"] == 1
    assert f["residual_component"] == pytest.approx(0.4)
    assert f["residual_ring"] == pytest.approx(0.1)
    assert f["residual_global"] == pytest.approx((4 * 102.0 + 86 * 25.5) / 90 / 255)


def test_invalid_ring_fraction() -> None:
    live, ref = pair(10, 10)
    prob = np.full((10, 10), 0.1, np.float32)
    prob[5, 5] = 0.9
    valid = np.ones((10, 10), bool)
    valid[:, 6] = False  # three of the eight ring pixels
    f = extract_candidates(prob, live, ref, valid, ring_px=1)[0].feature_dict()
    assert f["invalid_ring_frac"] == pytest.approx(3 / 8)
    assert extract_candidates(prob, live, ref, ring_px=1)[0].feature("invalid_ring_frac") == 0.0


def test_whole_image_and_one_pixel_components_are_finite() -> None:
    live, ref = pair(6, 7)
    full = extract_candidates(np.ones((6, 7), np.float32), live, ref)  # no ring at all
    assert len(full) == 1
    _in_documented_range(feature_matrix(full), 6, 7)
    assert full[0].feature("ring_contrast") == 0.0 and full[0].feature("invalid_ring_frac") == 0.0
    black = np.zeros((6, 7, 3), np.uint8)
    prob = np.zeros((6, 7), np.float32)
    prob[0, 0] = prob[3, 3] = 0.9
    one = extract_candidates(prob, black, black, residual=np.zeros((6, 7), np.float32))
    _in_documented_range(feature_matrix(one), 6, 7)
    white = np.full((6, 7, 3), 255, np.uint8)
    _in_documented_range(feature_matrix(extract_candidates(prob, white, black)), 6, 7)
    _in_documented_range(feature_matrix(extract_candidates(prob, black, white)), 6, 7)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    height=st.integers(1, 24),
    width=st.integers(1, 24),
    threshold=st.sampled_from([0.0, 0.5, 0.9]),
    use_map=st.booleans(),
)
def test_features_finite_and_in_documented_ranges(
    seed: int, height: int, width: int, threshold: float, use_map: bool
) -> None:
    rng = np.random.default_rng(seed)
    prob = rng.random((height, width)).astype(np.float32)
    live = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    ref = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    valid = rng.random((height, width)) < 0.8
    residual = rng.random((height, width)).astype(np.float32) * 255 if use_map else 12.0
    cs = extract_candidates(prob, live, ref, valid, threshold=threshold, residual=residual,
                            filter_scorer=lambda p: rng.random(len(p)))  # fmt: skip
    fm = feature_matrix(cs)
    assert fm.shape == (len(cs), len(FEATURE_NAMES))
    _in_documented_range(fm, height, width)
    assert len(cs) == cs.n_components
    assert np.all(fm[:, feature_index("n_components")] == cs.n_components)


def _object_and_shadow() -> tuple[dict[str, float], dict[str, float]]:
    """A textured object pasted on the left, a shadow (live = 0.7 ref) on the right."""
    height, width = 96, 128
    ref = floor(height, width, np.random.default_rng(1))
    live = ref.copy()
    rng = np.random.default_rng(2)
    patch = rng.integers(0, 256, (4, 4, 3)).astype(np.uint8).repeat(4, axis=0).repeat(4, axis=1)
    live[40:56, 20:36] = patch  # 16 x 16 object, 4-pixel texture cells
    yy, xx = np.mgrid[0:height, 0:width]
    shadow = (yy - 48) ** 2 + (xx - 90) ** 2 <= 10**2
    live[shadow] = (ref[shadow] * 0.7).astype(np.uint8)
    change = np.zeros((height, width), bool)
    change[40:56, 20:36] = True
    cs = extract_candidates(prob_from(change | shadow), live, ref)
    assert len(cs) == 2
    left = {c.bbox[0] < 60: c.feature_dict() for c in cs}
    return left[True], left[False]


def test_pasted_object_differs_from_a_shadow() -> None:
    obj, shadow = _object_and_shadow()
    assert obj["ref_contrast"] > shadow["ref_contrast"]
    assert obj["edge_diff"] > shadow["edge_diff"]
    assert obj["edge_change"] > shadow["edge_change"]
    assert obj["gain_residual"] > 3 * shadow["gain_residual"]
    assert obj["ratio_std"] > 3 * shadow["ratio_std"]
    assert obj["chroma_change"] > 3 * shadow["chroma_change"]
    assert shadow["log_brightness"] == pytest.approx(math.log2(0.7), abs=0.05)
    assert shadow["grad_corr"] > obj["grad_corr"]


@pytest.mark.parametrize(
    ("rows", "cols"), [(slice(0, 5), slice(0, 7)), (slice(3, 9), slice(2, 11)), (slice(7, 12), slice(9, 16))]
)
def test_patch_gradients_equal_whole_frame_gradients(rows: slice, cols: slice) -> None:
    grey = floor(12, 16, np.random.default_rng(5))[..., 0].astype(np.float32)
    whole = gradients(grey)
    for got, want in zip(patch_gradients(grey, rows, cols), whole):
        np.testing.assert_array_equal(got, want[rows, cols])


def test_docs_list_every_feature_in_order() -> None:
    import lcd.candidates

    path = Path(__file__).resolve().parents[3] / "docs" / "candidates.md"
    rows = [
        line.split("|") for line in path.read_text().splitlines() if line.startswith("| ") and "`" in line
    ]
    table = [(int(r[1]), r[2].strip().strip("`")) for r in rows if r[1].strip().isdigit()]
    assert table == list(enumerate(FEATURE_NAMES))
    for name in FEATURE_NAMES:
        assert name in (lcd.candidates.__doc__ or ""), name
