"""RULE.md's three quantities, per family, over the datasets that hold the paper's policy, oracle-touch and the
noise floor (FAMILY-salt1) in both `cos` and `cos-kb3`: final detector, test drive, points.

    python results/benchmark/dev-v2/rule.py results/benchmark/dev-v2/five-drives
"""

import glob
import json
import sys

import numpy as np

SCORES = {"AP": "average_precision", "F": "f_score"}
FAMILIES = ("v1", "cos", "cos-kb3")


def main(folder: str) -> None:
    final: dict[tuple[str, str, str], dict[str, tuple[float, float]]] = {}
    for path in sorted(glob.glob(f"{folder}/records/*.json")):
        d = json.load(open(path))
        first, last = d["generations"][0]["test"], d["generations"][-1]["test"]
        final[(d["dataset"], d["variant"], d["policy"])] = {k: (100 * last[s], 100 * first[s]) for k, s in SCORES.items()}

    def holds(ds: str, fam: str) -> bool:
        return all(k in final for k in ((ds, fam, "paper"), (ds, fam, "oracle-touch"), (ds, f"{fam}-salt1", "paper")))

    both = sorted({k[0] for k in final if holds(k[0], "cos") and holds(k[0], "cos-kb3")})
    print(f"datasets: {', '.join(both)}\n")
    print("| family | score | paper | paper - gen. 1 | oracle-touch - paper | noise floor: mean | noise floor: sd |")
    print("|---|---|---|---|---|---|---|")
    for fam in FAMILIES:
        for name in SCORES:
            use = [ds for ds in both if holds(ds, fam)]
            paper = [final[(ds, fam, "paper")][name] for ds in use]
            touch = [final[(ds, fam, "oracle-touch")][name][0] - p[0] for ds, p in zip(use, paper)]
            noise = [final[(ds, f"{fam}-salt1", "paper")][name][0] - p[0] for ds, p in zip(use, paper)]
            print(f"| {fam} | {name} | {np.mean([p[0] for p in paper]):.1f} | {np.mean([p[0] - p[1] for p in paper]):+.2f} | "
                  f"{np.mean(touch):+.2f} | {np.mean(noise):+.2f} | {np.std(noise, ddof=1):.2f} |")


if __name__ == "__main__":
    main(sys.argv[1])
