#!/bin/bash
# The learned agents of LCD-v2 (agents/models/*-v2, made by `make learned-agents` on the development seeds
# 0 and 1) on the benchmark's evaluation seeds (lcd_env/benchmark.py: 921-926, 24 clusters), one cluster
# (room and seed) after the other, so that every cluster runs whole on one machine (its episodes are paired
# on it: agents.evaluation.report refuses a cluster whose records name two machines). Beside them the
# paper's policy and the ground-truth control oracle-touch, played here: results/benchmark/eval-v2's own
# episodes of them ran on other machines for some clusters (results/benchmark/eval-v2/PROVENANCE.md), and
# a machine's episodes are not paired with another's (docs/benchmark.md#machines).
#   OUT (default runs/agents_eval_v2): lcd compare's episodes/; results/agents-v2/eval holds their copies.
# Every command resumes: an episode whose record exists (with the same provenance) is not run again.
set -euo pipefail
OUT=${1:-runs/agents_eval_v2}
export LCD_GEN1_THREADS=1
# torch held at AVX2 kernels, as in results/benchmark/eval-v2/commands.sh (a room's generation 1 is then the same
# on AVX2 and AVX-512 machines, and so is the cache)
export ATEN_CPU_CAPABILITY=avx2 MKL_ENABLE_INSTRUCTIONS=AVX2 ONEDNN_MAX_CPU_ISA=AVX2
M=agents/models
AGENTS=paper,oracle-touch,$M/imitation-v2,$M/reinforce-v2,$M/dvrl-v2,$M/ppo-v2
for seed in 921 922 923 924 925 926; do
    for room in CS LR CR COR; do
        lcd --threads 1 compare --protocol v2 --preset quick --datasets "$room-1,$room-2" --seeds "$seed" \
            --agents "$AGENTS" --backend pool --workers 2 --episode-threads 1 --cache runs/cache --out "$OUT" --quiet
    done
done
# The report (from committed records; runs nothing):
#   cp -r $OUT/episodes results/agents-v2/eval/
#   python -m agents.evaluation.report results/agents-v2/eval --control oracle-touch --to results/agents-v2/report
