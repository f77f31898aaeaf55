"""A live round registered to its reference frames: every frame aligned, its ground truth warped along."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from tqdm.auto import tqdm

from lcd.align.pipeline import align, warp_mask
from lcd.align.types import Alignment
from lcd.data.pairs import PairBatch
from lcd.data.types import Frame, Round

__all__ = ["AlignedRound", "align_round"]


@dataclass(frozen=True)
class AlignedRound:
    """A live round registered to its reference frames, with ground truth carried along.

    ``pairs.ref`` are reference frames, ``pairs.live`` the warped live frames
    (reference pixels outside the warp),
    ``pairs.change`` the warped ground truth (all False for unlabelled
    rounds), ``pairs.valid`` the warp's valid pixels.
    """

    name: str
    pairs: PairBatch
    alignments: tuple[Alignment, ...]
    labelled: bool


def align_round(
    reference: Round,
    live: Round,
    method: str = "homography",
    progress: bool = False,
    workers: int | None = None,
) -> AlignedRound:
    """Align every frame of ``live`` to its reference frame (``method`` as in ``lcd.align.align``).

    Frames are aligned ``workers`` at a time in threads (OpenCV releases the GIL;
    default ``cv2.getNumThreads()``, so a process limited to one OpenCV thread
    aligns one frame at a time). Each frame's alignment is independent of the
    others, so the result does not depend on ``workers``.
    """
    for frame in live.frames:
        if frame.reference_index is None or not 0 <= frame.reference_index < len(reference):
            raise ValueError(
                f"round {live.name!r} frame {frame.index}: no reference frame {frame.reference_index}"
            )
    n = max(1, cv2.getNumThreads()) if workers is None else workers
    if n < 1:
        raise ValueError(f"align_round workers must be >= 1, got {n}")

    def one(frame: Frame) -> Alignment:
        index = cast(int, frame.reference_index)  # every live frame's is checked above
        return align(reference.frames[index].rgb, frame.rgb, method)

    bar = tqdm(total=len(live.frames), desc=f"align {live.name}", disable=not progress, leave=False)
    with bar, ThreadPoolExecutor(n) if n > 1 else nullcontext() as pool:
        results = pool.map(one, live.frames) if pool is not None else map(one, live.frames)
        refs, lives, changes, valids, alignments = [], [], [], [], []
        for frame, a in zip(live.frames, results, strict=True):
            ref = reference.frames[cast(int, frame.reference_index)].rgb  # checked above
            gt = frame.change_mask if frame.change_mask is not None else np.zeros(a.valid.shape, bool)
            refs.append(ref)
            # Outside the warp the live image is undefined: show the detector the reference there,
            # so the warp's border is not an edge it can mistake for change (those pixels are
            # invalid for losses and scores anyway).
            lives.append(np.where(a.valid[..., None], a.warped, ref))
            changes.append(warp_mask(a, gt))
            valids.append(a.valid)
            alignments.append(a)
            bar.update()
    pairs = PairBatch(np.stack(refs), np.stack(lives), np.stack(changes), np.stack(valids))
    return AlignedRound(live.name, pairs, tuple(alignments), live.labelled)
