#!/bin/bash
# A development check of imitation on LCD-v2 before the evaluation seeds: leave-one-kind-out imitation of
# oracle-touch fitted on seed 1's drives alone (the drives make learned-agents collected on seeds 0 and 1),
# so that seed 0's rooms are held out by seed and by kind, played on the 6 datasets of seed 0 whose controls
# results/benchmark/dev-v2/five-drives holds (variant cos = LCD-v2's retraining).
set -euo pipefail
export LCD_GEN1_THREADS=1
lcd --threads 1 train --agent imitation --protocol v2 --preset quick --workspace random --train-seeds 1 \
    --eval-freq 0 --cache-dir runs/cache --no-progress-bar --target oracle-touch --leave-one-kind-out \
    --drives runs/agents/imitation-v2 --out runs/agents/imitation-v2-s1
lcd --threads 1 compare --protocol v2 --preset quick --datasets CS-1,CS-2,LR-1,LR-2,CR-1,CR-2 --seeds 0 \
    --agents runs/agents/imitation-v2-s1 --episode-threads 1 --cache runs/cache --out runs/dev_imitation_v2 --quiet
mkdir -p results/agents-v2/dev && cp -r runs/dev_imitation_v2/episodes results/agents-v2/dev/
# the controls, from the committed development records, and the table (runs nothing):
python -m agents.evaluation.imported results/benchmark/dev-v2/five-drives results/agents-v2/dev/controls \
    --env-id LCD-v2 --agent paper=cos:paper --agent oracle-touch=cos:oracle-touch \
    --agent anti-oracle=cos:anti-oracle --agent noise-floor=cos-salt1:paper
python -m agents.evaluation.report results/agents-v2/dev results/agents-v2/dev/controls --control oracle-touch \
    --to results/agents-v2/dev/report
