#!/bin/bash
# The lifelong benchmark's evaluation (LCD-v1 retraining, quick preset, 5 drives) on the evaluation
# seeds of lcd_env/benchmark.py (911-913), one cluster (room and seed) after the other, so that every
# cluster is complete on one machine: a cluster's episodes must share their generation-1 weights, and
# weights trained on another CPU kind differ in their bits (an AVX2 machine's from an AVX-512 one's).
# Two queues, one episode each at a time (one torch thread): the clusters alternate between them.
# Every command resumes: an episode whose record exists is skipped.
#   OUT (default runs/benchmark_eval_avx2): records in OUT/records, run folders in OUT/runs
#   results/benchmark/eval-avx2/records holds the committed copies of OUT/records.
# Per cluster (13 episodes): on XX-1 paper, anti-oracle, oracle-touch, oracle, the noise floor
# (retrain_seed 1), paper-no-filter and the noisy oracle at 5 levels; on XX-2 paper and paper-no-filter.
set -euo pipefail
OUT=${1:-runs/benchmark_eval_avx2}
export LCD_GEN1_THREADS=1  # generation 1 at one torch thread (part of its cache key)
P="python -m lcd.experiments.protocol $OUT --drives 5 --jobs 1"
V1='v1=protocol=v1'
CLUSTERS=(CS:911 LR:911 CR:911 COR:911 CS:912 LR:912 CR:912 COR:912 CS:913 LR:913 CR:913 COR:913)
cluster() {  # ROOM SEED
    $P --datasets "$1-1" --seeds "$2" --policies paper,anti-oracle,oracle-touch,oracle --variant "$V1"
    $P --datasets "$1-1" --seeds "$2" --policies paper --variant 'v1-salt1=protocol=v1,retrain_seed=1'
    $P --datasets "$1-1,$1-2" --seeds "$2" --policies paper,paper-no-filter --variant "$V1"
    $P --datasets "$1-1" --seeds "$2" --variant "$V1" \
        --policies noisy-oracle:0.1,noisy-oracle:0.3,noisy-oracle:0.5,noisy-oracle:0.7,noisy-oracle:0.9
}
queue() {  # 0 or 1: every other cluster
    for ((i = $1; i < ${#CLUSTERS[@]}; i += 2)); do
        cluster "${CLUSTERS[$i]%%:*}" "${CLUSTERS[$i]##*:}"
    done
}
queue 0 &
queue 1 &
wait
