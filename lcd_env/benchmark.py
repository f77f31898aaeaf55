"""The lifelong benchmark's fixed choices (``LCD-v1``): seeds picked once and the declared primary score.

Evaluation seeds were picked once, before any episode of the benchmark ran;
nothing is developed or tuned on them (development uses ``DEVELOPMENT_SEEDS``).
The primary score was declared with them, before they ran: the final
detector's pixel average precision on the test drive (threshold-free, so it
ranks how well the detector orders pixels, not how it is calibrated at 0.5),
with the paper's F at the fixed threshold reported beside it. docs/benchmark.md
gives the reasons and the measurements.
"""

from __future__ import annotations

EVALUATION_SEEDS: tuple[int, ...] = (911, 912, 913)
DEVELOPMENT_SEEDS: tuple[int, ...] = (0, 1, 2)
PRIMARY_SCORE = "average_precision"  # of the test drive, in the records' "test" scores
SECONDARY_SCORE = "f_score"  # the paper's F at the fixed threshold
