"""The generic detector (generation 1): trained on synthetic pairs from the reference
frames and a generic object bank, cached on disk by the hash of everything that decides it."""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from lcd.atomic import write_text_atomic
from lcd.detect.checkpoint import load_checkpoint, save_checkpoint
from lcd.detect.config import (
    RETRAIN_ONLY_FIELDS,
    DetectorConfig,
    config_hash,
    differing_fields,
    generation1_view,
)
from lcd.detect.cscd import CSCDNet
from lcd.detect.train import train_generation1
from lcd.priors.types import ObjectPrior
from lcd.synth import SynthConfig, make_sampler

log = logging.getLogger(__name__)

# Synthesis for the generic detector, from what is known of the robot, not of any test round:
# - objects are small: sqrt(area) / image height 0.01-0.06 (bench/object_sizes.py, p10-p90);
# - two drives differ by the localization error (a few cm, 1-2 degrees: 1-3 px of parallax at
#   128 x 96 after alignment), by lighting (colour temperature 2700-6500 K: per-channel gains
#   of +-15 %) and by independent sensor noise (1-4 levels).
GENERIC_SYNTH = SynthConfig(
    size_range=(0.012, 0.07),
    min_size_px=2.0,
    shift_px=2.0,
    jitter_rotation_deg=1.0,
    jitter_scale=0.01,
    live_brightness=0.15,
    white_balance=0.15,
    noise_std=4.0,
)


GEN1_THREADS_ENV = "LCD_GEN1_THREADS"
DEFAULT_GEN1_THREADS = 2
"""Torch threads of a generation-1 training unless ``LCD_GEN1_THREADS`` says otherwise.

Fixed rather than the machine's core count, so that one seed gives one
detector on every machine with the same CPU kind; both cores of a 2-core
machine, whatever thread count the episodes that need it run at."""

TRAINER_VERSION = 2
"""Bumped whenever the training code changes a detector's bytes (2: the correlation's
written-out gradient); part of the cache key, so an older file is never served as current."""


def gen1_threads() -> int:
    """The torch thread count of generation-1 training: ``$LCD_GEN1_THREADS`` or 2."""
    raw = os.environ.get(GEN1_THREADS_ENV)
    if raw is None or raw == "":
        return DEFAULT_GEN1_THREADS
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{GEN1_THREADS_ENV} must be an integer >= 1, got {raw!r}")
    return n


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` torch threads, then restore the caller's count."""
    before = torch.get_num_threads()
    if n != before:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


PROGRESS_ENV = "LCD_PROGRESS"


def _say(progress: bool | None, text: str) -> None:
    if progress is not False:
        tqdm.write(text, file=sys.stderr)  # above any progress bar in use (e.g. lcd compare's)


def generation1_parts(
    references: np.ndarray,
    priors: Sequence[ObjectPrior],
    detector: DetectorConfig,
    synth: SynthConfig,
    seed: int,
    threads: int | None = None,
) -> dict[str, object]:
    """What decides a generation-1 detector, part by part (the frames and the bank as digests).

    Written beside each cached detector, so that a miss can say which part differs from a
    detector of the same frames and bank (:func:`explain_miss`).
    """
    frames = hashlib.sha256(np.ascontiguousarray(references).tobytes() + str(references.shape).encode())
    bank = hashlib.sha256()
    for p in priors:
        bank.update(p.rgb.tobytes() + np.packbits(p.mask).tobytes() + str(p.rgb.shape).encode())
    return {
        "references": frames.hexdigest(),
        "priors": bank.hexdigest(),
        "detector": config_hash(generation1_view(detector)),
        "synth": asdict(synth),
        "seed": seed,
        "threads": gen1_threads() if threads is None else threads,
        "trainer": TRAINER_VERSION,
    }


def explain_miss(cache_dir: str | os.PathLike[str], parts: dict[str, object]) -> str | None:
    """Why the cache holds no detector for ``parts``, when it holds one of the same frames and bank.

    Names the closest such file and the parts that differ (e.g. "threads 1 there, 2 here");
    None when no detector of those frames and bank is cached (or none says what decided it).
    """
    parts = json.loads(json.dumps(parts, sort_keys=True))  # as a file holds it (tuples as lists)
    best: tuple[int, str, list[str]] | None = None
    for side in sorted(Path(cache_dir).glob("gen1-*.json")):
        try:
            there = json.loads(side.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if not isinstance(there, dict) or any(there.get(k) != parts[k] for k in ("references", "priors")):
            continue
        diff = [k for k in parts if there.get(k) != parts[k]]
        if diff and (best is None or len(diff) < best[0]):
            what = [f"{k} {there.get(k)!r} there, {parts[k]!r} here" if k in ("seed", "threads", "trainer")
                    else f"{k} differs" for k in diff]  # fmt: skip
            best = (len(diff), side.with_suffix(".pt").name, what)
    if best is None:
        return None
    return f"the cache holds this room's generation 1 as {best[1]}, but {'; '.join(best[2])}"


def generation1_key(
    references: np.ndarray,
    priors: Sequence[ObjectPrior],
    detector: DetectorConfig,
    synth: SynthConfig,
    seed: int,
    threads: int | None = None,
) -> str:
    """sha256 of everything that determines a generation-1 detector.

    ``threads``: the torch threads it trains at (default :func:`gen1_threads`);
    CPU training is bit-identical only for the same count, so it is part of the key.
    """
    h = hashlib.sha256()
    ident = {
        "detector": config_hash(generation1_view(detector)),
        "synth": asdict(synth),
        "seed": seed,
        "threads": gen1_threads() if threads is None else threads,
        "trainer": TRAINER_VERSION,
    }
    h.update(json.dumps(ident, sort_keys=True).encode())
    h.update(np.ascontiguousarray(references).tobytes())
    h.update(str(references.shape).encode())
    for p in priors:
        h.update(p.rgb.tobytes())
        h.update(np.packbits(p.mask).tobytes())
        h.update(str(p.rgb.shape).encode())
    return h.hexdigest()


def generic_detector(
    references: np.ndarray,
    priors: Sequence[ObjectPrior],
    detector: DetectorConfig,
    seed: int,
    synth: SynthConfig = GENERIC_SYNTH,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool | None = True,
    threads: int | None = None,
) -> tuple[CSCDNet, bool]:
    """(generation-1 detector, whether it came from the cache).

    Args:
        references: (N, H, W, 3) uint8 reference frames (the backgrounds of synthesis).
        priors: the object bank pasted onto them.
        detector: the detector config (input size must match the frames).
        seed: training seed.
        synth: synthesis parameters.
        cache_dir: where trained detectors are kept, named by ``generation1_key``;
            None trains every time.
        progress: True: a progress bar (steps, loss, time left) and a line on stderr
            before and after training; None: the lines, and the bar only when stderr is a
            terminal; False: neither. ``LCD_PROGRESS=0`` turns both off (``lcd --quiet``).
        threads: torch threads of the training (default :func:`gen1_threads`, 2);
            the caller's thread count is restored afterwards.
    """
    threads = gen1_threads() if threads is None else threads
    if threads < 1:
        raise ValueError(f"generation-1 threads must be >= 1, got {threads}")
    if references.ndim != 4 or references.shape[1:3] != (detector.height, detector.width):
        raise ValueError(
            f"reference frames {references.shape} do not match the detector input {detector.height}x{detector.width}"
        )
    path = None
    if cache_dir is not None:
        path = (
            Path(cache_dir)
            / f"gen1-{generation1_key(references, priors, detector, synth, seed, threads)[:32]}.pt"
        )
        if path.exists():
            model, stored, _ = load_checkpoint(path)
            diff = [f for f in differing_fields(stored, detector) if f not in RETRAIN_ONLY_FIELDS]
            if diff:  # a hash collision or a hand-copied file: never use it silently
                raise ValueError(f"{path}: cached detector differs from the requested config in {diff}")
            model.cfg = detector  # the retrain-only fields follow the caller's config
            log.info("generation-1 detector from cache %s", path)
            return model, True
    if os.environ.get(PROGRESS_ENV) == "0":
        progress = False
    where = f", to be cached as {path}" if path is not None else " (no cache folder: not kept)"
    parts = generation1_parts(references, priors, detector, synth, seed, threads)
    why = explain_miss(cache_dir, parts) if cache_dir is not None and Path(cache_dir).is_dir() else None
    if why is not None:
        log.info("generation-1 cache miss: %s", why)
    _say(progress, f"lcd: training generation 1 (seed {seed}): {detector.gen1_iterations} steps at "
                   f"{threads} torch thread(s){where}" + (f" ({why})" if why else ""))  # fmt: skip
    t0 = time.perf_counter()
    bar = progress if progress is not None else sys.stderr.isatty()
    with torch_threads(threads):
        model = train_generation1(detector, make_sampler(references, priors, synth), seed, progress=bar)
    seconds = time.perf_counter() - t0
    _say(progress, f"lcd: generation 1 trained in {seconds / 60:.1f} min")
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        # no timings in the file: one room's checkpoint is the same bytes on every run
        extra = {"seed": seed, "synth": asdict(synth), "n_refs": int(len(references)), "threads": threads,
                 "trainer": TRAINER_VERSION}  # fmt: skip
        save_checkpoint(path, model, detector, extra)
        write_text_atomic(path.with_suffix(".json"), json.dumps(parts, sort_keys=True))  # for explain_miss
    return model, False
