"""Training the change detector: generation 1, decoder retraining, prediction.

- :func:`train_generation1` trains the whole network (Adam) on pairs a
  ``sampler`` synthesises on the fly.
- :func:`retrain_decoder` (generation 2 on) freezes the encoder (no grad, BN in
  eval mode) and trains the decoder on a fixed pair set, from a
  :class:`~lcd.detect.cache.FeatureCache` (``use_cache=True``) or by running the
  encoder every step (``use_cache=False``). Both draw the same mini-batches. By
  default (``None``) it caches only when the steps see every pair at least once
  on average (pairs <= batch_size x iterations): beyond that, encoding on the fly
  costs less time than the cache and keeps memory constant as a lifelong
  knowledge base grows.
- :func:`predict` turns uint8 pairs into float32 change probabilities.

Reproducibility: every random choice comes from ``lcd.seeding`` streams named
under ``seed``; torch's global RNG is forked (left as it was for the caller)
and seeded from ``child_seed``; deterministic algorithms are switched on (warn
only) while training. Same seed and thread count give bit-identical weights
on CPU.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import os
import queue
import threading
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from lcd.data.pairs import PairBatch
from lcd.detect.batching import batch_indices, images_to_tensor, masks_to_tensor
from lcd.detect.cache import FeatureCache, cache_bytes_per_pair
from lcd.detect.config import ARCHITECTURE_FIELDS, DetectorConfig, differing_fields
from lcd.detect.cscd import CSCDNet
from lcd.detect.losses import change_loss
from lcd.detect.ref_cache import RefFeatureCache
from lcd.device import get_device
from lcd.faults import fault_point
from lcd.seeding import child_rng, child_seed

__all__ = ["Sampler", "build_detector", "BatchPrefetcher", "predict", "retrain_decoder", "train_generation1"]

Sampler = Callable[[np.random.Generator, int], PairBatch]
"""``sampler(rng, batch_size) -> PairBatch`` of ``batch_size`` synthetic pairs."""

DEFAULT_MAX_CACHE_BYTES = 8 * 2**30  # bytes; above this retrain_decoder refuses to cache


@contextlib.contextmanager
def _seeded_torch(seed: int, device: torch.device) -> Iterator[None]:
    """Fork torch's RNG (the caller's state is restored), seed it, force determinism."""
    devices = [device] if device.type == "cuda" else []
    prev = torch.are_deterministic_algorithms_enabled()
    prev_warn = torch.is_deterministic_algorithms_warn_only_enabled()
    prev_fill = torch.utils.deterministic.fill_uninitialized_memory  # type: ignore[attr-defined]  # a property of the module's class, unseen by mypy
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        torch.use_deterministic_algorithms(True, warn_only=True)
        # NaN-filling every torch.empty costs a memory pass per allocation; results don't need it
        torch.utils.deterministic.fill_uninitialized_memory = False  # type: ignore[attr-defined]  # a property of the module's class, unseen by mypy
        try:
            yield
        finally:
            torch.use_deterministic_algorithms(prev, warn_only=prev_warn)
            torch.utils.deterministic.fill_uninitialized_memory = prev_fill  # type: ignore[attr-defined]  # a property of the module's class, unseen by mypy


def build_detector(
    cfg: DetectorConfig,
    seed: int,
    device: str | torch.device | None = None,
    pretrained_path: str | os.PathLike[str] | None = None,
) -> CSCDNet:
    """A freshly initialised :class:`CSCDNet` (weights from ``child_seed(seed, "detect", "init")``).

    Args:
        cfg: detector config.
        seed: run seed.
        device: torch device or preference for :func:`lcd.device.get_device`.
        pretrained_path: optional torchvision ResNet-18 file for both encoders.
    """
    dev = device if isinstance(device, torch.device) else get_device(device or "auto")
    with _seeded_torch(child_seed(seed, "detect", "init"), dev):
        model = CSCDNet(cfg)
    if pretrained_path is not None:
        model.load_imagenet_encoders(pretrained_path)
    return model.to(dev)


def _check_batch(batch: PairBatch, cfg: DetectorConfig, want: int | None, what: str) -> None:
    if not isinstance(batch, PairBatch):
        raise ValueError(f"{what} must be a PairBatch, got {type(batch).__name__}")
    if want is not None and len(batch) != want:
        raise ValueError(f"{what} has {len(batch)} pairs, expected batch_size {want}")
    if batch.ref.shape[1:3] != (cfg.height, cfg.width):
        raise ValueError(
            f"{what} images are {batch.ref.shape[2]}x{batch.ref.shape[1]} (WxH), the config "
            f"expects {cfg.width}x{cfg.height}"
        )


def _optimise(
    params: list[torch.nn.Parameter],
    cfg: DetectorConfig,
    iterations: int,
    step_loss: Callable[[int], torch.Tensor],
    desc: str,
    progress: bool,
    rate: Callable[[int], float] | None = None,
) -> None:
    """Adam over ``params`` for ``iterations`` steps of ``step_loss(iteration)``.

    ``rate(iteration)`` sets the learning rate of each step (default: ``cfg.lr`` throughout).

    Raises:
        FloatingPointError: a loss is NaN or infinite (training stops before that step).
    """
    # fused: one kernel for all parameters (on CPU a third of the step time of the loop over them)
    opt = torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)
    bar = tqdm(range(iterations), desc=desc, disable=not progress, leave=False)
    point = "train.gen1" if desc == "gen-1" else "train.retrain"
    for it in bar:
        if rate is not None:
            for group in opt.param_groups:
                group["lr"] = rate(it)
        loss = step_loss(it)
        value = float(loss.detach())
        if not np.isfinite(value):
            raise FloatingPointError(
                f"{desc}: non-finite loss {value} at iteration {it} of {iterations} "
                f"(lr {cfg.lr}); training stopped, its model is not kept"
            )
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        fault_point(point)
        if it % 10 == 0:
            bar.set_postfix(loss=f"{value:.4f}")


def _check_finite(model: CSCDNet, cfg: DetectorConfig, desc: str, iterations: int) -> None:
    """Raise FloatingPointError naming the first parameter or buffer that is NaN or infinite."""
    for name, t in [*model.named_parameters(), *model.named_buffers()]:
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise FloatingPointError(
                f"{desc}: {name} holds non-finite values after {iterations} iterations "
                f"(lr {cfg.lr}); training diverged, its model is not kept"
            )


class BatchPrefetcher(Iterator[PairBatch]):
    """``make()`` called ``count`` times in order in one background thread, at most ``depth`` ahead.

    The batches (and so the sampler's random stream) are exactly those of
    ``count`` calls in the caller's thread; synthesis (numpy and OpenCV, which
    release the GIL) overlaps the training step. An exception in ``make`` is
    raised by the ``next`` that would have returned its batch. ``close()``
    stops the thread (it finishes the call in progress).
    """

    def __init__(self, make: Callable[[], PairBatch], count: int, depth: int = 2) -> None:
        self._queue: queue.Queue[tuple[bool, Any]] = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._left = count
        self._thread = threading.Thread(target=self._run, args=(make, count), daemon=True)
        self._thread.start()

    def _run(self, make: Callable[[], PairBatch], count: int) -> None:
        for _ in range(count):
            if self._stop.is_set():
                return
            try:
                item: tuple[bool, Any] = (True, make())
            except BaseException as exc:  # noqa: BLE001 (re-raised in the consumer)
                item = (False, exc)
            while not self._stop.is_set():
                try:
                    self._queue.put(item, timeout=0.1)
                    break
                except queue.Full:
                    continue
            if not item[0]:
                return

    def __next__(self) -> PairBatch:
        if self._left <= 0:
            raise StopIteration
        ok, value = self._queue.get()
        self._left -= 1
        if not ok:
            self._left = 0
            raise value
        return value

    def close(self) -> None:
        self._stop.set()
        self._thread.join()


def train_generation1(
    config: DetectorConfig,
    sampler: Sampler,
    seed: int,
    progress: bool = True,
    *,
    device: str | torch.device | None = None,
    pretrained_path: str | os.PathLike[str] | None = None,
) -> CSCDNet:
    """Train the whole detector on ``config.gen1_iterations`` freshly sampled batches.

    The learning rate follows ``config.gen1_rate`` (constant, or warm-up and cosine).

    Args:
        config: detector config (architecture and training budget).
        sampler: ``sampler(rng, batch_size) -> PairBatch``; called once per step
            with the stream ``child_rng(seed, "detect", "gen1", "batches")``, in a
            background thread (:class:`BatchPrefetcher`) so that synthesis overlaps the step.
        seed: run seed.
        progress: show a tqdm bar.
        device: torch device or preference (default: auto).
        pretrained_path: optional ImageNet ResNet-18 for both encoders.

    Raises:
        FloatingPointError: the loss became non-finite (names the iteration), or a
            weight did after the last step (names it); no model is returned.
        ValueError: the sampler returned a wrongly sized batch.
    """
    model = build_detector(config, seed, device, pretrained_path)
    dev = next(model.parameters()).device
    rng = child_rng(seed, "detect", "gen1", "batches")
    size = (config.height, config.width)
    batches = BatchPrefetcher(lambda: sampler(rng, config.batch_size), config.gen1_iterations)

    def step(it: int) -> torch.Tensor:
        batch = next(batches)
        _check_batch(batch, config, config.batch_size, f"sampler batch {it}")
        ref, live = images_to_tensor(batch.ref, dev), images_to_tensor(batch.live, dev)
        logits = model.decode(model.encode(ref, live), size)  # (B, 1, H, W)
        return change_loss(
            config, logits, masks_to_tensor(batch.change, dev), masks_to_tensor(batch.valid, dev)
        )

    model.train()
    try:
        with _seeded_torch(child_seed(seed, "detect", "gen1", "torch"), dev):
            params = list(model.parameters())
            _optimise(params, config, config.gen1_iterations, step, "gen-1", progress, config.gen1_rate)
    finally:
        batches.close()
    _check_finite(model, config, "gen-1", config.gen1_iterations)
    return model.eval()


def _check_index(index: np.ndarray, num_pairs: int, config: DetectorConfig) -> np.ndarray:
    want = (config.retrain_iterations, config.batch_size)
    if not isinstance(index, np.ndarray) or index.shape != want or index.dtype.kind not in "iu":
        got = getattr(index, "shape", type(index).__name__)
        raise ValueError(f"retraining index must be an integer array of shape {want}, got {got}")
    if index.size and (index.min() < 0 or index.max() >= num_pairs):
        raise ValueError(f"retraining index holds values outside [0, {num_pairs}) (the pairs' count)")
    return index.astype(np.int64)


def _decide_cache(use_cache: bool | None, n_pairs: int, config: DetectorConfig, max_cache_bytes: int) -> bool:
    """Whether retraining encodes the pairs once (see ``retrain_decoder``'s ``use_cache``)."""
    need = cache_bytes_per_pair(config) * n_pairs
    if use_cache is None:
        use_cache = n_pairs <= config.batch_size * config.retrain_iterations
        if use_cache and need > max_cache_bytes:  # e.g. the paper preset: ~96 MiB per pair
            warnings.warn(
                f"retraining without the feature cache: {n_pairs} pairs would need "
                f"{need / 2**30:.2f} GiB > max_cache_bytes {max_cache_bytes / 2**30:.2f} GiB "
                f"(the encoder runs every step instead; same result, slower)",
                RuntimeWarning,
                stacklevel=3,
            )
            return False
    if use_cache and need > max_cache_bytes:
        raise ValueError(
            f"feature cache for {n_pairs} pairs needs {need / 2**30:.2f} GiB > "
            f"max_cache_bytes {max_cache_bytes / 2**30:.2f} GiB; pass use_cache=False"
        )
    return use_cache


def retrain_decoder(
    model: CSCDNet,
    config: DetectorConfig,
    pairs: PairBatch,
    seed: int,
    use_cache: bool | None = None,
    progress: bool = True,
    *,
    max_cache_bytes: int = DEFAULT_MAX_CACHE_BYTES,
    index: np.ndarray | None = None,
    rate: Callable[[int], float] | None = None,
) -> CSCDNet:
    """A copy of ``model`` whose decoder is trained on ``pairs`` with the encoder frozen.

    Args:
        model: detector to start from (left unchanged).
        config: training budget (``retrain_iterations``, ``batch_size``, ``lr``);
            its architecture fields must match the model's.
        pairs: the fixed training set (images at the config's size).
        seed: run seed; batches come from ``child_rng(seed, "detect", "retrain", "batches")``.
        use_cache: encode every pair once and train the decoder from the cache
            (at ``config.cache_dtype``), instead of running the encoder each step;
            None: cache when ``len(pairs) <= batch_size * retrain_iterations`` and
            the cache fits ``max_cache_bytes`` (else a RuntimeWarning says why not).
        progress: show a tqdm bar.
        max_cache_bytes: the largest cache; ``use_cache=True`` beyond it is a ValueError.
        index: ``(retrain_iterations, batch_size)`` pair indices of every batch
            (None: shuffled epochs from the seed's batch stream).
        rate: learning rate of each step (None: ``config.lr`` throughout).

    Returns:
        The retrained copy, encoder frozen, in eval mode.

    Raises:
        FloatingPointError: the loss became non-finite (names the iteration), or a
            weight did after the last step (names it); no model is returned.
        ValueError: another architecture, wrongly sized pairs, a cache too big.
    """
    diff = differing_fields(model.cfg, config, ARCHITECTURE_FIELDS)
    if diff:
        raise ValueError(f"retrain config differs from the model's architecture in {diff}")
    _check_batch(pairs, config, None, "retraining pairs")
    model = copy.deepcopy(model).freeze_encoder().train()
    dev = next(model.parameters()).device
    if index is None:
        rng = child_rng(seed, "detect", "retrain", "batches")
        index = batch_indices(rng, len(pairs), config.batch_size, config.retrain_iterations)
    else:
        index = _check_index(index, len(pairs), config)
    change, valid = masks_to_tensor(pairs.change, dev), masks_to_tensor(pairs.valid, dev)
    size = (config.height, config.width)
    cache = None
    if _decide_cache(use_cache, len(pairs), config, max_cache_bytes):
        cache = FeatureCache.build(model, pairs, config.batch_size, config.cache_dtype)

    def step(it: int) -> torch.Tensor:
        idx = index[it]
        if cache is not None:
            feats = cache.gather(idx)
        else:
            with torch.no_grad():
                ref = images_to_tensor(pairs.ref[idx], dev)
                feats = model.encode(ref, images_to_tensor(pairs.live[idx], dev))
        t = torch.as_tensor(idx, device=dev)
        logits = model.decode(feats, size)  # (B, 1, H, W)
        return change_loss(config, logits, change[t], valid[t])

    params = [p for p in model.decoder.parameters()]
    with _seeded_torch(child_seed(seed, "detect", "retrain", "torch"), dev):
        _optimise(params, config, config.retrain_iterations, step, "retrain", progress, rate)
    _check_finite(model, config, "retrain", config.retrain_iterations)
    return model.eval()


def predict(
    model: CSCDNet,
    ref: np.ndarray,
    live: np.ndarray,
    batch_size: int = 32,
    ref_cache: RefFeatureCache | None = None,
) -> np.ndarray:
    """Change probabilities (B, H, W) float32 of uint8 (B, H, W, 3) pairs (eval mode, no grad).

    ``ref_cache`` keeps the reference branch's maps of every batch of ``ref``
    for later calls on the same reference images (bit-identical results).
    """
    if ref.shape != live.shape:
        raise ValueError(f"ref {ref.shape} and live {live.shape} must have one shape")
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    dev = next(model.parameters()).device
    was_training = model.training
    model.eval()
    out = []
    with torch.inference_mode():
        for s in range(0, len(ref), batch_size):
            r = images_to_tensor(ref[s : s + batch_size], dev)
            v = images_to_tensor(live[s : s + batch_size], dev)
            maps = None
            if ref_cache is not None:
                maps = ref_cache.maps(model, ref[s : s + batch_size], functools.partial(model.encode_ref, r))
            out.append(torch.sigmoid(model(r, v, maps))[:, 0].float().cpu().numpy())
            fault_point("detect.predict")
    model.train(was_training)
    if not out:
        return np.zeros((0, *ref.shape[1:3]), np.float32)
    return np.concatenate(out).astype(np.float32, copy=False)
