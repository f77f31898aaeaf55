"""The lifelong benchmark's fixed choices: each id's seeds, picked once, and the declared primary score.

Evaluation seeds were picked once per benchmark id, before any episode of
that id ran; nothing is developed or tuned on them (development uses
``DEVELOPMENT_SEEDS``), and nothing is trained on the seeds of any id
(``EVALUATION_SEEDS`` is their union). ``LCD-v2`` has seeds of its own: its
settings were decided on development seeds after ``LCD-v1``'s evaluation had
been read, so that evaluation's seeds cannot judge it. The primary score was
declared with ``LCD-v1``'s seeds, before they ran, and ``LCD-v2`` keeps it:
the final detector's pixel average precision on the test drive
(threshold-free, so it ranks how well the detector orders pixels, not how it
is calibrated at 0.5), with the paper's F at the fixed threshold reported
beside it. docs/benchmark.md gives the reasons and the measurements.
"""

from __future__ import annotations

BENCHMARK_SEEDS: dict[str, tuple[int, ...]] = {
    "LCD-v1": (911, 912, 913),
    "LCD-v2": (921, 922, 923, 924, 925, 926),
}
"""Each benchmark id's evaluation seeds (x the four workspace kinds: its clusters)."""
EVALUATION_SEEDS: tuple[int, ...] = tuple(sorted({s for seeds in BENCHMARK_SEEDS.values() for s in seeds}))
"""Every benchmark id's evaluation seeds: nothing is trained or tuned on any of them."""
DEVELOPMENT_SEEDS: tuple[int, ...] = (0, 1, 2)
PRIMARY_SCORE = "average_precision"  # of the test drive, in the records' "test" scores
SECONDARY_SCORE = "f_score"  # the paper's F at the fixed threshold
