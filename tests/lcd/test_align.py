"""Tests of live-to-reference registration (lcd.align)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lcd.align import AlignConfig, Alignment, align


def _textured(height: int, width: int, seed: int = 0) -> np.ndarray:
    """Random blobs and boxes: plenty of corners for keypoints and gradients for ECC."""
    rng = np.random.default_rng(seed)
    img = np.zeros((height, width, 3), np.uint8)
    for _ in range(height * width // 300 + 20):
        colour = tuple(int(v) for v in rng.integers(0, 256, 3))
        x, y = int(rng.integers(0, width)), int(rng.integers(0, height))
        r = int(rng.integers(2, max(3, width // 15)))
        if rng.random() < 0.5:
            cv2.circle(img, (x, y), r, colour, -1)
        else:
            cv2.rectangle(img, (x, y), (x + r, y + int(rng.integers(2, r + 3))), colour, -1)
    return cv2.GaussianBlur(img, (0, 0), 0.7)


def _true_homography(width: int) -> np.ndarray:
    """A live-to-reference homography: a small pose change, scaled to the image width."""
    s = width / 640
    return np.array([[1.02, 0.01, 6 * s], [-0.015, 0.99, -4 * s], [2e-5 / s, -1e-5 / s, 1.0]])


def _pair(height: int, width: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ref = _textured(height, width, seed)
    h_true = _true_homography(width)
    live = cv2.warpPerspective(ref, np.linalg.inv(h_true), (width, height), borderMode=cv2.BORDER_REFLECT)
    return ref, live, h_true


def _corner_error(h_est: np.ndarray, h_true: np.ndarray, height: int, width: int) -> float:
    corners = np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]], np.float64)
    a = cv2.perspectiveTransform(corners[None], h_est)[0]
    b = cv2.perspectiveTransform(corners[None], h_true)[0]
    return float(np.linalg.norm(a - b, axis=1).max())


def test_homography_recovers_known_warp() -> None:
    ref, live, h_true = _pair(240, 320)
    result = align(ref, live, "homography")
    assert result.method == "homography"
    assert result.inlier_ratio > 0.5
    assert _corner_error(result.homography, h_true, 240, 320) < 1.0
    assert result.residual < align(ref, live, "none").residual / 2


@pytest.mark.parametrize("method", ["homography", "ecc"])
def test_small_images_align_through_ecc_or_keypoints(method: str) -> None:
    ref, live, h_true = _pair(48, 64)
    result = align(ref, live, method)
    assert result.method in ("homography", "ecc")
    assert _corner_error(result.homography, h_true, 48, 64) < 1.0


def test_valid_mask_is_false_outside_the_warp() -> None:
    ref = _textured(96, 128, seed=1)
    shift = np.array([[1.0, 0.0, 6.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # live x + 6 = ref x
    live = cv2.warpPerspective(ref, np.linalg.inv(shift), (128, 96), borderMode=cv2.BORDER_REFLECT)
    result = align(ref, live, "homography")
    assert _corner_error(result.homography, shift, 96, 128) < 1.0
    assert not result.valid[:, :5].any()  # reference columns the live image never saw
    assert result.valid[:, 8:].all()
    assert (result.residual_map[~result.valid] == 0).all()
    assert result.residual == pytest.approx(float(result.residual_map[result.valid].mean()))


def test_blank_image_falls_back_to_identity() -> None:
    blank = np.full((48, 64, 3), 128, np.uint8)
    result = align(blank, blank, "homography")
    assert result.method == "identity"
    assert np.array_equal(result.homography, np.eye(3))
    assert result.valid.all()
    assert np.array_equal(result.warped, blank)
    assert len(result.notes) == 2  # keypoints, then ECC, were tried and rejected
    no_fallback = align(blank, blank, "homography", AlignConfig(fallback=False))
    assert no_fallback.method == "identity" and len(no_fallback.notes) == 1


def test_none_is_identity() -> None:
    ref, live, _ = _pair(48, 64)
    result = align(ref, live, "none")
    assert isinstance(result, Alignment)
    assert result.method == "none"
    assert np.array_equal(result.warped, live)
    assert result.warped is not live
    assert result.valid.all()
    assert result.residual == pytest.approx(float(np.abs(ref.astype(float) - live).mean()))


def test_flow_refines_and_reports_displacement() -> None:
    ref, live, _ = _pair(96, 128)
    result = align(ref, live, "flow")
    assert result.method == "flow"
    assert result.homography is None
    assert result.flow is not None and result.flow.shape == (96, 128, 2)
    assert result.residual < align(ref, live, "none").residual / 2


@pytest.mark.parametrize("method", ["homography", "ecc", "flow"])
def test_determinism(method: str) -> None:
    ref, live, _ = _pair(96, 128, seed=2)
    a, b = align(ref, live, method), align(ref, live, method)
    assert a.method == b.method
    assert np.array_equal(a.warped, b.warped)
    assert np.array_equal(a.valid, b.valid)
    if a.homography is not None:
        assert np.array_equal(a.homography, b.homography)


def test_input_errors() -> None:
    ref, live, _ = _pair(48, 64)
    with pytest.raises(ValueError, match="same size"):
        align(ref, live[:40])
    with pytest.raises(ValueError, match="uint8"):
        align(ref, live.astype(np.float32))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        align(ref[..., 0], live[..., 0])
    with pytest.raises(ValueError, match="method"):
        align(ref, live, "sift")
    with pytest.raises(ValueError, match="ecc_motion"):
        AlignConfig(ecc_motion="similarity")
    with pytest.raises(ValueError, match="flow_preset"):
        AlignConfig(flow_preset="slow")


def test_extreme_warp_is_rejected() -> None:
    ref = _textured(96, 128)
    live = np.ascontiguousarray(ref[::-1, ::-1])  # the robot facing the other way
    result = align(ref, live, "homography")
    assert result.method == "identity"
    assert "implausible" in result.notes[0]


@pytest.mark.parametrize("method", ["homography", "ecc"])
def test_new_objects_do_not_pull_an_aligned_pair(method: str) -> None:
    ref = _textured(96, 128, seed=4)
    live = ref.copy()
    live[30:45, 50:70] = (250, 20, 20)  # a new object, no camera motion
    live[60:70, 10:18] = (20, 250, 20)
    result = align(ref, live, method)
    assert _corner_error(result.homography, np.eye(3), 96, 128) < 0.25
    assert result.residual <= align(ref, live, "none").residual + 1e-6
