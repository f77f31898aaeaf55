#!/bin/bash
# LCD-v2's development measurement on seed 0 (never an evaluation seed): the retraining's noise and
# knowledge-base share, LCD-v1's retraining (protocol=v1) with overrides. Resumes from the records that
# exist. Records: OUT/one-drive/records and OUT/five-drives/records (default OUT runs/dev-v2);
# results/benchmark/dev-v2/{one-drive,five-drives}/records hold the committed copies. Tables:
#   python -m lcd.experiments.retrain_noise results/benchmark/dev-v2/one-drive [--score f_score]
#   python -m lcd.experiments.protocol results/benchmark/dev-v2/one-drive --summary
#   python -m lcd.experiments.protocol results/benchmark/dev-v2/five-drives --summary
set -euo pipefail
OUT=${1:-runs/dev-v2}
export LCD_GEN1_THREADS=1  # generation 1 at one torch thread (part of its cache key)
P="python -m lcd.experiments.protocol"
C='protocol=v1,retrain_schedule=cosine'
# 1. one generation (drives=1), the paper's policy under 4 retraining salts, constant against cosine rate
V=()
for s in 0 1 2 3; do
  suf=""; [ $s -gt 0 ] && suf="-salt$s"
  V+=(--variant "v1$suf=protocol=v1,retrain_seed=$s" --variant "cos$suf=$C,retrain_seed=$s")
done
for ds in LR-1 CR-1 CS-1 LR-2 CR-2 CS-2; do
  $P "$OUT/one-drive" --datasets $ds --seeds 0 --drives 1 --policies paper "${V[@]}" --jobs 1
done
# 2. one generation, the knowledge base's share of the batch slots (0.3, 0.5, 0.8) under the cosine rate
for ds in LR-1 CR-1 CS-1 LR-2 CR-2 CS-2; do
  $P "$OUT/one-drive" --datasets $ds --seeds 0 --drives 1 --policies paper,oracle-touch,anti-oracle \
      --variant "cos=$C" --variant "cos-kb3=$C,kb_share=0.3" --variant "cos-kb8=$C,kb_share=0.8" \
      --variant 'v1=protocol=v1' --jobs 1
done
# 3. five drives: constant (v1) and cosine (cos) at kb_share 0.5, cosine at 0.3 (cos-kb3)
F="$P $OUT/five-drives --seeds 0 --drives 5 --jobs 1"
for ds in LR-1 CR-1 CS-1 LR-2 CR-2 CS-2; do
  $F --datasets $ds --policies paper,oracle-touch --variant 'v1=protocol=v1' --variant "cos=$C"
  $F --datasets $ds --policies paper --variant 'v1-salt1=protocol=v1,retrain_seed=1' --variant "cos-salt1=$C,retrain_seed=1"
done
for ds in LR-1 CR-1 CS-1 COR-1 CS-2 CR-2 LR-2 COR-2; do
  $F --datasets $ds --policies paper,oracle-touch --variant "cos-kb3=$C,kb_share=0.3"
  $F --datasets $ds --policies paper --variant "cos-kb3-salt1=$C,kb_share=0.3,retrain_seed=1"
done
for ds in LR-1 CR-1 CS-1 COR-1; do $F --datasets $ds --policies anti-oracle --variant "cos-kb3=$C,kb_share=0.3"; done
