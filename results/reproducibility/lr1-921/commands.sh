#!/bin/bash
# The machine probes of docs/benchmark.md#machines: LR-1 seed 921, the paper's policy under LCD-v2 (quick, 5 drives),
# from a worktree at a0d7576 (the code of results/benchmark/eval-v2's first records) with the generation 1 of
# `lcd compare --protocol v2 --preset quick --seeds 921 --datasets LR-1 --warm-only` (torch at AVX2 kernels) in
# runs/cache, one episode per setting. OpenCV releases other than the venv's from `pip install --target DIR
# --no-deps opencv-python-headless==VERSION`, put first on PYTHONPATH. Run on a 2-core AMD EPYC with AVX-512.
#   commands.sh run      the episodes (about 3 min each with the cache), records into runs/machine_probes/<setting>
#   commands.sh table    the table from the committed records here (runs nothing)
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
TORCH="ATEN_CPU_CAPABILITY=avx2 MKL_ENABLE_INSTRUCTIONS=AVX2 ONEDNN_MAX_CPU_ISA=AVX2 LCD_GEN1_THREADS=1"
NPY='NPY_DISABLE_CPU_FEATURES=X86_V4 AVX512_ICL'
CV='OPENCV_CPU_DISABLE=AVX512-SKX,AVX512-CLX,AVX_VNNI'
declare -A SETTINGS=(
    [torch-avx2]=""
    [torch-avx2_numpy-off]="$NPY"
    [torch-avx2_numpy-off_opencv-off]="$NPY|$CV"
    [torch-avx2_opencv-off]="$CV"
    [torch-avx2_opencv-5.0.0.93]="PYTHONPATH=/tmp/cv50"
    [torch-avx2_opencv-4.14.0.94]="PYTHONPATH=/tmp/cv414"
    [torch-avx2_opencv-5.0.0.93-off]="PYTHONPATH=/tmp/cv50|$CV"
    [torch-avx2_opencv-4.14.0.94-off]="PYTHONPATH=/tmp/cv414|$CV"
)
if [[ ${1:-table} == run ]]; then
    for name in "${!SETTINGS[@]}"; do
        IFS='|' read -ra extra <<< "${SETTINGS[$name]}"
        env $TORCH "${extra[@]}" python -m lcd.experiments.protocol "runs/machine_probes/$name" --drives 5 \
            --jobs 1 --datasets LR-1 --seeds 921 --policies paper --variant v2=protocol=v2
    done
    exit
fi
python - "$HERE" <<'PY'
import json, sys
from pathlib import Path
here = Path(sys.argv[1])
ref = json.loads((here.parents[1] / "benchmark/eval-v2/records/LR-1_seed921_v2_paper.json").read_text())
print("| setting | generation 1 (state digest) | generation 1's test AP | final test AP |\n|---|---|---|---|")
rows = [("the first machine's record", ref)] + [(p.stem, json.loads(p.read_text())) for p in sorted(here.glob("*.json"))]
for name, r in rows:
    g = r["generations"]
    print(f"| {name} | `{r['gen1_sha256'][:8]}...` | {g[0]['test']['average_precision']:.4f} "
          f"| {g[-1]['test']['average_precision']:.4f} |")
PY
