"""Change candidates: connected components of a change map, and the features a policy observes.

After a drive, each live frame's change-probability map is thresholded and
split into 8-connected components (:func:`extract_candidates`). Each component
becomes a :class:`Candidate` with a fixed-order float32 feature vector
(``FEATURE_NAMES``, documented in ``FEATURES`` and docs/candidates.md) that an
admission policy reads to decide which candidates become training priors
(:func:`to_prior`). Ground-truth overlap (:func:`candidate_truth`) is a separate
type, for analysis and oracle policies only.

Features, in order (name: meaning [range]; details and formulas in
docs/candidates.md, bounds in ``FEATURES``):

- geometry: ``area_px`` pixels [1, H*W]; ``area_frac`` of the image [0, 1];
  ``bbox_x``, ``bbox_y``, ``bbox_w``, ``bbox_h`` bbox over W or H [0, 1];
  ``centroid_x``, ``centroid_y`` pixel-centre centroid over W or H [0, 1];
  ``aspect_ratio`` bbox w / h [1/H, W]; ``fill_ratio`` area / bbox area [0, 1];
  ``border_dist`` bbox gap to the image edge over (min(H, W) - 1) / 2 [0, 1].
- probability: ``prob_mean``, ``prob_max`` [0, 1]; ``prob_std`` [0, 0.5].
- filter: ``filter_score`` realism score, 0.5 without a scorer [0, 1];
  ``has_filter_score`` {0, 1}.
- alignment: ``residual_global``, ``residual_component``, ``residual_ring``
  residual / 255 for the frame, the mask and its ring [0, 1]; ``has_residual``,
  ``has_residual_map`` {0, 1}; ``invalid_ring_frac`` ring pixels outside the
  warp [0, 1].
- structure (Sobel magnitude / 4 over the bbox grown by the ring width):
  ``edge_live``, ``edge_ref`` [0, 1]; ``edge_diff`` live - ref [-1, 1];
  ``edge_change`` mean |live - ref| magnitude [0, 1]; ``grad_corr`` gradient
  field correlation [-1, 1].
- colour: ``ref_contrast`` mean |live - ref| / 255 in the mask [0, 1];
  ``ring_contrast``, ``ring_contrast_ref`` mask against ring in live and in
  ref [0, 1]; ``log_brightness`` log2 grey ratio live / ref [-8, 8];
  ``ratio_std`` std of the per-pixel log2 ratio [0, 8]; ``gain_residual``
  what a least-squares gain leaves / 255 [0, 1]; ``chroma_change``
  chromaticity change [0, 1].
- frame: ``n_components`` components in the frame [1, H*W];
  ``frame_change_frac`` valid pixels above the threshold [0, 1].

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
