"""Do false alarms recur where earlier drives had candidates? A history feature measured on finished runs.

    python bench/recurrence_probe.py runs/protocol_dev/runs --policy oracle-touch

Reads the knowledge bases of finished lifelong runs that keep rejected
candidates (``rejected="negative"``) under the ``oracle-touch`` control:
there every candidate of every drive is stored, admitted exactly when it
touches real change (``source`` detected) and rejected otherwise (a false
alarm), so the label needs no simulator. For each candidate of generation
g >= 3 it counts the candidates of earlier drives seen at the same reference
frame whose box, mapped into the reference frame by their homographies,
overlaps its own (IoU >= ``--iou``): how often this place fired before. Printed
per run and pooled: the candidates, the false-alarm share, and the ROC AUC of
"fired before" (the count) and of the detector's confidence for telling a false
alarm from a real one. Runs read-only; development seeds only.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from lcd.kb import KnowledgeBase
from lcd_env.benchmark import EVALUATION_SEEDS


def ref_box(bbox: tuple[int, int, int, int], homography: list[list[float]] | None) -> tuple[float, ...]:
    """(x0, y0, x1, y1) of the live box ``bbox`` (x, y, w, h) in the reference frame (live -> ref homography)."""
    x, y, w, h = bbox
    corners = np.array([[x, y, 1], [x + w, y, 1], [x, y + h, 1], [x + w, y + h, 1]], float)
    if homography is not None:
        corners = corners @ np.asarray(homography, float).T
        corners = corners[:, :2] / corners[:, 2:3]
    return (corners[:, 0].min(), corners[:, 1].min(), corners[:, 0].max(), corners[:, 1].max())


def iou(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = w * h
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def auc(score: np.ndarray, y: np.ndarray) -> float:
    """ROC AUC of ``score`` for the positives ``y`` (ties count half); nan when a class is absent."""
    pos, neg = score[y], score[~y]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    return float(
        ((pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum())
        / (len(pos) * len(neg))
    )


def run_rows(kb_dir: Path, min_iou: float) -> list[tuple[bool, float, float]]:
    """(false alarm, earlier overlapping candidates, confidence) of every candidate of generation >= 3."""
    with KnowledgeBase(kb_dir, readonly=True) as kb:
        entries = [e for e in kb.entries(kind="detected") if getattr(e, "bbox", None) is not None]
    by_frame: dict[int, list[tuple[int, tuple[float, ...]]]] = defaultdict(list)
    boxes = []
    for e in entries:
        box = ref_box(e.bbox, e.meta.get("homography"))
        by_frame[int(e.meta["reference_frame"])].append((int(e.generation), box))
        boxes.append(box)
    rows = []
    for e, box in zip(entries, boxes):
        if e.generation < 3:
            continue
        earlier = [b for g, b in by_frame[int(e.meta["reference_frame"])] if g < e.generation]
        count = sum(iou(box, b) >= min_iou for b in earlier)
        rows.append((e.source == "rejected", float(count), float(e.confidence)))
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "runs", type=Path, help="a folder of run folders (each with kb/), e.g. runs/protocol_dev/runs"
    )
    p.add_argument("--policy", default="oracle-touch", help="the control whose runs are read (name suffix)")
    p.add_argument("--iou", type=float, default=0.1, help="overlap of two reference-frame boxes that counts")
    args = p.parse_args(argv)
    runs = sorted(d for d in args.runs.glob(f"*_{args.policy}") if (d / "kb").is_dir())
    bad = [d.name for d in runs if any(f"seed{s}_" in d.name for s in EVALUATION_SEEDS)]
    if bad:
        p.error(f"{bad} are runs of evaluation seeds; probe development runs only")
    if not runs:
        p.error(f"no run folder *_{args.policy} with a kb/ under {args.runs}")
    print("| run | candidates | false alarms | AUC fired-before | AUC low confidence |")
    print("|---|---|---|---|---|")
    pooled: list[tuple[bool, float, float]] = []
    for d in runs:
        rows = run_rows(d / "kb", args.iou)
        if not rows:
            print(f"| {d.name} | 0 | - | - | - |")
            continue
        pooled += rows
        y, c, conf = (np.array(x) for x in zip(*rows))
        print(f"| {d.name} | {len(rows)} | {100 * y.mean():.0f} % | {auc(c, y.astype(bool)):.2f} | "
              f"{auc(-conf, y.astype(bool)):.2f} |")  # fmt: skip
    if not pooled:
        print("no candidate of generation >= 3 in these runs", file=sys.stderr)
        return 1
    y, c, conf = (np.array(x) for x in zip(*pooled))
    print(f"| pooled | {len(pooled)} | {100 * y.mean():.0f} % | {auc(c, y.astype(bool)):.2f} | "
          f"{auc(-conf, y.astype(bool)):.2f} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
