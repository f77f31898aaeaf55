"""The sweeps of docs/reliability.md: its knowledge-base and checkpoint flips and its COCO clipping figure.

    python bench/reliability_sweep.py kb            # every byte of a two-generation knowledge base (minutes)
    python bench/reliability_sweep.py checkpoint    # 401 flips over a tiny checkpoint, format 2 and format 1
    python bench/reliability_sweep.py coco          # 200 COCO polygons far outside the image, clipped
    python bench/reliability_sweep.py all --json OUT.json

A flip is ``byte ^ FLIP`` at one position of a pristine copy. Knowledge base:
each flip is *refused* (opening raises ``KnowledgeBaseError``), *flagged*
(``verify`` reports a problem; "only by the digest and schema checks" when
every problem is a row-digest or schema line, which a store without those
checks would not see), *harmless* (``verify`` passes and every entry reads
back equal), or a finding: *silent* (``verify`` passes and what is read
differs, or reading fails), or *crashed* (any other exception). Checkpoint:
each flip is *refused* (``ValueError`` naming the file), loads the *exact*
weights, loads *other* weights (a finding), or *crashed*.
``tests/reliability/test_malformed_kb.py`` and ``test_malformed_checkpoint.py``
flip a stride of the same files with the same classification; their bounds
come from these figures.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcd.detect.checkpoint import load_checkpoint, save_checkpoint
from lcd.detect.config import detector_config
from lcd.detect.train import build_detector
from lcd.kb import (
    DetectedEntry,
    KnowledgeBase,
    KnowledgeBaseError,
    PriorEntry,
    ReferenceEntry,
    entries_equal,
    verify,
)

FLIP = 0x10  # the bit flipped in each byte
H, W = 24, 32  # frame size of the sweep's knowledge base
CHECKPOINT_FLIPS = 400  # flips spread evenly over the checkpoint (the stride gives one more)
KB_OUTCOMES = ("refused", "flagged", "harmless", "silent", "crashed")
CHECKPOINT_OUTCOMES = ("refused", "exact", "other", "crashed")


# -- the knowledge base ---------------------------------------------------------------------------------
def kb_entries(seed: int) -> list[Any]:
    """One reference, one generic prior and one detection, random pixels from ``seed``."""
    rng = np.random.default_rng(seed)
    rgb = lambda h, w: rng.integers(0, 256, (h, w, 3), dtype=np.uint8)  # noqa: E731
    mask = lambda h, w: rng.random((h, w)) < 0.5  # noqa: E731
    frame = rgb(H, W)
    return [
        ReferenceEntry(rgb=rgb(H, W), round="reference", frame_id=seed, meta={"pose": [1.0, 2.0]}),
        PriorEntry(rgb=rgb(6, 5), mask=mask(6, 5), category="cup", source="generic", filter_score=0.25, kept=False),
        DetectedEntry(rgb=frame[2:8, 3:9].copy(), mask=mask(6, 6), frame_rgb=frame, frame_mask=mask(H, W),
                      round="extra_000", frame_id=3, confidence=0.875, policy="paper", bbox=(3, 2, 6, 6),
                      features={"area": 12.0}, meta={"homography": None}),
    ]  # fmt: skip


def build_kb(root: Path) -> Path:
    """The two-generation knowledge base every knowledge-base flip starts from (closed: no WAL left)."""
    with KnowledgeBase(root, create=True) as kb:
        kb.commit(1, kb_entries(1), policy="init", note={"round": None})
        kb.commit(2, kb_entries(2), policy="paper", note={"round": "group2"})
    return root


def read_all(root: Path) -> list[Any]:
    with KnowledgeBase(root, readonly=True) as kb:
        kb.generations()
        return kb.entries()


def _only_new_checks(problems: tuple[str, ...]) -> bool:
    return bool(problems) and all(p.startswith("schema:") or "digest" in p for p in problems)


def _reads_differently(root: Path, before: list[Any]) -> bool:
    try:
        after = read_all(root)
    except Exception:  # noqa: BLE001 (refused or crashed: not what was stored either way)
        return True
    return len(after) != len(before) or not all(map(entries_equal, after, before))


def kb_flip_outcome(root: Path, data: bytes, i: int, before: list[Any]) -> tuple[str, str]:
    """(outcome, detail) of flipping byte ``i`` of kb.sqlite.

    detail, for a flip flagged only by the digest and schema checks: "new-read" when what
    is read changed (silent without those checks), "new-same" when it did not; else "".
    """
    flipped = bytearray(data)
    flipped[i] ^= FLIP
    (root / "kb.sqlite").write_bytes(bytes(flipped))
    for side in ("kb.sqlite-wal", "kb.sqlite-shm"):
        (root / side).unlink(missing_ok=True)
    try:
        report = verify(root)
    except KnowledgeBaseError:
        return "refused", ""
    except Exception:  # noqa: BLE001 (a reader must never crash: counted, reported)
        return "crashed", ""
    if not report.ok:
        if not (_only_new_checks(report.database) and report.problems == len(report.database)):
            return "flagged", ""
        return "flagged", "new-read" if _reads_differently(root, before) else "new-same"
    try:
        after = read_all(root)
    except KnowledgeBaseError:
        return "silent", ""  # verify passed, reading fails
    except Exception:  # noqa: BLE001
        return "crashed", ""
    same = len(after) == len(before) and all(map(entries_equal, after, before))
    return ("harmless" if same else "silent"), ""


def sweep_kb(stride: int = 1) -> dict[str, Any]:
    """Flip every ``stride``-th byte of the sweep's knowledge base; outcome counts and the findings' bytes."""
    with tempfile.TemporaryDirectory() as tmp:
        root = build_kb(Path(tmp) / "kb")
        data = (root / "kb.sqlite").read_bytes()
        before = read_all(root)
        counts: Counter[str] = Counter()
        findings: list[int] = []
        for i in range(0, len(data), stride):
            outcome, detail = kb_flip_outcome(root, data, i, before)
            counts[outcome] += 1
            counts[detail] += bool(detail)
            if outcome in ("silent", "crashed"):
                findings.append(i)
    return {"bytes": len(data), "flips": sum(counts[k] for k in KB_OUTCOMES), "stride": stride,
            **{k: counts[k] for k in KB_OUTCOMES},
            "flagged_only_by_digest_or_schema": counts["new-read"] + counts["new-same"],
            "of_which_changed_what_is_read": counts["new-read"],
            "finding_bytes": findings}  # fmt: skip


# -- the checkpoint -------------------------------------------------------------------------------------
def tiny_model() -> Any:
    """The tiny preset's detector, initialised with seed 0 (no training: the weights are what matters)."""
    return build_detector(detector_config("tiny"), 0, "cpu")


def write_checkpoint(path: Path, model: Any, fmt: int = 2) -> bytes:
    """``model`` saved as format ``lcd.detect/2`` (``save_checkpoint``) or ``/1`` (no ``state_sha256``)."""
    save_checkpoint(path, model, model.cfg, {"generation": 1})
    if fmt == 1:
        payload = torch.load(path, weights_only=True)
        payload["format"] = "lcd.detect/1"
        del payload["state_sha256"]
        torch.save(payload, path)
    return path.read_bytes()


def same_weights(path: Path, model: Any) -> bool:
    got = load_checkpoint(path, device="cpu")[0].state_dict()
    return all(torch.equal(got[k], v) for k, v in model.state_dict().items())


def checkpoint_flip_outcome(path: Path, data: bytes, i: int, model: Any) -> str:
    """'refused', 'exact', 'other' or 'crashed' for the checkpoint ``data`` with byte ``i`` flipped."""
    flipped = bytearray(data)
    flipped[i] ^= FLIP
    path.write_bytes(bytes(flipped))
    try:
        return "exact" if same_weights(path, model) else "other"
    except ValueError as err:
        return "refused" if path.name in str(err) else "crashed"
    except Exception:  # noqa: BLE001
        return "crashed"


def flip_positions(size: int, flips: int = CHECKPOINT_FLIPS) -> range:
    return range(0, size, max(1, size // flips))


def sweep_checkpoint(fmt: int, model: Any | None = None) -> dict[str, Any]:
    """Outcome counts of flips spread over a tiny checkpoint of format ``fmt`` (1 or 2)."""
    model = model if model is not None else tiny_model()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "det.pt"
        data = write_checkpoint(path, model, fmt)
        counts = Counter(checkpoint_flip_outcome(path, data, i, model) for i in flip_positions(len(data)))
    return {"format": f"lcd.detect/{fmt}", "bytes": len(data), "flips": sum(counts.values()),
            **{k: counts[k] for k in CHECKPOINT_OUTCOMES}}  # fmt: skip


# -- COCO polygons far outside the image ---------------------------------------------------------------
COCO_H, COCO_W = 40, 60  # the image of tests/reliability/test_malformed_coco.py
COCO_POLYGONS = 200


def sweep_coco() -> dict[str, Any]:
    """Random polygons up to 20 image sizes out: mask pixels that clipping changes against pycocotools alone.

    The polygons are those of ``test_polygons_near_the_image_are_not_touched_and_far_ones_barely_move``
    (the same generator, seed and draws).
    """
    from pycocotools import mask as mask_utils

    from lcd.priors.coco_geometry import clip_polygon

    def raster(polys: list[list[float]]) -> np.ndarray:
        rles = mask_utils.frPyObjects(polys, COCO_H, COCO_W)
        return mask_utils.decode(mask_utils.merge(rles)).astype(bool)

    h, w = COCO_H, COCO_W
    rng = np.random.default_rng(0)
    rng.uniform([-40, -40], [w + 40, h + 40], (8, 2))  # the test's polygon near the image comes first
    changed = []
    for _ in range(COCO_POLYGONS):
        poly = (
            rng.uniform([-20 * w, -20 * h], [21 * w, 21 * h], (int(rng.integers(3, 7)), 2)).ravel().tolist()
        )
        clipped = clip_polygon(poly, h, w)
        got = raster([clipped]) if clipped else np.zeros((h, w), bool)
        changed.append(int((got != raster([poly])).sum()))
    return {"polygons": COCO_POLYGONS, "pixels": h * w, "worst": max(changed),
            "changed_polygons": sum(c > 0 for c in changed)}  # fmt: skip


# -- the report -----------------------------------------------------------------------------------------
def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        )
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "lcd"], capture_output=True, text=True)
        return out.stdout.strip() + (" (lcd/ modified)" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def print_kb(r: dict[str, Any]) -> None:
    print(
        f"kb: {r['flips']} flips (every {r['stride']}. byte of a {r['bytes']}-byte two-generation kb.sqlite)"
    )
    print(f"  refused on opening (KnowledgeBaseError)  {r['refused']}")
    print(f"  flagged by verify                        {r['flagged']} "
          f"({r['flagged_only_by_digest_or_schema']} only by the row-digest and schema checks, "
          f"{r['of_which_changed_what_is_read']} of them changing what is read)")  # fmt: skip
    print(f"  changed nothing that is read             {r['harmless']}")
    print(f"  changed what is read, verify passed      {r['silent']}")
    print(f"  crashed a reader or verify               {r['crashed']}")
    if r["finding_bytes"]:
        print(f"  findings at bytes {r['finding_bytes'][:20]}")


def print_checkpoint(r: dict[str, Any]) -> None:
    print(f"checkpoint {r['format']}: {r['flips']} flips spread over {r['bytes']} bytes: refused {r['refused']}, "
          f"exact weights {r['exact']}, other weights {r['other']}, crashed {r['crashed']}")  # fmt: skip


def print_coco(r: dict[str, Any]) -> None:
    print(f"coco: {r['polygons']} random polygons up to 20 image sizes out: clipping changed at most "
          f"{r['worst']} of {r['pixels']} mask pixels, {r['changed_polygons']} polygons at all")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("what", choices=("kb", "checkpoint", "coco", "all"))
    parser.add_argument("--stride", type=int, default=1, help="flip every N-th byte of the knowledge base")
    parser.add_argument("--json", default=None, help="also write the figures as JSON")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print(f"{time.strftime('%Y-%m-%d')} commit {_commit()}: python bench/reliability_sweep.py "
          f"{' '.join(sys.argv[1:] if argv is None else argv)}")  # fmt: skip
    results: dict[str, Any] = {}
    steps: list[tuple[str, Callable[[], dict[str, Any]], Callable[[dict[str, Any]], None]]] = []
    if args.what in ("checkpoint", "all"):
        model = tiny_model()
        steps += [
            (f"checkpoint_v{f}", lambda f=f: sweep_checkpoint(f, model), print_checkpoint) for f in (1, 2)
        ]
    if args.what in ("coco", "all"):
        steps.append(("coco", sweep_coco, print_coco))
    if args.what in ("kb", "all"):
        steps.append(("kb", lambda: sweep_kb(args.stride), print_kb))
    for name, run, show in steps:
        t0 = time.perf_counter()
        results[name] = {**run(), "seconds": round(time.perf_counter() - t0, 1)}
        show(results[name])
        print(f"  ({results[name]['seconds']} s)", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    findings = sum(r.get("silent", 0) + r.get("crashed", 0) + r.get("other", 0) for k, r in results.items()
                   if k != "checkpoint_v1")  # fmt: skip
    return 1 if findings else 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
