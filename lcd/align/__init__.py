"""Live-to-reference registration with classic OpenCV methods.

The paper pre-aligns every live image to its reference image (with PDC-Net);
this module does it with keypoints, ECC or dense optical flow:

- ``"homography"``: ORB keypoints, Lowe's ratio test and a USAC (RANSAC-family)
  homography with a fixed sampling seed, gated on the inlier count and ratio
  and on a sanity check of the warp (corner shifts, area change, convexity).
  Falls back to ECC, then to the identity.
- ``"ecc"``: ``cv2.findTransformECC`` (affine or homography motion), coarse to
  fine over a small pyramid, gated on its correlation and the same sanity
  check. Falls back to the identity.
- ``"flow"``: the ``"homography"`` chain, then a dense DIS optical flow
  refinement. Beware that dense flow may partly explain away a new object.
- ``"none"``: the live image as it is.

Every candidate warp must also lower the photometric residual (mean absolute
difference over the pixels it covers) below that of no warp at all, so new
objects or poorly spread matches never pull an already aligned pair.

``Alignment.method`` says what actually produced the result (``"homography"``,
``"ecc"``, ``"flow"``, ``"identity"`` after every fallback failed, or
``"none"``), and ``Alignment.notes`` why earlier stages were rejected. Small
images (64x48) are upsampled for keypoint detection and the keypoint
homography is polished by a full-resolution ECC; where keypoints still fail,
ECC or the identity takes over.

Homographies map live pixel coordinates to reference pixel coordinates
(``ref(H @ x) ~ live(x)``). Every step is deterministic: the same inputs give
the same output. ``align_round`` aligns every frame of a live round to its
reference frame and warps the ground truth along (``AlignedRound``).
"""

from lcd.align.pipeline import align, warp_mask
from lcd.align.rounds import AlignedRound, align_round
from lcd.align.types import METHODS, AlignConfig, Alignment

__all__ = ["warp_mask", "METHODS", "AlignConfig", "AlignedRound", "Alignment", "align", "align_round"]
