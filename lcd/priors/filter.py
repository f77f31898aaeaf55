"""The object prior filter: a small CNN that tells realistic object edges from unrealistic ones.

As the paper's section 3.3: every prior is cropped to its box and turned into a
Sobel edge image (:mod:`lcd.priors.edges`); a ResNet (ResNet-18 at the paper
preset) with a global-average-pool + linear head outputs the probability that
the crop is a realistic object. Positives are the detector's own detections of
real objects; negatives are random crops of background images (sampled here with
the caller's rng) and/or priors the caller marks as negative. Generic priors
scoring below the threshold are dropped.

Reproducible: the same rng state and the same torch thread count give identical
weights and scores on CPU (torch is seeded from the rng inside ``fork_rng``, so
the global torch generator is left as it was).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from lcd.atomic import save_torch_atomic, write_text_atomic
from lcd.detect.resnet import ResNet
from lcd.device import get_device
from lcd.priors.edges import edge_images
from lcd.priors.filter_config import FilterConfig, filter_config
from lcd.priors.filter_data import batches, sample_background_crops
from lcd.priors.types import ObjectPrior

__all__ = ["EdgeClassifier", "FilterConfig", "FitReport", "PriorFilter", "filter_config"]

_WEIGHTS, _CONFIG = "filter.pt", "filter.json"


class EdgeClassifier(nn.Module):
    """ResNet on one-channel edge images -> global average pool -> linear -> one logit."""

    def __init__(self, config: FilterConfig) -> None:
        super().__init__()
        self.backbone = ResNet(config.widths, config.blocks, in_channels=1)
        self.head = nn.Linear(self.backbone.out_channels[-1], 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, 1, S, S) -> (B,) logits
        features = self.backbone(x)[-1]  # (B, C, S/32, S/32)
        return self.head(features.mean(dim=(2, 3))).squeeze(1)


def _recalibrate_batch_norm(
    model: nn.Module, data: torch.Tensor, batch_size: int, device: torch.device
) -> None:
    """Set batch-norm running statistics to their exact average over ``data``; leave eval mode.

    With few training steps the exponential running averages still lag the final
    weights, and eval-mode scores drift from training-mode ones; one pass without
    gradients using a cumulative average (``momentum=None``) fixes that.
    """
    norms = [m for m in model.modules() if isinstance(m, nn.BatchNorm2d)]
    saved = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None
    model.train()
    with torch.no_grad():
        for i in range(0, len(data), batch_size):
            if len(data) - i >= 2:  # a batch of one has no variance
                model(data[i : i + batch_size].to(device))
    for m, momentum in zip(norms, saved, strict=True):
        m.momentum = momentum
    model.eval()


@dataclass(frozen=True)
class FitReport:
    """What one :meth:`PriorFilter.fit` did.

    Attributes:
        positives: positive edge images trained on.
        negatives: negative edge images (given plus sampled from backgrounds).
        sampled_negatives: of those, random background crops.
        epoch_loss: mean training loss per epoch.
        epoch_accuracy: training accuracy per epoch (threshold 0.5, before the step).
        seconds: wall time of the fit (s).
    """

    positives: int
    negatives: int
    sampled_negatives: int
    epoch_loss: tuple[float, ...]
    epoch_accuracy: tuple[float, ...]
    seconds: float


class PriorFilter:
    """Scores object priors by how realistic their edge images look.

    Args:
        config: a :class:`FilterConfig`, e.g. ``filter_config("tiny")``.
        device: torch device preference for :func:`lcd.device.get_device` ("cpu", "auto",
            "cuda"). The reproducibility guarantee is for "cpu", the default.
    """

    def __init__(self, config: FilterConfig | None = None, device: str = "cpu") -> None:
        self.config = config or filter_config("paper")
        self.device = get_device(device)
        self.model: EdgeClassifier | None = None
        self.report: FitReport | None = None

    @property
    def fitted(self) -> bool:
        """Whether the network has weights (from :meth:`fit` or :meth:`load`)."""
        return self.model is not None

    def _edges(self, items: Sequence[ObjectPrior | np.ndarray]) -> np.ndarray:
        return edge_images(items, self.config.edge_size, self.config.masked)

    def fit(
        self,
        positives: Sequence[ObjectPrior],
        negatives: Sequence[ObjectPrior | np.ndarray] | None = None,
        backgrounds: Sequence[np.ndarray] | None = None,
        rng: np.random.Generator | None = None,
    ) -> FitReport:
        """Train a fresh network on positives versus negatives.

        Args:
            positives: realistic priors (the detector's own detections of real objects).
            negatives: unrealistic priors or RGB crops, if any.
            backgrounds: (H, W, 3) uint8 images; ``round(negative_ratio * len(positives))``
                random boxes, sized like the positives, are cropped from them as negatives.
            rng: the one source of randomness (sampling, initialisation, order, flips).

        Returns:
            The :class:`FitReport` (also kept as ``self.report``).

        Raises:
            ValueError: no positives, or no negatives from either source.
            FloatingPointError: the loss became NaN or infinite.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"fit needs rng: np.random.Generator, got {type(rng).__name__}")
        if not positives:
            raise ValueError("fit needs at least one positive prior")
        cfg, start = self.config, time.perf_counter()
        negatives = list(negatives or [])
        sampled: list[np.ndarray] = []
        if backgrounds is not None:
            sizes = [p.mask.shape for p in positives]
            n = round(cfg.negative_ratio * len(positives))
            sampled = sample_background_crops(backgrounds, n, sizes, rng, cfg.box_scale, cfg.min_box)
        if not negatives and not sampled:
            raise ValueError("fit needs negatives: pass negatives and/or backgrounds to crop from")
        x = np.concatenate([self._edges(list(positives)), self._edges([*negatives, *sampled])])
        y = np.concatenate([np.ones(len(positives)), np.zeros(len(negatives) + len(sampled))])
        losses, accs = self._train(x, y.astype(np.float32), rng)
        self.report = FitReport(len(positives), len(negatives) + len(sampled), len(sampled),
                                losses, accs, time.perf_counter() - start)  # fmt: skip
        return self.report

    def _train(
        self, x: np.ndarray, y: np.ndarray, rng: np.random.Generator
    ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        cfg = self.config
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(rng.integers(2**63 - 1)))
            model = EdgeClassifier(cfg).to(self.device)
        optimiser = torch.optim.SGD(model.parameters(), lr=cfg.lr, momentum=cfg.momentum,
                                    weight_decay=cfg.weight_decay)  # fmt: skip
        loss_fn = nn.BCEWithLogitsLoss(reduction="sum")
        data, target = torch.from_numpy(x).unsqueeze(1), torch.from_numpy(y)  # (N, 1, S, S), (N,)
        losses, accs = [], []
        model.train()
        for epoch in range(cfg.epochs):
            total, correct = 0.0, 0
            for step, idx in enumerate(batches(len(y), cfg.batch_size, rng)):
                xb = data[torch.from_numpy(idx)].to(self.device)
                if cfg.flip:
                    flips = torch.from_numpy(rng.random(len(idx)) < 0.5)
                    xb = torch.where(flips[:, None, None, None], xb.flip(3), xb)
                yb = target[torch.from_numpy(idx)].to(self.device)
                logits = model(xb)
                loss = loss_fn(logits, yb)
                if not torch.isfinite(loss):
                    raise FloatingPointError(
                        f"object prior filter: non-finite loss {loss.item()} at epoch {epoch}, "
                        f"step {step} (lr {cfg.lr}); lower the learning rate or check the inputs"
                    )
                optimiser.zero_grad()
                (loss / len(idx)).backward()
                optimiser.step()
                total += loss.item()
                correct += int(((logits.detach() > 0) == (yb > 0.5)).sum())
            losses.append(total / len(y))
            accs.append(correct / len(y))
        _recalibrate_batch_norm(model, data, cfg.batch_size, self.device)
        self.model = model
        return tuple(losses), tuple(accs)

    def score(self, items: Sequence[ObjectPrior | np.ndarray], batch_size: int = 64) -> np.ndarray:
        """Probability that each prior (or RGB crop) is a realistic object.

        Returns:
            (N,) float64 in [0, 1]; empty for no items.
        """
        if self.model is None:
            raise RuntimeError("PriorFilter is not fitted: call fit() or PriorFilter.load()")
        if len(items) == 0:
            return np.zeros(0, np.float64)
        x = torch.from_numpy(self._edges(list(items))).unsqueeze(1)
        self.model.eval()
        with torch.no_grad():
            probs = [torch.sigmoid(self.model(x[i : i + batch_size].to(self.device))).cpu()
                     for i in range(0, len(x), batch_size)]  # fmt: skip
        return torch.cat(probs).double().numpy()

    def filter(
        self, priors: Sequence[ObjectPrior], threshold: float = 0.5
    ) -> tuple[list[ObjectPrior], np.ndarray]:
        """Keep the priors scoring at least ``threshold``.

        Returns:
            ``(kept, scores)``: kept priors with ``filter_score`` set, in input order, and the
            (N,) scores of all priors.
        """
        if not 0.0 <= threshold <= 1.0:
            raise ValueError(f"threshold must lie in [0, 1], got {threshold}")
        scores = self.score(priors)
        kept = [dataclasses.replace(p, filter_score=float(s))
                for p, s in zip(priors, scores, strict=True) if s >= threshold]  # fmt: skip
        return kept, scores

    def save(self, directory: str | Path) -> Path:
        """Write ``filter.pt`` (state dict) then ``filter.json`` (config) into ``directory``.

        Each file is replaced atomically and durably; ``filter.json`` comes last,
        so a directory holding it holds a whole filter (:meth:`is_saved`).
        """
        if self.model is None:
            raise RuntimeError("PriorFilter is not fitted: nothing to save")
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        save_torch_atomic(directory / _WEIGHTS, self.model.state_dict())
        write_text_atomic(directory / _CONFIG, json.dumps({"config": self.config.to_dict()}, indent=2))
        return directory

    @staticmethod
    def is_saved(directory: str | Path) -> bool:
        """True when :meth:`save` finished in ``directory`` (its last file is there)."""
        return (Path(directory) / _CONFIG).is_file() and (Path(directory) / _WEIGHTS).is_file()

    @classmethod
    def load(cls, directory: str | Path, device: str = "cpu") -> PriorFilter:
        """Read a filter written by :meth:`save` (weights via ``torch.load(weights_only=True)``).

        Raises:
            FileNotFoundError: a file is missing (names it).
            ValueError: a file is unreadable, malformed or does not fit the config (names it).
        """
        directory = Path(directory)
        for name in (_WEIGHTS, _CONFIG):
            if not (directory / name).is_file():
                raise FileNotFoundError(f"no {name} in {directory}: not a saved PriorFilter")
        try:
            meta = json.loads((directory / _CONFIG).read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{directory / _CONFIG}: not valid JSON ({exc})") from None
        if not isinstance(meta, dict) or not isinstance(meta.get("config"), dict):
            raise ValueError(f"{directory / _CONFIG} has no 'config' object")
        try:
            out = cls(FilterConfig.from_dict(meta["config"]), device)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{directory / _CONFIG}: bad filter config ({exc})") from None
        model = EdgeClassifier(out.config)
        try:
            state = torch.load(directory / _WEIGHTS, map_location="cpu", weights_only=True)
            model.load_state_dict(state)
        except Exception as exc:  # truncated zip, unpickling refused, wrong keys or shapes
            raise ValueError(f"{directory / _WEIGHTS}: cannot load the filter weights ({exc})") from None
        out.model = model.to(out.device).eval()
        return out
