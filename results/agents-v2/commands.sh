#!/bin/bash
# The learned agents of LCD-v2 (agents/models/*-v2, made by `make learned-agents` on the development seeds
# 0 and 1) on the benchmark's evaluation seeds (lcd_env/benchmark.py: 921-926, 24 clusters), one cluster
# (room and seed) after the other, each cluster's generation 1 the one results/benchmark/eval-v2 trained
# into runs/cache (same cache key: one torch thread), so every cluster must run on that CPU kind
# (results/benchmark/eval-v2/PROVENANCE.md). Beside them the paper's policy, played again here so that its
# admissions are counted against ground truth (the protocol records do not count them); the other controls
# (oracle-touch, anti-oracle, the noise floor) are imported from results/benchmark/eval-v2's records.
#   OUT (default runs/agents_eval_v2): lcd compare's episodes/; results/agents-v2/eval holds their copies.
# Every command resumes: an episode whose record exists (with the same provenance) is not run again.
set -euo pipefail
OUT=${1:-runs/agents_eval_v2}
export LCD_GEN1_THREADS=1
# the AVX2 kernels, as results/benchmark/eval-v2/commands.sh (its records' CPU kind, on any x86 machine with AVX2)
export ATEN_CPU_CAPABILITY=avx2 MKL_ENABLE_INSTRUCTIONS=AVX2 ONEDNN_MAX_CPU_ISA=AVX2
M=agents/models
AGENTS=paper,$M/imitation-v2,$M/reinforce-v2,$M/dvrl-v2,$M/ppo-v2
for seed in 921 922 923 924 925 926; do
    for room in CS LR CR COR; do
        lcd --threads 1 compare --protocol v2 --preset quick --datasets "$room-1,$room-2" --seeds "$seed" \
            --agents "$AGENTS" --backend pool --workers 2 --episode-threads 1 --cache runs/cache --out "$OUT" --quiet
    done
done
# The report (from committed records; runs nothing):
#   cp -r $OUT/episodes results/agents-v2/eval/
#   python -m agents.evaluation.imported results/benchmark/eval-v2 results/agents-v2/controls --env-id LCD-v2 \
#       --agent oracle-touch=v2:oracle-touch --agent anti-oracle=v2:anti-oracle --agent noise-floor=v2-salt1:paper
#   python -m agents.evaluation.report results/agents-v2/eval results/agents-v2/controls --control oracle-touch \
#       --to results/agents-v2/report
