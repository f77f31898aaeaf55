"""Measure the priors' costs and write the contact sheets: ``python -m lcd.priors.measure``.

Prints, as mean ± std over seeds: the time to render one generic prior (per
render size and per category), and the object prior filter's training time at
the cheap presets on a fixed workload (generic priors as positives, random
crops of noise backgrounds as negatives). Torch runs on ``--threads`` threads.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import torch

from lcd.priors.bank import build_generic_bank, contact_sheet
from lcd.priors.categories import GENERIC_CATEGORIES
from lcd.priors.defects import DEFECT_KINDS, BankDefects, apply_defects
from lcd.priors.filter import PriorFilter
from lcd.priors.filter_config import filter_config
from lcd.priors.filter_data import sample_background_crops
from lcd.seeding import child_rng


def _mean_std(values: list[float]) -> str:
    return f"{np.mean(values):.2f} ± {np.std(values):.2f}"


def measure_bank(sizes: list[int], n_per_category: int, seeds: int) -> None:
    """Print ms per prior, overall and per category, for each render size."""
    for size in sizes:
        overall, per_cat = [], defaultdict(list)
        for seed in range(seeds):
            start = time.perf_counter()
            bank = build_generic_bank(n_per_category, child_rng(seed, "measure"), size=size)
            overall.append(1000 * (time.perf_counter() - start) / len(bank))
            for name in GENERIC_CATEGORIES:  # each category alone (includes opening the studio)
                start = time.perf_counter()
                build_generic_bank(n_per_category, child_rng(seed, "measure", name), size, (name,))
                per_cat[name].append(1000 * (time.perf_counter() - start) / n_per_category)
        print(f"bank size {size}px: {_mean_std(overall)} ms per prior "
              f"({n_per_category} per category, {seeds} seeds)")  # fmt: skip
        for name in GENERIC_CATEGORIES:
            print(f"    {name:12s} {_mean_std(per_cat[name])} ms")


def measure_filter(presets: list[str], n_positives: int, seeds: int) -> None:
    """Print the filter's fit time per preset on ``n_positives`` + as many negatives."""
    per = -(-n_positives // len(GENERIC_CATEGORIES))
    positives = build_generic_bank(per, child_rng(0, "measure", "positives"), size=64)
    rng = child_rng(0, "measure", "backgrounds")
    backgrounds = [rng.integers(0, 256, (96, 128, 3), dtype=np.uint8) for _ in range(8)]
    for preset in presets:
        config = filter_config(preset)
        seconds, accuracy = [], []
        for seed in range(seeds):
            f = PriorFilter(config)
            report = f.fit(positives, backgrounds=backgrounds, rng=child_rng(seed, "fit"))
            seconds.append(report.seconds)
            accuracy.append(report.epoch_accuracy[-1])
        n = len(positives) * 2
        print(f"filter {preset}: fit {_mean_std(seconds)} s on {n} edge images, "
              f"{config.epochs} epochs, {config.edge_size}px, widths {config.widths}; "
              f"last-epoch train accuracy {_mean_std(accuracy)} ({seeds} seeds)")  # fmt: skip


def measure_paper_step(steps: int) -> None:
    """Print the seconds of one SGD step of the paper network (batch 32, 224x224)."""
    from lcd.priors.filter import EdgeClassifier

    config = filter_config("paper")
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        model = EdgeClassifier(config).train()
        x = torch.rand(config.batch_size, 1, config.edge_size, config.edge_size)
    y = torch.ones(config.batch_size)
    opt = torch.optim.SGD(model.parameters(), lr=config.lr, momentum=config.momentum)
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(model(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - start)
    print(f"filter paper: one SGD step (batch 32, 224px, ResNet-18) {_mean_std(times)} s "
          f"({steps} steps)")  # fmt: skip


def coco_check(root: Path, preset: str, seeds: int) -> None:
    """Train on COCO train2017 instances vs random crops; score val2017 and the generic bank.

    A stand-in for the paper's use (positives there are the detector's own detections):
    shows that the filter separates real object crops from random crops on held-out
    images, and how it scores the embedded bank's studio renders.
    """
    import warnings

    from lcd.priors.coco import load_coco_priors
    from lcd.priors.coco_report import MissingCategoryWarning

    def split(name: str):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MissingCategoryWarning)
            result = load_coco_priors(
                root / "annotations" / f"instances_{name}.json", root / name, min_area=400
            )
        images = [
            # imread gives None for an unreadable file, on which cvtColor raises (the stubs want an array)
            cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB)  # type: ignore[arg-type]
            for f in sorted((root / name).iterdir())
        ]
        return result.priors, images

    (train, train_images), (val, val_images) = split("train2017"), split("val2017")
    bank = build_generic_bank(10, child_rng(0, "measure", "check"), size=128)
    config = filter_config(preset)
    rows = defaultdict(list)
    for seed in range(seeds):
        f = PriorFilter(config)
        f.fit(train, backgrounds=train_images, rng=child_rng(seed, "coco_check"))
        crops = [p.mask.shape for p in val]
        negatives = sample_background_crops(val_images, len(val), crops, child_rng(seed, "val_negatives"))
        pos, neg, gen = f.score(val), f.score(negatives), f.score(bank)
        rows["val accuracy"].append(((pos >= 0.5).sum() + (neg < 0.5).sum()) / (len(pos) + len(neg)))
        rows["val objects kept"].append(float((pos >= 0.5).mean()))
        rows["val random crops kept"].append(float((neg >= 0.5).mean()))
        rows["generic bank kept"].append(float((gen >= 0.5).mean()))
    print(f"coco check ({preset}, {len(train)} train / {len(val)} val instances >= 400 px, {seeds} seeds):")
    for key, values in rows.items():
        print(f"    {key:22s} {_mean_std(values)}")


def write_sheet(path: Path, seed: int, columns: int = 5) -> None:
    """Write a contact sheet, one row per category of ``columns`` priors (crop + mask)."""
    bank = build_generic_bank(columns, child_rng(seed, "sheet"), size=128)
    sheet = contact_sheet(bank, columns=columns, cell=72)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_PNG_COMPRESSION, 9])  # fmt: skip
    print(f"wrote {path} ({path.stat().st_size // 1024} KiB, {len(bank)} priors)")


def write_defects_sheet(path: Path, seed: int) -> None:
    """Write a contact sheet of defects: one row per category, columns clean, each defect alone, the mix."""
    bank = build_generic_bank(1, child_rng(seed, "defects_sheet"), size=128)
    variants = [bank] + [apply_defects(bank, BankDefects.only(k), seed) for k in DEFECT_KINDS]
    variants.append(apply_defects(bank, BankDefects(share=1.0), seed))
    cells = [v[i] for i in range(len(bank)) for v in variants]
    sheet = contact_sheet(cells, columns=len(variants), cell=72)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_PNG_COMPRESSION, 9])  # fmt: skip
    mix = ", ".join("+".join(v.meta["defects"]) for v in variants[-1])
    print(
        f"wrote {path} ({path.stat().st_size // 1024} KiB; columns: clean, {', '.join(DEFECT_KINDS)}, mix: {mix})"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--bank-sizes", type=int, nargs="*", default=[64, 128])
    parser.add_argument("--per-category", type=int, default=10)
    parser.add_argument("--filter-presets", nargs="*", default=["tiny", "quick"])
    parser.add_argument("--filter-positives", type=int, default=128)
    parser.add_argument("--paper-steps", type=int, default=0)
    parser.add_argument("--sheet", type=Path, default=None)
    parser.add_argument("--defects-sheet", type=Path, default=None, help="contact sheet of the defects")
    parser.add_argument("--coco-root", type=Path, default=None, help="e.g. ../shared/data/tiny_coco")
    parser.add_argument("--coco-preset", default="tiny")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s)")
    if args.bank_sizes:
        measure_bank(args.bank_sizes, args.per_category, args.seeds)
    if args.filter_presets:
        measure_filter(args.filter_presets, args.filter_positives, args.seeds)
    if args.paper_steps:
        measure_paper_step(args.paper_steps)
    if args.coco_root is not None:
        coco_check(args.coco_root, args.coco_preset, args.seeds)
    if args.sheet is not None:
        write_sheet(args.sheet, seed=0)
    if args.defects_sheet is not None:
        write_defects_sheet(args.defects_sheet, seed=0)


if __name__ == "__main__":
    main()
