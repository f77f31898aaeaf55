"""Observation and action encoding of LCD-v0: fixed-size float32 arrays from a drive's candidates.

Candidate features (``lcd.candidates.FEATURES``) are mapped into [-1, 1]:
features with finite bounds ``[lo, hi]`` are clipped to them and divided by
``max(|lo|, |hi|)`` when that exceeds 1; the three unbounded ones are put on a
log scale (``area_px`` and ``n_components``: ``log1p(x) / log1p(H * W)``;
``aspect_ratio``: ``log2(x) / log2(max(H, W))``), clipped to [-1, 1].

The global state vector (``STATE_NAMES``) is in [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import cast

import numpy as np
from gymnasium import spaces

from lcd.candidates import FEATURES, Candidate, feature_index, feature_matrix

N_FEATURES = len(FEATURES)
LOG_FEATURES = ("area_px", "n_components")  # log1p(x) / log1p(H * W)
ASPECT_FEATURE = "aspect_ratio"  # log2(x) / log2(max(H, W))
KB_LOG_SCALE = math.log1p(1e6)  # knowledge-base counts: log1p(n) / log1p(1e6)

STATE_NAMES: tuple[str, ...] = (
    "progress",  # drives learnt from / drives in the episode
    "generation",  # detector generation / (max rounds + 1)
    "last_val_f",  # validation F-score (fraction) of the current detector
    "log_kb_reference",  # knowledge-base reference frames, log1p(n) / log1p(1e6)
    "log_kb_prior",  # generic priors with the filter's verdict, same scale
    "log_kb_detected",  # admitted detections so far, same scale
    "candidates_frac",  # valid candidate slots / max_candidates
    "truncated_frac",  # candidates beyond max_candidates / all candidates of the drive
    "confidence_mean",  # mean change probability of the valid candidates
    "has_filter",  # 1 once the generic bank has been filtered
    "filter_mean",  # mean filter score of the generic bank (0 before filtering)
    "filter_std",  # std of those scores
    "filter_kept_frac",  # share of the bank at or above the filter threshold
)
"""Entries of the ``state`` observation, in order (all in [0, 1])."""


def _scales() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo = np.array([f.low for f in FEATURES], np.float64)
    hi = np.array([f.high for f in FEATURES], np.float64)
    names = [f.name for f in FEATURES]
    special = {*LOG_FEATURES, ASPECT_FEATURE}
    unbounded = {n for n, a, b in zip(names, lo, hi) if not (np.isfinite(a) and np.isfinite(b))}
    if unbounded != special:  # a new unbounded feature needs an explicit encoding here
        raise RuntimeError(
            f"unbounded candidate features {sorted(unbounded)} != encoded ones {sorted(special)}"
        )
    scale = np.ones(len(names))
    for i, n in enumerate(names):
        if n not in special:
            scale[i] = max(1.0, abs(lo[i]), abs(hi[i]))
    return lo, hi, scale


_LO, _HI, _SCALE = _scales()
_LOG_IDX = [i for i, f in enumerate(FEATURES) if f.name in LOG_FEATURES]
_ASPECT_IDX = feature_index(ASPECT_FEATURE)
_PROB_MEAN_IDX = feature_index("prob_mean")


def make_spaces(max_candidates: int) -> tuple[spaces.Dict, spaces.MultiBinary]:
    """(observation space, action space) of an LCD env with ``max_candidates`` slots."""
    k = max_candidates
    observation = spaces.Dict(
        {
            "candidates": spaces.Box(-1.0, 1.0, (k, N_FEATURES), np.float32),
            "valid": spaces.Box(0.0, 1.0, (k,), np.float32),
            "state": spaces.Box(0.0, 1.0, (len(STATE_NAMES),), np.float32),
        }
    )
    return observation, spaces.MultiBinary(k + 1)


def env_spaces(max_candidates: int) -> tuple[spaces.Space[dict[str, np.ndarray]], spaces.MultiBinary]:
    """:func:`make_spaces` typed for ``gym.Env[dict[str, np.ndarray], np.ndarray]`` (the same objects)."""
    observation, action = make_spaces(max_candidates)
    # gymnasium types a Dict space's elements as dict[str, Space]; those of a Dict of Boxes are arrays
    return cast("spaces.Space[dict[str, np.ndarray]]", observation), action


def encode_features(raw: np.ndarray, height: int, width: int) -> np.ndarray:
    """(N, F) raw candidate features -> (N, F) float32 in [-1, 1] (see the module docstring)."""
    x = np.asarray(raw, np.float64)
    if x.ndim != 2 or x.shape[1] != N_FEATURES:
        raise ValueError(f"features must be (N, {N_FEATURES}), got {x.shape}")
    out = np.clip(x, _LO, _HI) / _SCALE
    log_hw = math.log1p(height * width)
    out[:, _LOG_IDX] = np.log1p(np.maximum(x[:, _LOG_IDX], 0.0)) / log_hw
    out[:, _ASPECT_IDX] = np.log2(np.maximum(x[:, _ASPECT_IDX], 1e-9)) / math.log2(max(height, width))
    return np.clip(np.nan_to_num(out, nan=0.0), -1.0, 1.0).astype(np.float32)


def select_slots(candidates: Sequence[Candidate], max_candidates: int) -> np.ndarray:
    """Indices of the candidates that get a slot: all, or the ``max_candidates`` most confident.

    Ties break by index; the chosen indices are returned in ascending (frame) order.
    """
    n = len(candidates)
    if n <= max_candidates:
        return np.arange(n, dtype=np.int64)
    conf = np.array([c.confidence for c in candidates])
    order = np.lexsort((np.arange(n), -conf))  # most confident first, then by index
    return np.sort(order[:max_candidates]).astype(np.int64)


def candidate_block(
    candidates: Sequence[Candidate], slots: np.ndarray, max_candidates: int, height: int, width: int
) -> tuple[np.ndarray, np.ndarray]:
    """(features (K, F), valid (K,)) float32 for the candidates in ``slots``, zero-padded to K."""
    feats = np.zeros((max_candidates, N_FEATURES), np.float32)
    valid = np.zeros(max_candidates, np.float32)
    if len(slots):
        feats[: len(slots)] = encode_features(feature_matrix([candidates[i] for i in slots]), height, width)
        valid[: len(slots)] = 1.0
    return feats, valid


def state_vector(
    *,
    progress: float,
    generation: int,
    max_generation: int,
    last_val_f: float,
    kb_counts: dict[str, int],
    n_valid: int,
    n_truncated: int,
    n_candidates: int,
    max_candidates: int,
    confidences: np.ndarray,
    filter_scores: np.ndarray,
    filter_threshold: float,
) -> np.ndarray:
    """The ``state`` observation (``STATE_NAMES`` order), float32 in [0, 1]."""
    scores = np.asarray(filter_scores, np.float64)
    has = scores.size > 0

    def log_kb(kind: str) -> float:
        return math.log1p(kb_counts.get(kind, 0)) / KB_LOG_SCALE

    values = [
        progress,
        generation / max_generation,
        last_val_f,
        log_kb("reference"),
        log_kb("prior"),
        log_kb("detected"),
        n_valid / max_candidates,
        n_truncated / n_candidates if n_candidates else 0.0,
        float(np.mean(confidences)) if len(confidences) else 0.0,
        float(has),
        float(scores.mean()) if has else 0.0,
        float(scores.std()) if has else 0.0,
        float(np.mean(scores >= filter_threshold)) if has else 0.0,
    ]
    return np.clip(np.array(values, np.float32), 0.0, 1.0)


def decode_action(action: object, n_bits: int, space_repr: str) -> np.ndarray:
    """A MultiBinary(n_bits) action as a bool array; a ``ValueError`` naming the space otherwise.

    Accepted: any array-like of bool, integer or float dtype and shape ``(n_bits,)``
    whose entries are exactly 0 or 1 (stable-baselines3 sends float 0.0 / 1.0).
    """
    try:
        a = np.asarray(action)
    except Exception as exc:  # ragged lists and the like
        raise ValueError(f"action must be a 0/1 array for {space_repr}, got {action!r}: {exc}") from None
    if a.dtype.kind not in "biuf":
        raise ValueError(f"action must have a bool, int or float dtype for {space_repr}, got dtype {a.dtype}")
    if a.shape != (n_bits,):
        raise ValueError(f"action must have shape ({n_bits},) for {space_repr}, got shape {a.shape}")
    ok = (a == 0) | (a == 1)
    if not ok.all():
        bad = np.flatnonzero(~ok)
        raise ValueError(
            f"action entries must be 0 or 1 for {space_repr}; entries {bad[:8].tolist()} are {a[bad[:8]].tolist()}"
        )
    return a.astype(bool)


def confidence_column(block: np.ndarray) -> np.ndarray:
    """The (encoded) ``prob_mean`` column of a candidate block: the detector's confidence."""
    return block[:, _PROB_MEAN_IDX]
