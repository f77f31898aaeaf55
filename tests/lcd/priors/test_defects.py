"""COCO-like defects of the generic bank: seeded, the share respected, each defect's effect."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from lcd.priors import DEFECT_KINDS, BankDefects, ObjectPrior, apply_defects, generic_bank
from lcd.priors import defect_ops as ops
from lcd.seeding import child_rng

BG = (236, 236, 236)


def _prior(i: int, size: int = 40) -> ObjectPrior:
    """A textured ellipse (axes and angle vary with ``i``) on the studio grey, 2 px margin."""
    rng = np.random.default_rng(i)
    mask = np.zeros((size, size), np.uint8)
    cv2.ellipse(mask, (size // 2, size // 2), (size // 2 - 2, size // 3 - i % 4), 15 * i, 0, 360, 1, -1)
    rgb = np.full((size, size, 3), BG, np.uint8)
    texture = rng.integers(0, 200, (size, size, 3), dtype=np.uint8)
    rgb[mask > 0] = texture[mask > 0]
    rgb.flags.writeable = False
    m = mask.astype(bool)
    m.flags.writeable = False
    return ObjectPrior(rgb, m, "cup", "generic", None, {"index": i})


PRIORS = [_prior(i) for i in range(12)]


def _defective(priors: list[ObjectPrior]) -> list[int]:
    return [i for i, p in enumerate(priors) if p.meta["defects"]]


def _same(a: list[ObjectPrior], b: list[ObjectPrior]) -> bool:
    return all(
        x.rgb.tobytes() == y.rgb.tobytes() and x.mask.tobytes() == y.mask.tobytes() and x.meta == y.meta
        for x, y in zip(a, b, strict=True)
    )


def test_same_seed_same_bytes_other_seed_differs() -> None:
    cfg = BankDefects(share=0.5)
    a, b = apply_defects(PRIORS, cfg, seed=3), apply_defects(PRIORS, cfg, seed=3)
    assert _same(a, b)
    assert not _same(a, apply_defects(PRIORS, cfg, seed=4))


@pytest.mark.parametrize("share", [0.0, 0.25, 0.3, 0.5, 0.7, 1.0])
def test_exactly_round_share_times_n_defective(share: float) -> None:
    out = apply_defects(PRIORS, BankDefects(share=share), seed=0)
    assert len(_defective(out)) == round(share * len(PRIORS))
    for i, p in enumerate(out):
        assert p.meta["index"] == PRIORS[i].meta["index"]
        assert list(p.meta["defects"]) == [k for k in DEFECT_KINDS if k in p.meta["defects"]]
        assert set(p.meta.get("defect_params", {})) == set(p.meta["defects"])


def test_a_prior_gets_the_same_defect_whatever_the_share() -> None:
    low = apply_defects(PRIORS, BankDefects(share=0.25), seed=1)
    high = apply_defects(PRIORS, BankDefects(share=0.75), seed=1)
    assert set(_defective(low)) < set(_defective(high))  # nested sets
    for i in _defective(low):
        assert _same([low[i]], [high[i]])


def test_inputs_never_written_and_clean_priors_keep_their_arrays() -> None:
    before = [(p.rgb.copy(), p.mask.copy()) for p in PRIORS]
    out = apply_defects(PRIORS, BankDefects(share=0.5, **{k: 1.0 for k in DEFECT_KINDS}), seed=2)
    for p, (rgb, mask) in zip(PRIORS, before, strict=True):
        assert np.array_equal(p.rgb, rgb) and np.array_equal(p.mask, mask) and "defects" not in p.meta
    for p, q in zip(PRIORS, out, strict=True):
        if not q.meta["defects"]:
            assert q.rgb is p.rgb and q.mask is p.mask
        else:
            assert q.meta["defects"] == list(DEFECT_KINDS) and q.filter_score is None
            assert json.loads(json.dumps(q.meta)) == q.meta  # JSON-native, as the knowledge base needs


def _boundary_distance(mask: np.ndarray) -> np.ndarray:
    """Per pixel, the distance (pixels) to the nearest pixel on the other side of the mask's edge."""
    inside = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    outside = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
    return np.maximum(inside, outside)


def test_coarse_polygon_differs_from_the_exact_mask_near_the_boundary() -> None:
    p = PRIORS[5]
    rgb, mask, params = ops.coarse_polygon(p.rgb, p.mask, child_rng(0, "t"), (0.08, 0.08), jitter=0.0)
    diff = mask ^ p.mask
    assert diff.sum() >= 10 and np.array_equal(rgb, p.rgb)
    assert _boundary_distance(p.mask)[diff].max() <= params["epsilon_px"] + 1.5
    assert params["vertices"] < 20  # a polygon, not the pixel outline


def test_background_bleed_adds_background_pixels_to_the_mask() -> None:
    p = PRIORS[0]
    rgb, mask, params = ops.background_bleed(p.rgb, p.mask, child_rng(0, "t"), (3, 3), BG)
    r = params["pixels"]
    assert r == 3 and mask.shape == (p.mask.shape[0] + 2 * r, p.mask.shape[1] + 2 * r)
    old = np.pad(p.mask, r)
    added = mask & ~old
    assert not (old & ~mask).any() and added.sum() > 0
    assert (rgb[added] == BG).all()
    assert np.array_equal(rgb[r:-r, r:-r], p.rgb)
    assert _boundary_distance(old)[added].max() <= r + 0.5


@pytest.mark.parametrize("seed", range(4))
def test_truncated_cuts_one_side_off(seed: int) -> None:
    p = PRIORS[2]
    rgb, mask, params = ops.truncated(p.rgb, p.mask, child_rng(seed, "t"), (0.3, 0.3))
    side, cut = params["side"], params["cut_px"]
    assert cut >= 1 and mask.any() and mask.sum() < p.mask.sum()
    edge = {"top": mask[0], "bottom": mask[-1], "left": mask[:, 0], "right": mask[:, -1]}[side]
    assert edge.any()  # the object now touches the crop's border on the cut side
    ys, xs = np.nonzero(p.mask)
    extent = np.ptp(ys if side in ("top", "bottom") else xs) + 1
    ys2, xs2 = np.nonzero(mask)
    assert np.ptp(ys2 if side in ("top", "bottom") else xs2) + 1 == extent - cut
    assert abs(cut - 0.3 * extent) <= 1


@pytest.mark.parametrize("in_mask", [0.0, 1.0])
def test_occluded_removes_or_covers_part_of_the_object(in_mask: float) -> None:
    p = PRIORS[3]
    rgb, mask, params = ops.occluded(p.rgb, p.mask, child_rng(0, "t"), (0.3, 0.3), in_mask)
    covered = p.mask & (rgb != p.rgb).any(axis=2)
    share = covered.sum() / p.mask.sum()
    assert 0.2 <= params["covered"] <= 0.3 and abs(share - params["covered"]) < 0.05
    if in_mask:
        assert params["in_mask"] and np.array_equal(mask, p.mask)
    else:
        assert not params["in_mask"] and not (mask & ~p.mask).any()
        assert np.array_equal(p.mask & ~mask, covered)


def _detail(rgb: np.ndarray) -> float:
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    return float(np.abs(cv2.Laplacian(grey, cv2.CV_32F)).mean())


@pytest.mark.parametrize("blocky", [0.0, 1.0])
def test_wrong_scale_loses_detail_and_keeps_the_area_roughly(blocky: float) -> None:
    p = PRIORS[4]
    rgb, mask, params = ops.wrong_scale(p.rgb, p.mask, child_rng(0, "t"), (0.25, 0.25), 1.3, blocky, BG)
    assert params["interpolation"] == ("nearest" if blocky else "linear")
    assert 1 / 1.3 <= params["aspect"] <= 1.3
    assert abs(mask.sum() / p.mask.sum() - 1) < 0.25
    assert _detail(rgb) < 0.6 * _detail(p.rgb)
    ref = cv2.resize(p.mask.astype(np.uint8), mask.shape[::-1], interpolation=cv2.INTER_NEAREST) > 0
    assert (ref & mask).sum() / (ref | mask).sum() > 0.75  # the same shape, stretched
    if blocky:  # blown-up blocks: neighbouring rows are mostly repeats
        repeats = np.mean([np.array_equal(rgb[i], rgb[i + 1]) for i in range(len(rgb) - 1)])
        assert repeats > 0.5


def test_share_zero_is_the_clean_bank_byte_for_byte() -> None:
    clean = generic_bank(1, 0, size=48)
    zero = generic_bank(1, 0, size=48, defects=BankDefects(share=0.0))
    assert all("defects" not in p.meta for p in clean)
    assert all(p.meta["defects"] == [] for p in zero)
    assert all(a.rgb is b.rgb and a.mask is b.mask for a, b in zip(clean, zero, strict=True))
    assert generic_bank(1, 0, size=48, defects=None)[0] is clean[0]


def test_generic_bank_with_defects_is_cached_read_only_and_keyed_apart() -> None:
    from lcd.detect.config import detector_config
    from lcd.detect.generic import GENERIC_SYNTH, generation1_key

    cfg = BankDefects(share=0.5)
    bank = generic_bank(1, 0, size=48, defects=cfg)
    assert generic_bank(1, 0, size=48, defects=BankDefects(share=0.5))[0] is bank[0]
    assert len(_defective(bank)) == round(0.5 * 9)
    assert all(not p.rgb.flags.writeable and not p.mask.flags.writeable for p in bank)
    refs = np.zeros((2, 48, 64, 3), np.uint8)
    det = detector_config("tiny")
    key = generation1_key(refs, generic_bank(1, 0, size=48), det, GENERIC_SYNTH, 0, threads=1)
    assert generation1_key(refs, bank, det, GENERIC_SYNTH, 0, threads=1) != key
    zero = generic_bank(1, 0, size=48, defects=BankDefects(share=0.0))
    assert generation1_key(refs, zero, det, GENERIC_SYNTH, 0, threads=1) == key


def test_config_round_trip_and_only() -> None:
    cfg = BankDefects(share=0.3, bleed_pixels=(1, 2))
    back = BankDefects.from_dict(cfg.to_dict())
    assert back == cfg and hash(back) == hash(cfg)
    one = BankDefects.only("truncated", share=0.5)
    assert [k for k in DEFECT_KINDS if one.probability(k) > 0] == ["truncated"]
    out = apply_defects(PRIORS, one, seed=0)
    assert {tuple(p.meta["defects"]) for p in out} == {(), ("truncated",)}


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"share": -0.1}, "share"),
        ({"share": 1.5}, "share"),
        ({"share": math.nan}, "share"),
        ({"share": True}, "share"),
        ({"occluded": 2.0}, "occluded"),
        ({"wrong_scale": -1}, "wrong_scale"),
        ({k: 0.0 for k in DEFECT_KINDS}, "every defect probability is 0"),
        ({"polygon_tolerance": (0.0, 0.1)}, "polygon_tolerance"),
        ({"polygon_tolerance": (0.2, 0.1)}, "polygon_tolerance"),
        ({"bleed_pixels": (1.5, 2)}, "bleed_pixels"),
        ({"bleed_pixels": (0, 2)}, "bleed_pixels"),
        ({"truncate_fraction": (0.1, 0.95)}, "truncate_fraction"),
        ({"occlude_fraction": 0.2}, "occlude_fraction"),
        ({"scale_factor": (0.1, 1.0)}, "scale_factor"),
        ({"aspect": 0.5}, "aspect"),
        ({"polygon_jitter": -1.0}, "polygon_jitter"),
        ({"occluder_in_mask": 1.1}, "occluder_in_mask"),
        ({"blocky": "x"}, "blocky"),
    ],
)
def test_bad_values_are_refused_by_name(values: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BankDefects(**values)


def test_unknown_names_and_wrong_types_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown defect 'blur'; valid defects: occluded"):
        BankDefects.only("blur")
    with pytest.raises(ValueError, match="unknown defect"):
        BankDefects().probability("blur")
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['blur'\]"):
        BankDefects.from_dict({"blur": 0.5})
    with pytest.raises(TypeError, match="BankDefects"):
        apply_defects(PRIORS, {"share": 0.5}, seed=0)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="defects must be a BankDefects or None"):
        generic_bank(1, 0, size=48, defects={"share": 0.5})  # type: ignore[arg-type]


def _odd_priors() -> list[ObjectPrior]:
    """Single pixels, lines, full crops and sparse speckle, from 1x1 to 7x40 pixels."""
    rng = np.random.default_rng(0)
    out = []
    for h, w in [(1, 1), (1, 5), (5, 1), (2, 2), (3, 7), (10, 10), (7, 40)]:
        for kind in ("full", "one", "line", "speckle"):
            m = np.zeros((h, w), bool)
            if kind == "full":
                m[:] = True
            elif kind == "one":
                m[rng.integers(h), rng.integers(w)] = True
            elif kind == "line":
                m[h // 2, :] = True
            else:
                m = rng.random((h, w)) < 0.3
                m[0, 0] = True
            out.append(ObjectPrior(rng.integers(0, 255, (h, w, 3), dtype=np.uint8), m, "cup", "generic"))
    return out


@pytest.mark.parametrize("kind", [*DEFECT_KINDS, "all"])
def test_degenerate_masks_still_give_valid_priors(kind: str) -> None:
    cfg = (
        BankDefects(share=1.0, **{k: 1.0 for k in DEFECT_KINDS}) if kind == "all" else BankDefects.only(kind)
    )
    odd = _odd_priors()
    for seed in range(3):
        out = apply_defects(odd, cfg, seed)  # ObjectPrior refuses empty masks and bad shapes
        assert all(p.meta["defects"] for p in out) and len(out) == len(odd)
