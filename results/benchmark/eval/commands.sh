#!/bin/bash
# The lifelong benchmark's evaluation (LCD-v1 retraining, quick preset, 5 drives) on the
# evaluation seeds of lcd_env/benchmark.py, in the order its results are needed.
# Every command resumes: an episode whose record exists is skipped.
#   OUT (default runs/benchmark_eval): records in OUT/records, run folders in OUT/runs
#   results/benchmark/eval/records holds the committed copies of OUT/records.
set -euo pipefail
OUT=${1:-runs/benchmark_eval}
SEEDS=911,912,913
export LCD_GEN1_THREADS=1  # generation 1 at one torch thread (part of its cache key)
P="python -m lcd.experiments.protocol $OUT --seeds $SEEDS --drives 5 --jobs 2"
V1='v1=protocol=v1'
ALL=CS-1,CS-2,LR-1,LR-2,CR-1,CR-2,COR-1,COR-2
FIRST=CS-1,LR-1,CR-1,COR-1
SECOND=CS-2,LR-2,CR-2,COR-2
# 1. discrimination and headroom, one dataset per room (12 clusters)
$P --datasets $FIRST --policies paper,anti-oracle,oracle-touch --variant "$V1"
# 2. the noise floor (the paper's policy with other retraining noise) and the plain oracle
$P --datasets $FIRST --policies paper --variant 'v1-salt1=protocol=v1,retrain_seed=1'
$P --datasets $FIRST --policies oracle --variant "$V1"
# 3. the filter: the paper's policy on the rooms' other dataset, then without the filter over the 8 datasets
$P --datasets $SECOND --policies paper --variant "$V1"
$P --datasets $ALL --policies paper-no-filter --variant "$V1"
# 4. dose-response: the oracle with a share of its bits flipped
$P --datasets $FIRST --policies noisy-oracle:0.1,noisy-oracle:0.3,noisy-oracle:0.5,noisy-oracle:0.7,noisy-oracle:0.9 --variant "$V1"
# 5. (beyond the issue's bars) the controls and the noise floor on the rooms' other dataset
$P --datasets $SECOND --policies anti-oracle,oracle-touch,oracle --variant "$V1"
$P --datasets $SECOND --policies paper --variant 'v1-salt1=protocol=v1,retrain_seed=1'
