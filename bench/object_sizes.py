"""How many pixels one small object covers in one frame, per preset.

python bench/object_sizes.py                  # quick and paper, seed 0, all four workspaces
"""

from __future__ import annotations

import argparse

import numpy as np

from lcd.sim import PRESETS, WORKSPACE_KINDS, Workspace, sim_config


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--presets", nargs="+", default=["quick", "paper"], choices=PRESETS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-frames", type=int, default=40, help="frames per drive at the paper preset")
    args = ap.parse_args()
    print(f"{'preset':<7} {'instances':>9}  visible pixels per object per frame: p10 p25 median p75 p90")
    for preset in args.presets:
        overrides = {"max_frames": args.max_frames} if preset == "paper" else {}
        areas: list[int] = []
        for kind in WORKSPACE_KINDS:
            with Workspace(kind, seed=args.seed, config=sim_config(preset, **overrides)) as ws:
                for name in ("group1", "group2"):
                    for f in ws.drive(name).frames:
                        _, counts = np.unique(f.instance_ids[f.instance_ids > 0], return_counts=True)
                        areas += counts.tolist()
        q = np.percentile(np.array(areas), [10, 25, 50, 75, 90])
        print(f"{preset:<7} {len(areas):>9}  " + " ".join(f"{v:.0f}" for v in q))


if __name__ == "__main__":
    main()
