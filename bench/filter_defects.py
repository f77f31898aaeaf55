"""Does the object prior filter tell defective generic priors from clean ones?

    python bench/filter_defects.py                         # tiny filter, 3 fit seeds, the three edge modes
    python bench/filter_defects.py --preset quick --seeds 5

Positives are real objects of simulated drives: every ground-truth instance of
at least ``--min-area`` pixels in a frame of the ``group1`` drive of the four
workspaces (seed 0, the quick preset's route at ``--width`` x ``--height``),
cut out as a detection would be (its box plus 2 pixels, the frame's own
pixels, the instance mask). Negatives are random boxes of the same frames
(``PriorFilter.fit``'s ``backgrounds``). The filter is then scored on

- held-out real objects (the ``group2`` drive, other objects, other placements),
- the clean generic bank (``generic_bank(n, 0, size)``),
- the same bank with each defect alone (``BankDefects.only(kind, share=1)``, so
  every prior carries exactly that defect), and with the default mix
  (``BankDefects(share=1)``).

Printed per edge-image mode (``MODES``: ``box``, the paper's crop as it is;
``masked``, its background flattened; ``pasted``, the object pasted on a frame
patch first): mean score, share kept at 0.5, and the AUC of
clean against defective (the probability that a clean prior scores above a
defective one, ties half; 0.5 = no separation, above 0.5 = the filter prefers
clean), mean ± std over the fit seeds. The held-out real objects' AUC is real
against clean generic priors.

A supervised control follows: the same filter fitted on the clean bank's
even-indexed priors (positives) against the default mix of the same priors
(negatives), scored on the odd-indexed ones: whether the defects are visible
in edge images at all, when the filter is taught them.
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import time

import numpy as np
import torch

from lcd.priors import (
    DEFECT_KINDS,
    BankDefects,
    ObjectPrior,
    PriorFilter,
    apply_defects,
    filter_config,
    generic_bank,
)
from lcd.seeding import child_rng
from lcd.sim import WORKSPACE_KINDS, Workspace, sim_config


def real_objects(
    name: str, width: int, height: int, min_area: int
) -> tuple[list[ObjectPrior], list[np.ndarray]]:
    """Instance cut-outs of drive ``name`` in the four workspaces, and the frames they come from."""
    priors, frames = [], []
    for kind in WORKSPACE_KINDS:
        with Workspace(kind, seed=0, config=sim_config("quick", width=width, height=height)) as ws:
            for f in ws.drive(name).frames:
                frames.append(f.rgb)
                for k in np.unique(f.instance_ids[f.instance_ids > 0]):
                    m = f.instance_ids == k
                    if m.sum() < min_area:
                        continue
                    ys, xs = np.nonzero(m)
                    y0, y1 = max(0, ys.min() - 2), min(m.shape[0], ys.max() + 3)
                    x0, x1 = max(0, xs.min() - 2), min(m.shape[1], xs.max() + 3)
                    crop = np.ascontiguousarray(f.rgb[y0:y1, x0:x1])
                    priors.append(ObjectPrior(crop, m[y0:y1, x0:x1].copy(), "unknown", "detected"))
    return priors, frames


def auc(clean: np.ndarray, defective: np.ndarray) -> float:
    """P(a clean score > a defective score), ties counted half (the Mann-Whitney U / n1 n2)."""
    diff = clean[:, None] - defective[None, :]
    return float(((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size)


def banks(n: int, size: int, seed: int) -> dict[str, list[ObjectPrior]]:
    """The clean bank, each defect alone on every prior, and the default mix on every prior."""
    clean = generic_bank(n, 0, size=size)
    out = {"clean": clean}
    for kind in DEFECT_KINDS:
        out[kind] = apply_defects(clean, BankDefects.only(kind, share=1.0), seed)
    out["default mix"] = apply_defects(clean, BankDefects(share=1.0), seed)
    return out


MODES = ("box", "masked", "pasted")
"""How a prior becomes an edge image: ``box``, the paper's (the crop as it is);
``masked``, the box's background flattened to the object's mean colour
(``FilterConfig.masked``); ``pasted``, the object pasted with its mask on a
random patch of a drive's frame first, as synthesis pastes it."""


def pasted(
    priors: list[ObjectPrior], frames: list[np.ndarray], rng: np.random.Generator
) -> list[ObjectPrior]:
    """Each prior's masked pixels on a random same-sized patch of a random frame."""
    out = []
    for p in priors:
        h, w = p.mask.shape
        frame = frames[int(rng.integers(len(frames)))]
        if h > frame.shape[0] or w > frame.shape[1]:
            raise ValueError(f"prior {h}x{w} larger than the frames {frame.shape[:2]}")
        y, x = int(rng.integers(frame.shape[0] - h + 1)), int(rng.integers(frame.shape[1] - w + 1))
        rgb = frame[y : y + h, x : x + w].copy()
        rgb[p.mask] = p.rgb[p.mask]
        out.append(dataclasses.replace(p, rgb=rgb))
    return out


def prepare(mode: str, sets: dict[str, list[ObjectPrior]], frames: list[np.ndarray]) -> dict:
    """The sets as the mode's filter sees them (``pasted``: one stream per set)."""
    if mode != "pasted":
        return sets
    return {name: pasted(priors, frames, child_rng(0, "pasted", name)) for name, priors in sets.items()}


def score_all(args: argparse.Namespace, mode: str, data: dict, train: list[ObjectPrior], frames) -> dict:
    """Per fit seed, the scores of every set; returns {set: (seeds, n) array}."""
    cfg = dataclasses.replace(filter_config(args.preset), masked=mode == "masked")
    scores: dict[str, list[np.ndarray]] = {k: [] for k in data}
    for seed in range(args.seeds):
        flt = PriorFilter(cfg)
        flt.fit(train, backgrounds=frames, rng=child_rng(seed, "filter_defects", mode))
        for name, priors in data.items():
            scores[name].append(flt.score(priors))
    return {k: np.stack(v) for k, v in scores.items()}


def control(args: argparse.Namespace, mode: str, data: dict[str, list[ObjectPrior]]) -> dict:
    """Scores of the odd-indexed priors of every generic set, after a fit on the even ones."""
    cfg = dataclasses.replace(filter_config(args.preset), masked=mode == "masked")
    scores: dict[str, list[np.ndarray]] = {k: [] for k in data if k not in ("real (held out)", "train")}
    for seed in range(args.seeds):
        flt = PriorFilter(cfg)
        flt.fit(data["clean"][0::2], negatives=data["default mix"][0::2],
                rng=child_rng(seed, "filter_defects", "control", mode))  # fmt: skip
        for name in scores:
            scores[name].append(flt.score(data[name][1::2]))
    return {k: np.stack(v) for k, v in scores.items()}


def report(scores: dict[str, np.ndarray]) -> None:
    print(f"  {'set':<18} {'n':>4}  {'mean score':>14}  {'kept at 0.5':>13}  {'AUC clean vs set':>17}")
    for name, s in scores.items():
        mean, kept = s.mean(axis=1), (s >= 0.5).mean(axis=1)
        line = f"  {name:<18} {s.shape[1]:>4}  {mean.mean():.3f} ± {mean.std():.3f}  {kept.mean():.2f} ± {kept.std():.2f}"
        if name != "clean":
            pairs = zip(s, scores["clean"]) if name.startswith("real") else zip(scores["clean"], s)
            a = np.array([auc(c, d) for c, d in pairs])
            line += f"  {a.mean():.3f} ± {a.std():.3f}"
        print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="tiny", choices=["tiny", "quick"], help="filter preset")
    ap.add_argument("--seeds", type=int, default=3, help="filter fits (seeds 0 .. n-1)")
    ap.add_argument("--per-category", type=int, default=10, help="generic priors per category")
    ap.add_argument("--bank-size", type=int, default=64, help="render size of the generic priors (pixels)")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--min-area", type=int, default=64, help="smallest real object kept (pixels)")
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES, help="edge-image modes")
    args = ap.parse_args()
    torch.set_num_threads(1)
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    t0 = time.perf_counter()
    train, frames = real_objects("group1", args.width, args.height, args.min_area)
    held, _ = real_objects("group2", args.width, args.height, args.min_area)
    data = {"real (held out)": held, **banks(args.per_category, args.bank_size, seed=0)}
    print(f"commit {commit}, {time.strftime('%Y-%m-%d')}, filter preset {args.preset}, {args.seeds} fit seeds, "
          f"{len(train)} real positives + {len(frames)} background frames, 1 torch thread")  # fmt: skip
    for mode in args.modes:
        sets = prepare(mode, {"train": train, **data}, frames)
        print(f"edge images of mode {mode!r}:")
        report(score_all(args, mode, {k: v for k, v in sets.items() if k != "train"}, sets["train"], frames))
        print(f"supervised control (clean vs default mix, even indices; odd scored), mode {mode!r}:")
        report(control(args, mode, sets))
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
