"""Change candidates: connected components of a change map, and the features a policy observes.

After a drive, each live frame's change-probability map is thresholded and
split into 8-connected components (:func:`extract_candidates`). Each component
becomes a :class:`Candidate` with a fixed-order float32 feature vector
(``FEATURE_NAMES``, documented in ``FEATURES`` and docs/candidates.md) that an
admission policy reads to decide which candidates become training priors
(:func:`to_prior`). Ground-truth overlap (:func:`candidate_truth`) is a separate
type, for analysis and oracle policies only.

Modules: ``types`` (feature layout, Candidate, CandidateSet, CandidateTruth),
``features`` (per-component computation), ``extract`` (extraction, priors,
feature matrix), ``truth`` (ground-truth overlap).
"""

from lcd.candidates.extract import default_ring_px, extract_candidates, feature_matrix, to_prior
from lcd.candidates.truth import candidate_truth
from lcd.candidates.types import (
    FEATURE_NAMES,
    FEATURES,
    NEUTRAL_FILTER_SCORE,
    Candidate,
    CandidateSet,
    CandidateTruth,
    FeatureSpec,
    feature_index,
)

__all__ = [
    "FEATURES",
    "FEATURE_NAMES",
    "NEUTRAL_FILTER_SCORE",
    "Candidate",
    "CandidateSet",
    "CandidateTruth",
    "FeatureSpec",
    "candidate_truth",
    "default_ring_px",
    "extract_candidates",
    "feature_index",
    "feature_matrix",
    "to_prior",
]
