"""Tests of copy-paste pair synthesis (lcd.synth)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lcd.data.pairs import PairBatch
from lcd.priors.types import ObjectPrior
from lcd.synth import SynthConfig, make_sampler, synthesize_batch, synthesize_pair

OBJ_COLOUR = (200, 150, 220)

# No jitter of any kind: the live image is the background plus hard-edged objects.
PLAIN = SynthConfig(
    negative_prob=0.0,
    object_brightness=0.0,
    object_contrast=0.0,
    object_saturation=0.0,
    object_hue_deg=0.0,
    shift_px=0.0,
    jitter_rotation_deg=0.0,
    jitter_scale=0.0,
    live_brightness=0.0,
    live_contrast=0.0,
    live_gamma=0.0,
)


def _ellipse_prior(colour: tuple[int, int, int] = OBJ_COLOUR) -> ObjectPrior:
    yy, xx = np.mgrid[:20, :30]
    mask = ((yy - 9.5) ** 2 / 100 + (xx - 14.5) ** 2 / 225) <= 1
    rgb = np.zeros((20, 30, 3), dtype=np.uint8)
    rgb[mask] = colour
    return ObjectPrior(rgb, mask, "thing", "generic")


def _textured_prior(rng: np.random.Generator) -> ObjectPrior:
    rgb = rng.integers(150, 256, (16, 12, 3), dtype=np.uint8)
    mask = np.ones((16, 12), dtype=bool)
    mask[:3, :3] = False
    return ObjectPrior(rgb, mask, "box", "generic")


@pytest.fixture
def background() -> np.ndarray:
    return np.random.default_rng(0).integers(0, 100, (48, 64, 3), dtype=np.uint8)


@pytest.mark.parametrize("seed", range(4))
def test_hard_edges_mask_is_exactly_the_changed_pixels(background: np.ndarray, seed: int) -> None:
    priors = [_ellipse_prior(), _textured_prior(np.random.default_rng(seed))]
    ref, live, change, valid = synthesize_pair(background, priors, np.random.default_rng(seed), PLAIN)
    assert np.array_equal(ref, background)
    assert valid.all()
    assert change.any()
    differs = (live != background).any(axis=2)
    # every pasted colour has a channel >= 150 > any background value, so every
    # pasted pixel differs, and nothing outside the mask changed
    assert np.array_equal(differs, change)
    assert np.array_equal(live[~change], background[~change])


def test_determinism(background: np.ndarray) -> None:
    priors = [_ellipse_prior(), _textured_prior(np.random.default_rng(1))]
    config = SynthConfig(feather_sigma=0.7)
    a = synthesize_batch([background, background[::-1].copy()], priors, np.random.default_rng(5), 6, config)
    b = synthesize_batch([background, background[::-1].copy()], priors, np.random.default_rng(5), 6, config)
    c = synthesize_batch([background, background[::-1].copy()], priors, np.random.default_rng(6), 6, config)
    for name in ("ref", "live", "change", "valid"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(a.live, c.live)


def test_negatives_have_empty_masks(background: np.ndarray) -> None:
    config = dataclasses.replace(PLAIN, negative_prob=1.0)
    batch = synthesize_batch(background[None], [_ellipse_prior()], np.random.default_rng(0), 5, config)
    assert not batch.change.any()
    assert np.array_equal(batch.live, batch.ref)
    jittered = synthesize_batch(
        background[None],
        [_ellipse_prior()],
        np.random.default_rng(0),
        5,
        SynthConfig(negative_prob=1.0),
    )
    assert not jittered.change.any()
    assert not np.array_equal(jittered.live, jittered.ref)  # lighting and misalignment remain


def test_affine_jitter_mask_follows_live_and_valid_excludes_border() -> None:
    bg = np.full((48, 64, 3), 40, dtype=np.uint8)
    config = dataclasses.replace(PLAIN, shift_px=3.0, jitter_rotation_deg=1.0, jitter_scale=0.02)
    rng = np.random.default_rng(3)
    for _ in range(5):
        _, live, change, valid = synthesize_pair(bg, [_ellipse_prior()], rng, config)
        assert not valid.all()  # a 3 px shift leaves a strip undefined
        assert valid[20:28, 24:40].all()
        assert not (change & ~valid).any()
        # on a flat background, live = bg + alpha (obj - bg): pixels nearer the
        # object colour than the background are the change (up to ties at 0.5)
        diff_obj = np.abs(live.astype(int) - OBJ_COLOUR).sum(axis=2)
        diff_bg = np.abs(live.astype(int) - 40).sum(axis=2)
        nearer = (diff_obj < diff_bg) & valid
        assert (nearer != change).sum() <= 0.05 * max(change.sum(), 1)


def test_size_scales_with_image_height() -> None:
    config = dataclasses.replace(PLAIN, size_range=(0.1, 0.1), rotation_deg=0.0, objects_per_pair=(1, 1))
    for height, width in ((48, 64), (96, 128), (192, 256)):
        bg = np.zeros((height, width, 3), dtype=np.uint8)
        _, _, change, _ = synthesize_pair(bg, [_ellipse_prior()], np.random.default_rng(0), config)
        expected = (0.1 * height) ** 2
        assert abs(change.sum() - expected) <= 0.25 * expected + 4


def test_feathered_edges_blend_beyond_the_mask(background: np.ndarray) -> None:
    hard = dataclasses.replace(PLAIN, rotation_deg=0.0, size_range=(0.3, 0.3))
    soft = dataclasses.replace(hard, feather_sigma=1.5)
    _, live_h, change_h, _ = synthesize_pair(background, [_ellipse_prior()], np.random.default_rng(2), hard)
    _, live_s, change_s, _ = synthesize_pair(background, [_ellipse_prior()], np.random.default_rng(2), soft)
    assert abs(int(change_s.sum()) - int(change_h.sum())) <= 0.2 * change_h.sum()
    differs = (live_s != background).any(axis=2)
    assert (differs & ~change_s).any()  # the fringe with alpha < 0.5 blends unlabelled
    assert differs[change_s].all()


def test_sampler_returns_pair_batches(background: np.ndarray) -> None:
    sampler = make_sampler(np.stack([background, background]), [_ellipse_prior()], SynthConfig())
    batch = sampler(np.random.default_rng(0), 3)
    assert isinstance(batch, PairBatch)
    assert len(batch) == 3
    assert batch.change.shape == (3, 48, 64)
    with pytest.raises(ValueError, match="n must be"):
        sampler(np.random.default_rng(0), 0)


def test_input_errors(background: np.ndarray) -> None:
    rng = np.random.default_rng(0)
    prior = _ellipse_prior()
    with pytest.raises(ValueError, match="priors is empty"):
        synthesize_pair(background, [], rng)
    with pytest.raises(ValueError, match="ObjectPrior"):
        synthesize_pair(background, [np.zeros((3, 3, 3))], rng)  # type: ignore[list-item]
    with pytest.raises(ValueError, match="uint8"):
        synthesize_pair(background.astype(np.float32), [prior], rng)
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        synthesize_pair(background[..., :1], [prior], rng)
    with pytest.raises(ValueError, match="one size"):
        make_sampler([background, background[:40]], [prior])
    with pytest.raises(ValueError, match="backgrounds is empty"):
        make_sampler([], [prior])
    with pytest.raises(ValueError, match=r"\(N, H, W, 3\)"):
        make_sampler(background, [prior])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"objects_per_pair": (0, 2)},
        {"objects_per_pair": (3, 2)},
        {"size_range": (0.2, 0.1)},
        {"negative_prob": 1.5},
        {"feather_sigma": -1.0},
        {"live_gamma": 1.0},
    ],
)
def test_config_errors(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        SynthConfig(**kwargs)


def test_white_balance_and_noise_change_only_the_live_image():
    rng_img = np.random.default_rng(0)
    background = rng_img.integers(40, 200, (48, 64, 3), dtype=np.uint8)
    mask = np.ones((6, 6), bool)
    prior = ObjectPrior(np.full((6, 6, 3), 255, np.uint8), mask, "box", "generic")
    cfg = SynthConfig(
        negative_prob=1.0,
        shift_px=0.0,
        jitter_rotation_deg=0.0,
        jitter_scale=0.0,
        live_brightness=0.0,
        live_contrast=0.0,
        live_gamma=0.0,
        white_balance=0.2,
        noise_std=4.0,
    )
    ref, live, change, valid = synthesize_pair(background, [prior], np.random.default_rng(3), cfg)
    assert np.array_equal(ref, background) and not change.any() and valid.all()
    diff = live.astype(int) - background.astype(int)
    per_channel = diff.reshape(-1, 3).mean(0)
    assert np.ptp(per_channel) > 1.0  # channels shifted differently: a colour cast
    again = synthesize_pair(background, [prior], np.random.default_rng(3), cfg)[1]
    assert np.array_equal(live, again)
    with pytest.raises(ValueError, match="noise_std"):
        SynthConfig(noise_std=-1.0)
