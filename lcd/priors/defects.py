"""COCO-like defects for the generic bank: a seeded share of imperfect cut-outs.

The rendered bank's masks are exact (a segmentation buffer); COCO's are not.
:class:`BankDefects` says how many priors carry defects and how strong they
are; :func:`apply_defects` turns a list of clean priors into a bank where
exactly ``round(share * n)`` of them (Python's ``round``, half to even) carry
one or more of the defects in :data:`DEFECT_KINDS` (the functions of
:mod:`lcd.priors.defect_ops`):

- ``coarse_polygon``: the mask is a filled ``approxPolyDP`` polygon of its outline;
- ``background_bleed``: the mask is dilated, the studio background inside it;
- ``truncated``: one side of the object is cut off;
- ``occluded``: part of the object is covered by another textured surface;
- ``wrong_scale``: the crop is shrunk and blown up again at a wrong aspect.

Streams: which priors are defective comes from ``child_rng(seed, "bank_defects",
"order")`` (a permutation of the indices: the defective set at a smaller share is
a subset of the one at a larger share); prior ``i``'s defect kinds from
``child_rng(seed, "bank_defects", i)`` and each kind's parameters from
``child_rng(seed, "bank_defects", i, kind)``, so a prior gets the same defects
whatever the share or the other priors. Input arrays are never written.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, TypeGuard

import numpy as np

from lcd.priors import defect_ops
from lcd.priors.studio import StudioConfig
from lcd.priors.types import ObjectPrior
from lcd.seeding import child_rng

__all__ = ["DEFECT_KINDS", "BankDefects", "apply_defects", "check_kind", "defect_prior"]

DEFECT_KINDS: tuple[str, ...] = ("occluded", "truncated", "coarse_polygon", "background_bleed", "wrong_scale")
"""The defects, in the order they are applied: the scene first (occlusion, the frame
border), then the annotation (polygon, loose outline), then the scale of the crop."""


@dataclass(frozen=True)
class BankDefects:
    """How many generic priors carry COCO-like defects, which ones, and how strong.

    A defective prior draws each kind independently with its probability; one that
    draws none gets one kind chosen in proportion to the probabilities, so every
    defective prior carries at least one defect.
    """

    share: float = 0.5
    """Share of the bank's priors that are defective, in [0, 1]."""
    occluded: float = 0.35
    """Probability of ``occluded`` for a defective prior, in [0, 1]."""
    truncated: float = 0.25
    """Probability of ``truncated``."""
    coarse_polygon: float = 0.7
    """Probability of ``coarse_polygon``."""
    background_bleed: float = 0.4
    """Probability of ``background_bleed``."""
    wrong_scale: float = 0.4
    """Probability of ``wrong_scale``."""
    polygon_tolerance: tuple[float, float] = (0.03, 0.08)
    """approxPolyDP tolerance range, as a share of the mask box's diagonal, in (0, 0.5]."""
    polygon_jitter: float = 1.0
    """Standard deviation of the polygon's vertex noise (pixels), >= 0."""
    bleed_pixels: tuple[int, int] = (2, 4)
    """Range of the mask's dilation radius (pixels), integers in [1, 16]."""
    truncate_fraction: tuple[float, float] = (0.15, 0.45)
    """Range of the share of the object's extent cut off, in (0, 0.9]."""
    occlude_fraction: tuple[float, float] = (0.15, 0.4)
    """Range of the share of the object's pixels covered, in (0, 0.9]."""
    occluder_in_mask: float = 0.3
    """Probability that the occluder's pixels stay inside the mask, in [0, 1]."""
    scale_factor: tuple[float, float] = (0.15, 0.4)
    """Range of the shrink factor before the blow-up (log-uniform), in (0, 1)."""
    aspect: float = 1.3
    """Largest aspect-ratio distortion of ``wrong_scale`` (a factor in [1, 4])."""
    blocky: float = 0.5
    """Probability of nearest-neighbour (blocky) rather than bilinear (blurred) blow-up."""

    def __post_init__(self) -> None:
        _unit("share", self.share)
        for kind in DEFECT_KINDS:
            _unit(kind, getattr(self, kind))
        if self.share > 0 and not any(getattr(self, k) > 0 for k in DEFECT_KINDS):
            raise ValueError(f"BankDefects: share {self.share} > 0 but every defect probability is 0")
        _range("polygon_tolerance", self.polygon_tolerance, 0.0, 0.5, open_low=True)
        _number("polygon_jitter", self.polygon_jitter, 0.0, 10.0)
        _range("bleed_pixels", self.bleed_pixels, 1, 16, integer=True)
        _range("truncate_fraction", self.truncate_fraction, 0.0, 0.9, open_low=True)
        _range("occlude_fraction", self.occlude_fraction, 0.0, 0.9, open_low=True)
        _unit("occluder_in_mask", self.occluder_in_mask)
        _range("scale_factor", self.scale_factor, 0.0, 1.0, open_low=True)
        if self.scale_factor[1] >= 1.0:
            raise ValueError(f"BankDefects.scale_factor must stay below 1, got {self.scale_factor}")
        _number("aspect", self.aspect, 1.0, 4.0)
        _unit("blocky", self.blocky)

    def probability(self, kind: str) -> float:
        """The probability of defect ``kind`` for a defective prior."""
        return float(getattr(self, check_kind(kind)))

    @classmethod
    def only(cls, kind: str, share: float = 1.0, **strengths: Any) -> BankDefects:
        """A config where every defective prior carries exactly the one defect ``kind``."""
        probs = {k: 1.0 if k == check_kind(kind) else 0.0 for k in DEFECT_KINDS}
        return cls.from_dict({"share": share, **probs, **strengths})

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> BankDefects:
        """A config from JSON-like values (lists for ranges); unknown names are refused."""
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ValueError(f"BankDefects: unknown field(s) {unknown}; valid fields: {', '.join(names)}")
        kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-native values (ranges as lists); ``from_dict(to_dict())`` is the same config."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def check_kind(kind: str) -> str:
    """``kind`` itself, or a ValueError naming the valid defect kinds."""
    if kind not in DEFECT_KINDS:
        raise ValueError(f"unknown defect {kind!r}; valid defects: {', '.join(DEFECT_KINDS)}")
    return kind


def _is_number(value: object) -> TypeGuard[int | float | np.integer | np.floating]:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _number(name: str, value: object, low: float, high: float) -> None:
    if not _is_number(value) or not math.isfinite(float(value)) or not low <= float(value) <= high:
        raise ValueError(f"BankDefects.{name} must be a number in [{low}, {high}], got {value!r}")


def _unit(name: str, value: object) -> None:
    _number(name, value, 0.0, 1.0)


def _range(
    name: str, value: object, low: float, high: float, open_low: bool = False, integer: bool = False
) -> None:
    kind = "integers" if integer else "numbers"
    interval = f"({low}, {high}]" if open_low else f"[{low}, {high}]"
    ok = False
    if isinstance(value, tuple) and len(value) == 2 and all(_is_number(v) for v in value):
        ok = not integer or all(isinstance(v, (int, np.integer)) for v in value)
        if ok:
            lo, hi = float(value[0]), float(value[1])
            ok = math.isfinite(lo) and math.isfinite(hi) and lo <= hi and hi <= high
            ok = ok and (lo > low if open_low else lo >= low)
    if not ok:
        raise ValueError(
            f"BankDefects.{name} must be a (low, high) pair of {kind} in {interval} with low <= high, "
            f"got {value!r}"
        )


def _apply_kind(
    kind: str,
    rgb: np.ndarray,
    mask: np.ndarray,
    cfg: BankDefects,
    rng: np.random.Generator,
    bg: tuple[int, int, int],
) -> defect_ops.Defected:
    if kind == "coarse_polygon":
        return defect_ops.coarse_polygon(rgb, mask, rng, cfg.polygon_tolerance, cfg.polygon_jitter)
    if kind == "background_bleed":
        return defect_ops.background_bleed(rgb, mask, rng, cfg.bleed_pixels, bg)
    if kind == "truncated":
        return defect_ops.truncated(rgb, mask, rng, cfg.truncate_fraction)
    if kind == "occluded":
        return defect_ops.occluded(rgb, mask, rng, cfg.occlude_fraction, cfg.occluder_in_mask)
    return defect_ops.wrong_scale(rgb, mask, rng, cfg.scale_factor, cfg.aspect, cfg.blocky, bg)


def _draw_kinds(config: BankDefects, rng: np.random.Generator) -> list[str]:
    probs = np.array([config.probability(k) for k in DEFECT_KINDS])
    drawn = rng.random(len(DEFECT_KINDS)) < probs  # always five draws: the stream stays aligned
    if not drawn.any():
        drawn[int(rng.choice(len(DEFECT_KINDS), p=probs / probs.sum()))] = True
    return [k for k, d in zip(DEFECT_KINDS, drawn) if d]


def defect_prior(
    prior: ObjectPrior,
    config: BankDefects,
    seed: int,
    index: int,
    background: tuple[int, int, int] = StudioConfig.background,
) -> ObjectPrior:
    """Prior ``index`` of a bank with its defects (at least one), drawn from its own streams.

    Returns a new prior (new arrays, ``filter_score`` None) whose ``meta`` adds
    ``defects`` (the kinds, in the order applied) and ``defect_params`` (what each drew).
    """
    kinds = _draw_kinds(config, child_rng(seed, "bank_defects", index))
    rgb, mask, params = prior.rgb, prior.mask, {}
    for kind in kinds:
        rgb, mask, params[kind] = _apply_kind(kind, rgb, mask, config, child_rng(seed, "bank_defects", index, kind),
                                              background)  # fmt: skip
    meta = {**prior.meta, "defects": kinds, "defect_params": params}
    return replace(prior, rgb=np.ascontiguousarray(rgb), mask=np.ascontiguousarray(mask), filter_score=None,
                   meta=meta)  # fmt: skip


def apply_defects(
    priors: Sequence[ObjectPrior],
    config: BankDefects,
    seed: int,
    background: tuple[int, int, int] = StudioConfig.background,
) -> list[ObjectPrior]:
    """The bank with exactly ``round(config.share * len(priors))`` defective priors.

    Args:
        priors: clean priors (their arrays are only read).
        config: the share and strengths.
        seed: the streams' seed (see the module docstring).
        background: colour padded around a crop by ``background_bleed`` and
            ``wrong_scale`` (the studio's background by default).

    Returns:
        New priors in the same order; clean ones share the input arrays and get
        ``meta["defects"] = []``, defective ones come from :func:`defect_prior`.
    """
    if not isinstance(config, BankDefects):
        raise TypeError(f"config must be a BankDefects, got {type(config).__name__}")
    n = len(priors)
    k = round(config.share * n)
    chosen = set(child_rng(seed, "bank_defects", "order").permutation(n)[:k].tolist())
    return [
        defect_prior(p, config, seed, i, background)
        if i in chosen
        else replace(p, meta={**p.meta, "defects": []})
        for i, p in enumerate(priors)
    ]
