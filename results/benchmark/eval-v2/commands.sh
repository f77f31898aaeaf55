#!/bin/bash
# The evaluation of LCD-v2 (the lifelong protocol revised: quick preset, 5 drives) on its own evaluation
# seeds (lcd_env/benchmark.py: 921-926, 24 clusters), one cluster (room and seed) after the other, so that
# every cluster is complete on one machine (its episodes share their generation-1 weights, whose bits
# depend on the CPU kind). Two queues, one episode each at a time (one torch thread); every command
# resumes: an episode whose record exists is skipped, a stopped one resumes from its run folder.
#   OUT (default runs/benchmark_eval_v2): records in OUT/records, run folders in OUT/runs
#   results/benchmark/eval-v2/records holds the committed copies of OUT/records.
# Per cluster, on both datasets (XX-1, XX-2): paper, anti-oracle, oracle-touch, the noise floor
# (retrain_seed 1) and paper-no-filter; on XX-1 of the first 12 clusters (seeds 921-923) the noisy
# oracle at 5 levels. The clusters' generation 1 first: `make gen1-v2` (the same cache).
set -euo pipefail
OUT=${1:-runs/benchmark_eval_v2}
export LCD_GEN1_THREADS=1  # generation 1 at one torch thread (part of its cache key)
# AVX2 kernels on every x86 machine (ATen, MKL, oneDNN): the records' CPU kind. On an AVX-512 machine these
# reproduce the AVX2 machine's bits (LR-1 seed 921's generation 1: state digest f51ea49a... on both; without
# them 8599ce8a...); docs/reproducibility.md. A machine without AVX2 cannot continue this plan.
export ATEN_CPU_CAPABILITY=avx2 MKL_ENABLE_INSTRUCTIONS=AVX2 ONEDNN_MAX_CPU_ISA=AVX2
P="python -m lcd.experiments.protocol $OUT --drives 5 --jobs 1"
V2='v2=protocol=v2'
CLUSTERS=(CS:921 LR:921 CR:921 COR:921 CS:922 LR:922 CR:922 COR:922 CS:923 LR:923 CR:923 COR:923
          CS:924 LR:924 CR:924 COR:924 CS:925 LR:925 CR:925 COR:925 CS:926 LR:926 CR:926 COR:926)
cluster() {  # ROOM SEED
    $P --datasets "$1-1,$1-2" --seeds "$2" --policies paper,oracle-touch,anti-oracle --variant "$V2"
    $P --datasets "$1-1,$1-2" --seeds "$2" --policies paper --variant 'v2-salt1=protocol=v2,retrain_seed=1'
    $P --datasets "$1-1,$1-2" --seeds "$2" --policies paper-no-filter --variant "$V2"
    if (( $2 <= 923 )); then
        $P --datasets "$1-1" --seeds "$2" --variant "$V2" \
            --policies noisy-oracle:0.1,noisy-oracle:0.3,noisy-oracle:0.5,noisy-oracle:0.7,noisy-oracle:0.9
    fi
}
queue() {  # 0 or 1: every other cluster
    for ((i = $1; i < ${#CLUSTERS[@]}; i += 2)); do
        cluster "${CLUSTERS[$i]%%:*}" "${CLUSTERS[$i]##*:}"
    done
}
queue 0 &
queue 1 &
wait
