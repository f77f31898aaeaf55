"""What the knowledge base holds: three kinds of entries, each with its provenance.

- :class:`ReferenceEntry` (kind ``"reference"``): a reference frame, the
  background that synthesis pastes priors on.
- :class:`PriorEntry` (kind ``"prior"``): a generic object prior (source
  ``"generic"`` or ``"coco"``) and what the object prior filter said of it.
- :class:`DetectedEntry` (kind ``"detected"``): an object the detector found on
  a live frame: the frame and its predicted mask, the object crop, and who
  admitted it.
- :class:`RejectedEntry` (kind ``"detected"``, source ``"rejected"``): a
  candidate the policy rejected, kept so that retraining can learn it as
  not-change (``LifelongConfig.rejected = "negative"``); its ``frame_mask`` is
  the union of the admitted candidates of its frame (possibly empty).

Entries are frozen. ``generation`` and ``entry_id`` are ``None`` on an entry
that is about to be committed and filled in on every entry read back from a
knowledge base. Dict fields (``meta``, ``features``) must be JSON-native (str
keys; str, int, float, bool, None, list and dict values; finite floats) so
that they read back equal. Entries compare by identity; use
:func:`entries_equal` to compare contents.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:  # importing lcd.priors pulls in torch; the knowledge base does not need it
    from lcd.data.types import Frame
    from lcd.priors.types import ObjectPrior

__all__ = [
    "KINDS",
    "PRIOR_SOURCES",
    "DetectedEntry",
    "Entry",
    "PriorEntry",
    "ReferenceEntry",
    "RejectedEntry",
    "entries_equal",
]

KINDS = ("reference", "prior", "detected")
PRIOR_SOURCES = ("generic", "coco")  # sources of a PriorEntry; a DetectedEntry's source is "detected"
DETECTED_SOURCES = ("detected", "rejected")  # sources of kind "detected": admitted, rejected


# -- validation helpers --------------------------------------------------------------
def _check_rgb(owner: str, name: str, arr: Any) -> None:
    if not isinstance(arr, np.ndarray) or arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        got = f"{arr.shape} {arr.dtype}" if isinstance(arr, np.ndarray) else type(arr).__name__
        raise ValueError(f"{owner}.{name} must be an (h, w, 3) uint8 array, got {got}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"{owner}.{name} is empty ({arr.shape})")


def _check_mask(owner: str, name: str, arr: Any, shape: tuple[int, ...]) -> None:
    if not isinstance(arr, np.ndarray) or arr.shape != shape or arr.dtype != np.bool_:
        got = f"{arr.shape} {arr.dtype}" if isinstance(arr, np.ndarray) else type(arr).__name__
        raise ValueError(f"{owner}.{name} must be a {shape} bool array, got {got}")


def _check_int(owner: str, name: str, value: Any, minimum: int = 0) -> None:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"{owner}.{name} must be an int >= {minimum}, got {value!r}")


def _check_str(owner: str, name: str, value: Any) -> None:
    if not isinstance(value, str) or not value:
        raise ValueError(f"{owner}.{name} must be a non-empty str, got {value!r}")


def _check_unit(owner: str, name: str, value: Any, optional: bool) -> None:
    if value is None and optional:
        return
    ok = isinstance(value, (float, int)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or not 0.0 <= value <= 1.0:
        raise ValueError(f"{owner}.{name} must be a finite number in [0, 1], got {value!r}")


def _check_json(owner: str, name: str, value: Any, optional: bool = False) -> None:
    if value is None and optional:
        return
    if not isinstance(value, dict):
        raise ValueError(f"{owner}.{name} must be a dict, got {type(value).__name__}")
    try:
        back = json.loads(json.dumps(value, allow_nan=False, sort_keys=True))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}.{name} is not JSON-serialisable: {exc}") from None
    if back != value:
        raise ValueError(
            f"{owner}.{name} does not survive a JSON round trip (tuples, non-str keys or numpy "
            f"scalars?): {value!r} reads back as {back!r}"
        )


def _as_float(entry: Any, name: str) -> None:
    """Store an int or numpy number as a Python float, so that it reads back with the same type."""
    value = getattr(entry, name)
    if value is not None:
        object.__setattr__(entry, name, float(value))


def _check_committed(owner: str, generation: Any, entry_id: Any) -> None:
    if generation is not None:
        _check_int(owner, "generation", generation)
    if entry_id is not None:
        _check_int(owner, "entry_id", entry_id, minimum=1)


# -- entries ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, kw_only=True)
class ReferenceEntry:
    """A reference frame (a background prior) with the drive it comes from."""

    rgb: np.ndarray  # (H, W, 3) uint8
    round: str  # name of the reference round, e.g. "reference"
    frame_id: int  # index of the frame in its round
    meta: dict[str, Any] = field(default_factory=dict)  # JSON-native: pose, intrinsics ...
    generation: int | None = None  # set when read back
    entry_id: int | None = None  # set when read back

    kind: ClassVar[str] = "reference"
    source: ClassVar[str] = "reference"

    def __post_init__(self) -> None:
        _check_rgb("ReferenceEntry", "rgb", self.rgb)
        _check_str("ReferenceEntry", "round", self.round)
        _check_int("ReferenceEntry", "frame_id", self.frame_id)
        object.__setattr__(self, "frame_id", int(self.frame_id))
        _check_json("ReferenceEntry", "meta", self.meta)
        _check_committed("ReferenceEntry", self.generation, self.entry_id)

    @classmethod
    def from_frame(cls, frame: Frame, round_name: str) -> ReferenceEntry:
        """The entry for ``frame`` of round ``round_name``; its pose and intrinsics go into ``meta``."""
        meta = {"pose": frame.pose.astype(float).tolist(), "intrinsics": frame.intrinsics.to_dict()}
        return cls(rgb=frame.rgb, round=round_name, frame_id=int(frame.index), meta=meta)

    def to_array(self) -> np.ndarray:
        """The frame as a plain (H, W, 3) uint8 RGB array."""
        return self.rgb


@dataclass(frozen=True, eq=False, kw_only=True)
class PriorEntry:
    """A generic object prior and the object prior filter's verdict on it."""

    rgb: np.ndarray  # (h, w, 3) uint8 crop
    mask: np.ndarray  # (h, w) bool, at least one pixel
    category: str
    source: str  # one of PRIOR_SOURCES
    filter_score: float | None = None  # probability of "realistic"; None when not scored
    kept: bool | None = None  # whether the filter kept it; None when not filtered
    meta: dict[str, Any] = field(default_factory=dict)  # JSON-native provenance (image id ...)
    generation: int | None = None
    entry_id: int | None = None

    kind: ClassVar[str] = "prior"

    def __post_init__(self) -> None:
        _check_rgb("PriorEntry", "rgb", self.rgb)
        _check_mask("PriorEntry", "mask", self.mask, self.rgb.shape[:2])
        if not self.mask.any():
            raise ValueError("PriorEntry.mask is empty: a prior must cover at least one pixel")
        _check_str("PriorEntry", "category", self.category)
        if self.source not in PRIOR_SOURCES:
            raise ValueError(f"PriorEntry.source must be one of {PRIOR_SOURCES}, got {self.source!r}")
        _check_unit("PriorEntry", "filter_score", self.filter_score, optional=True)
        _as_float(self, "filter_score")
        if self.kept is not None and not isinstance(self.kept, bool):
            raise ValueError(f"PriorEntry.kept must be a bool or None, got {self.kept!r}")
        _check_json("PriorEntry", "meta", self.meta)
        _check_committed("PriorEntry", self.generation, self.entry_id)

    @classmethod
    def from_prior(cls, prior: ObjectPrior, kept: bool | None = None) -> PriorEntry:
        """The entry for a generic or COCO ``prior``; ``kept`` is the filter's decision."""
        return cls(
            rgb=prior.rgb,
            mask=prior.mask,
            category=prior.category,
            source=prior.source,
            filter_score=prior.filter_score,
            kept=kept,
            meta=dict(prior.meta),
        )

    def to_prior(self) -> ObjectPrior:
        """The :class:`~lcd.priors.types.ObjectPrior` (its ``meta`` is this entry's ``meta``)."""
        from lcd.priors.types import ObjectPrior

        return ObjectPrior(
            self.rgb, self.mask, self.category, self.source, self.filter_score, dict(self.meta)
        )


@dataclass(frozen=True, eq=False, kw_only=True)
class DetectedEntry:
    """An object found by the detector on a live frame, with how it got into the knowledge base."""

    rgb: np.ndarray  # (h, w, 3) uint8 object crop
    mask: np.ndarray  # (h, w) bool object pixels in the crop
    frame_rgb: np.ndarray  # (H, W, 3) uint8 the live frame
    frame_mask: np.ndarray  # (H, W) bool the detector's predicted change mask on the frame
    round: str  # the live round's name
    frame_id: int  # index of the frame in its round
    confidence: float  # detector confidence of the candidate, in [0, 1]
    policy: str  # name of the admission policy that admitted it
    category: str = "unknown"
    filter_score: float | None = None  # object prior filter's probability of "realistic"
    bbox: tuple[int, int, int, int] | None = None  # (x, y, w, h) pixels of the crop in the frame
    features: dict[str, Any] | None = None  # JSON-native candidate features
    meta: dict[str, Any] = field(default_factory=dict)
    generation: int | None = None
    entry_id: int | None = None

    kind: ClassVar[str] = "detected"
    source: ClassVar[str] = "detected"

    def __post_init__(self) -> None:
        owner = "DetectedEntry"
        _check_rgb(owner, "rgb", self.rgb)
        _check_mask(owner, "mask", self.mask, self.rgb.shape[:2])
        if not self.mask.any():
            raise ValueError("DetectedEntry.mask is empty: a prior must cover at least one pixel")
        _check_rgb(owner, "frame_rgb", self.frame_rgb)
        _check_mask(owner, "frame_mask", self.frame_mask, self.frame_rgb.shape[:2])
        _check_str(owner, "round", self.round)
        _check_int(owner, "frame_id", self.frame_id)
        _check_unit(owner, "confidence", self.confidence, optional=False)
        _check_str(owner, "policy", self.policy)
        _check_str(owner, "category", self.category)
        _check_unit(owner, "filter_score", self.filter_score, optional=True)
        if self.bbox is not None:
            self._check_bbox()
            object.__setattr__(self, "bbox", tuple(int(v) for v in self.bbox))
        object.__setattr__(self, "frame_id", int(self.frame_id))
        _as_float(self, "confidence")
        _as_float(self, "filter_score")
        _check_json(owner, "features", self.features, optional=True)
        _check_json(owner, "meta", self.meta)
        _check_committed(owner, self.generation, self.entry_id)

    def _check_bbox(self) -> None:
        bbox = self.bbox
        if not isinstance(bbox, tuple) or len(bbox) != 4:
            raise ValueError(f"DetectedEntry.bbox must be a tuple (x, y, w, h), got {bbox!r}")
        for name, v in zip("xywh", bbox):
            _check_int("DetectedEntry", f"bbox.{name}", v)
        x, y, w, h = bbox
        height, width = self.frame_rgb.shape[:2]
        if (h, w) != self.rgb.shape[:2] or x + w > width or y + h > height:
            raise ValueError(
                f"DetectedEntry.bbox {bbox} must have the crop's size {self.rgb.shape[1]}x{self.rgb.shape[0]} "
                f"and lie inside the {width}x{height} frame"
            )

    @classmethod
    def from_prior(
        cls,
        prior: ObjectPrior,
        *,
        frame_rgb: np.ndarray,
        frame_mask: np.ndarray,
        round: str,
        frame_id: int,
        confidence: float,
        policy: str,
        bbox: tuple[int, int, int, int] | None = None,
        features: dict[str, Any] | None = None,
    ) -> DetectedEntry:
        """The entry for a ``prior`` with source "detected", cut from ``frame_rgb``."""
        if prior.source != "detected":
            raise ValueError(f"a DetectedEntry needs a prior with source 'detected', got {prior.source!r}")
        return cls(
            rgb=prior.rgb,
            mask=prior.mask,
            frame_rgb=frame_rgb,
            frame_mask=frame_mask,
            round=round,
            frame_id=frame_id,
            confidence=confidence,
            policy=policy,
            category=prior.category,
            filter_score=prior.filter_score,
            bbox=bbox,
            features=features,
            meta=dict(prior.meta),
        )

    def to_prior(self) -> ObjectPrior:
        """The object crop as an ObjectPrior (source "detected"); provenance goes into its ``meta``."""
        from lcd.priors.types import ObjectPrior

        meta = dict(self.meta)
        meta.update(
            round=self.round,
            frame_id=self.frame_id,
            confidence=self.confidence,
            policy=self.policy,
            generation=self.generation,
            entry_id=self.entry_id,
        )
        if self.bbox is not None:
            meta["bbox"] = list(self.bbox)
        return ObjectPrior(self.rgb, self.mask, self.category, "detected", self.filter_score, meta)


@dataclass(frozen=True, eq=False, kw_only=True)
class RejectedEntry(DetectedEntry):
    """A candidate the policy rejected: negative evidence, never a prior to paste.

    Same fields as :class:`DetectedEntry`; ``policy`` names the policy that
    rejected it and ``frame_mask`` holds the admitted pixels of its frame.
    """

    source: ClassVar[str] = "rejected"


Entry = ReferenceEntry | PriorEntry | DetectedEntry
ENTRY_TYPES: dict[str, type[ReferenceEntry] | type[PriorEntry] | type[DetectedEntry]] = {
    "reference": ReferenceEntry,
    "prior": PriorEntry,
    "detected": DetectedEntry,
}


def entries_equal(a: Entry, b: Entry, ignore_ids: bool = False) -> bool:
    """True when ``a`` and ``b`` are of the same type with equal fields (arrays: same dtype and bytes).

    ``ignore_ids`` leaves ``generation`` and ``entry_id`` out (to compare an
    entry before commit with the one read back).
    """
    if type(a) is not type(b):
        return False
    for f in fields(a):
        if ignore_ids and f.name in ("generation", "entry_id"):
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not (isinstance(x, np.ndarray) and isinstance(y, np.ndarray)):
                return False
            if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
                return False
        elif x != y or type(x) is not type(y):
            return False
    return True
