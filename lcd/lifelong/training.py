"""The retraining set of a generation, built from the knowledge base alone.

Everything a generation trains on comes from what the knowledge base holds
at that generation, so a resumed run rebuilds exactly the same set:

- pseudo-labelled pairs: each frame with admitted detections, as (reference
  frame, aligned live frame, union of the admitted masks), valid pixels from
  the stored homography;
- synthetic pairs: reference frames with pasted priors, drawn from the
  detected crops (share ``detected_share``) and from the generic bank as the
  filter last left it.

With ``LifelongConfig.rejected = "negative"``, the candidates a policy
rejected (kept as :class:`~lcd.kb.RejectedEntry`) bring their frames into the
pseudo-labelled pairs too, labelled with the admitted pixels only: a frame
whose candidates were all rejected teaches that its false alarms are not
change. With ``LifelongConfig.sampling = "balanced"`` (:func:`balanced_set`),
each batch slot draws its source (the knowledge base's own frames with
probability ``kb_share``, else a synthetic pair) and its index from uniform
numbers that depend on the generation alone, and every synthetic pair has its
own stream: two runs of one seed share their retraining noise whatever their
policies admitted (common random numbers).

With ``LifelongConfig.recent_generations`` set, only the detections of the
most recent generations feed the set, so its size and the memory of a
generation stay bounded however long the robot runs (the knowledge base itself
keeps everything).
"""

from __future__ import annotations

from collections import defaultdict

import cv2
import numpy as np

from lcd.data.pairs import PairBatch
from lcd.kb import DetectedEntry, KnowledgeBase, PriorEntry, ReferenceEntry, RejectedEntry
from lcd.lifelong.config import LifelongConfig
from lcd.priors.types import ObjectPrior
from lcd.seeding import child_rng
from lcd.synth import SynthConfig, make_sampler


def valid_from_homography(h: list[list[float]] | None, height: int, width: int) -> np.ndarray:
    """Pixels of the reference frame that a live frame warped by ``h`` covers (all, for None)."""
    if h is None:
        return np.ones((height, width), bool)
    ones = np.full((height, width), 255, np.uint8)
    covered = cv2.warpPerspective(ones, np.asarray(h, np.float64), (width, height), flags=cv2.INTER_LINEAR)
    return covered == 255


def detections_since(cfg: LifelongConfig, generation: int) -> int | None:
    """First generation whose detections generation ``generation`` learns from (None: all)."""
    w = cfg.recent_generations
    return None if w is None else max(generation - w + 1, 0)


def detected_entries(kb: KnowledgeBase, generation: int, cfg: LifelongConfig) -> list[DetectedEntry]:
    """The (admitted) detections generation ``generation`` learns from, in commit order."""
    rows = kb.entries(generation, kind="detected", source="detected", since=detections_since(cfg, generation))
    return [e for e in rows if isinstance(e, DetectedEntry)]


def rejected_entries(kb: KnowledgeBase, generation: int, cfg: LifelongConfig) -> list[RejectedEntry]:
    """The rejected candidates generation ``generation`` learns from as not-change, in commit order."""
    rows = kb.entries(generation, kind="detected", source="rejected", since=detections_since(cfg, generation))
    return [e for e in rows if isinstance(e, RejectedEntry)]


def generic_priors(kb: KnowledgeBase, generation: int) -> tuple[list[ObjectPrior], np.ndarray]:
    """The generic bank as the latest verdict up to ``generation`` left it: (kept priors, all scores).

    Generation 1 holds the unfiltered bank (``kept`` None); a generation whose
    policy filtered it holds the bank again with scores and ``kept``. Only that
    latest generation's priors are read.
    """
    held = [i.generation for i in kb.generations() if i.generation <= generation and i.counts.get("prior")]
    if not held:
        return [], np.zeros(0)
    last = max(held)
    latest = [e for e in kb.entries(generation, kind="prior", since=last) if isinstance(e, PriorEntry)]
    scores = np.array([e.filter_score for e in latest if e.filter_score is not None], float)
    kept = [e.to_prior() for e in latest if e.kept is not False]
    return kept, scores


def pseudo_pairs(kb: KnowledgeBase, generation: int, cfg: LifelongConfig) -> PairBatch | None:
    """One pseudo-labelled pair per (round, frame) with admitted detections (or rejected ones, "negative")."""
    refs = {
        e.frame_id: e.rgb for e in kb.entries(generation, kind="reference") if isinstance(e, ReferenceEntry)
    }
    by_frame: dict[tuple[str, int], list[DetectedEntry]] = defaultdict(list)
    entries: list[DetectedEntry] = list(detected_entries(kb, generation, cfg))
    if cfg.rejected == "negative":
        entries += rejected_entries(kb, generation, cfg)
    for e in entries:
        by_frame[(e.round, e.frame_id)].append(e)
    if not by_frame:
        return None
    ref, live, change, valid = [], [], [], []
    for key in sorted(by_frame):
        group = by_frame[key]
        first = group[0]
        h, w = first.frame_mask.shape
        ref.append(refs[int(first.meta["reference_frame"])])
        live.append(first.frame_rgb)
        change.append(first.frame_mask)
        valid.append(valid_from_homography(first.meta.get("homography"), h, w))
    return PairBatch(np.stack(ref), np.stack(live), np.stack(change), np.stack(valid))


def synthetic_pairs(
    kb: KnowledgeBase, generation: int, cfg: LifelongConfig, synth: SynthConfig, rng: np.random.Generator
) -> PairBatch | None:
    """``cfg.synthetic_pairs`` pairs pasting detected and (kept) generic priors onto reference frames."""
    backgrounds = np.stack(
        [e.rgb for e in kb.entries(generation, kind="reference") if isinstance(e, ReferenceEntry)]
    )
    detected = [e.to_prior() for e in detected_entries(kb, generation, cfg)]
    generic, _ = generic_priors(kb, generation)
    n = cfg.synthetic_pairs
    if n == 0 or not (detected or generic):
        return None
    n_det = n if not generic else (0 if not detected else int(round(n * cfg.detected_share)))
    parts = []
    if n_det:
        parts.append(make_sampler(backgrounds, detected, synth)(rng, n_det))
    if n - n_det:
        parts.append(make_sampler(backgrounds, generic, synth)(rng, n - n_det))
    return PairBatch.concat(parts)


def retraining_set(
    kb: KnowledgeBase, generation: int, cfg: LifelongConfig, synth: SynthConfig, rng: np.random.Generator
) -> PairBatch:
    """Pseudo-labelled pairs (if enabled) and synthetic pairs of ``generation``."""
    parts = [p for p in (pseudo_pairs(kb, generation, cfg) if cfg.pseudo_pairs else None,
                         synthetic_pairs(kb, generation, cfg, synth, rng)) if p is not None]  # fmt: skip
    if not parts:
        raise ValueError(f"generation {generation}: nothing to retrain on (no detections, no priors)")
    return PairBatch.concat(parts)


def _per_pair_synthetic(
    kb: KnowledgeBase, generation: int, cfg: LifelongConfig, synth: SynthConfig, seed: int
) -> PairBatch | None:
    """``cfg.synthetic_pairs`` pairs, pair ``k`` from its own stream (source, background, prior, jitter)."""
    backgrounds = np.stack(
        [e.rgb for e in kb.entries(generation, kind="reference") if isinstance(e, ReferenceEntry)]
    )
    detected = [e.to_prior() for e in detected_entries(kb, generation, cfg)]
    generic, _ = generic_priors(kb, generation)
    if cfg.synthetic_pairs == 0 or not (detected or generic):
        return None
    samplers = [make_sampler(backgrounds, p, synth) if p else None for p in (detected, generic)]
    parts = []
    for k in range(cfg.synthetic_pairs):
        rng = child_rng(seed, "pair", k)
        use_detected = rng.random() < cfg.detected_share  # drawn whatever exists: the streams stay aligned
        sampler = samplers[0] if (use_detected and detected) or not generic else samplers[1]
        assert sampler is not None
        parts.append(sampler(rng, 1))
    return PairBatch.concat(parts)


def balanced_set(
    kb: KnowledgeBase,
    generation: int,
    cfg: LifelongConfig,
    synth: SynthConfig,
    seed: int,
    iterations: int,
    batch_size: int,
) -> tuple[PairBatch, np.ndarray]:
    """The retraining pairs and their ``(iterations, batch_size)`` batch indices, with common random numbers.

    Slot ``(t, b)`` takes a pseudo-labelled frame with probability ``kb_share``
    (when the knowledge base holds any, and synthetic pairs exist; otherwise
    whichever source exists), at index ``floor(u * n)`` of that source, where
    both uniforms come from ``seed`` alone.
    """
    pseudo = pseudo_pairs(kb, generation, cfg) if cfg.pseudo_pairs else None
    synthetic = _per_pair_synthetic(kb, generation, cfg, synth, seed)
    parts = [p for p in (pseudo, synthetic) if p is not None]
    if not parts:
        raise ValueError(f"generation {generation}: nothing to retrain on (no detections, no priors)")
    n_p, n_s = (0 if p is None else len(p) for p in (pseudo, synthetic))
    u = child_rng(seed, "slots").random((iterations, batch_size, 2))
    from_pseudo = (u[..., 0] < cfg.kb_share) if n_p and n_s else np.full(u.shape[:2], n_p > 0)
    index = np.where(
        from_pseudo,
        np.minimum((u[..., 1] * n_p).astype(np.int64), max(n_p - 1, 0)),
        n_p + np.minimum((u[..., 1] * n_s).astype(np.int64), max(n_s - 1, 0)),
    )
    return PairBatch.concat(parts), index.astype(np.int64)


def kb_counts(kb: KnowledgeBase, cfg: LifelongConfig, generation: int | None = None) -> dict[str, int]:
    """Entries by kind up to ``generation`` (default: all): reference, prior, detected (admitted), and
    rejected when the run keeps rejected candidates (``cfg.rejected == "negative"``)."""
    counts = {k: kb.count(generation, k) for k in ("reference", "prior")}
    counts["detected"] = kb.count(generation, "detected", source="detected")
    if cfg.rejected == "negative":
        counts["rejected"] = kb.count(generation, "detected", source="rejected")
    return counts
