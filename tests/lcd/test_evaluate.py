import cv2
import numpy as np
import pytest

from lcd.align import align_round
from lcd.data.types import CameraIntrinsics, Frame, Round
from lcd.evaluate import classical_scores, score_masks

K = CameraIntrinsics(50.0, 50.0, 31.5, 23.5, 64, 48)


def _texture(seed=0):
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 255, (12, 16, 3), dtype=np.uint8)
    return cv2.resize(small, (64, 48), interpolation=cv2.INTER_CUBIC)


def _rounds(labelled=True):
    ref = _texture()
    live = ref.copy()
    mask = np.zeros((48, 64), bool)
    mask[20:26, 30:38] = True
    live[mask] = (255, 0, 255)
    ref_round = Round("reference", (Frame(0, ref, np.eye(4), K),))
    f = Frame(0, live, np.eye(4), K, reference_index=0, change_mask=mask if labelled else None)
    return ref_round, Round("group1", (f,), groups=(1,)), mask


def test_ground_truth_is_carried_through_the_alignment():
    ref_round, live_round, mask = _rounds()
    aligned = align_round(ref_round, live_round, method="none")
    assert np.array_equal(aligned.pairs.change[0], mask)
    s = score_masks(aligned.pairs.change, aligned)
    assert s.f_score == 1.0
    assert classical_scores(aligned).f_score > 0.5


def test_unlabelled_rounds_cannot_be_scored():
    ref_round, live_round, _ = _rounds(labelled=False)
    aligned = align_round(ref_round, live_round, method="none")
    assert not aligned.labelled
    with pytest.raises(ValueError, match="no ground-truth"):
        score_masks(np.zeros((1, 48, 64), bool), aligned)


def test_missing_reference_frame_is_an_error():
    ref_round, live_round, _ = _rounds()
    bad = Round("group1", (Frame(0, live_round.frames[0].rgb, np.eye(4), K, reference_index=5),))
    with pytest.raises(ValueError, match="no reference frame 5"):
        align_round(ref_round, bad)


def test_frames_aligned_in_threads_equal_frames_aligned_one_by_one():
    ref = _texture(1)
    frames = []
    for i, (dx, dy) in enumerate([(1.5, 0.5), (-2.0, 1.0), (0.5, -1.5), (2.5, 2.0)]):
        warp = np.float32([[1, 0, dx], [0, 1, dy]])
        live = cv2.warpAffine(ref, warp, (64, 48), borderMode=cv2.BORDER_REFLECT)
        frames.append(Frame(i, live, np.eye(4), K, reference_index=0, change_mask=np.zeros((48, 64), bool)))
    ref_round, live_round = Round("reference", (Frame(0, ref, np.eye(4), K),)), Round("group1", tuple(frames))
    one = align_round(ref_round, live_round, workers=1)
    three = align_round(ref_round, live_round, workers=3)
    for field in ("ref", "live", "change", "valid"):
        assert np.array_equal(getattr(one.pairs, field), getattr(three.pairs, field)), field
    assert [a.method for a in one.alignments] == [a.method for a in three.alignments]
    with pytest.raises(ValueError, match="workers must be >= 1"):
        align_round(ref_round, live_round, workers=0)
