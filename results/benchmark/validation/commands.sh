#!/bin/bash
# Which validation setting agrees best with the test score (the benchmark issue's reward study), on the
# development seed 0 (never an evaluation seed): LCD-v2 retraining, quick preset, 5 drives, every
# generation scored on 3 validation drives, pooled and each alone. Resumes from the records that exist.
#   OUT (default runs/benchmark_validation): records in OUT/records; results/benchmark/validation/records
#   holds the committed copies. Then: python -m agents.benchmark_validation results/benchmark/validation
set -euo pipefail
OUT=${1:-runs/benchmark_validation}
export LCD_GEN1_THREADS=1  # generation 1 at one torch thread (part of its cache key)
python -m lcd.experiments.protocol "$OUT" --seeds 0 --drives 5 --validation-drives 3 --jobs 1 \
    --datasets CS-1,LR-1,CR-1,COR-1 --policies paper,anti-oracle,oracle-touch,noisy-oracle:0.5 \
    --variant 'v2=protocol=v2'
