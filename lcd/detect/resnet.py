"""A ResNet in plain PyTorch (no torchvision), read top-down: block -> stage -> model.

The model returns the feature maps of every resolution level, as a U-Net style
decoder (the change detector) or a classifier head needs them:

    stem   (stride 2,  widths[0])   7x7 conv + BN + ReLU, before the max-pool
    stage1 (stride 4,  widths[0])
    stage2 (stride 8,  widths[1])
    stage3 (stride 16, widths[2])
    stage4 (stride 32, widths[3])

``load_torchvision_resnet18`` maps an ImageNet ResNet-18 state dict saved in
torchvision's key layout (``conv1.weight``, ``layer1.0.conv1.weight``, ...) onto
this module, so pretrained weights can be used without torchvision installed.
"""

from __future__ import annotations

import os
import re

import torch
from torch import nn

__all__ = ["BasicBlock", "ResNet", "ResNetStage", "load_torchvision_resnet18", "resnet18"]


class BasicBlock(nn.Module):
    """Two 3x3 conv + BN layers with an identity (or 1x1 projection) shortcut."""

    def __init__(self, in_channels: int, out_channels: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, out_channels, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_channels)
        self.conv2 = nn.Conv2d(out_channels, out_channels, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_channels)
        self.relu = nn.ReLU(inplace=True)
        self.shortcut: nn.Module | None = None
        if stride != 1 or in_channels != out_channels:
            self.shortcut = nn.Sequential(
                nn.Conv2d(in_channels, out_channels, 1, stride, bias=False),
                nn.BatchNorm2d(out_channels),
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, Cin, H, W) -> (B, Cout, H/s, W/s)
        identity = x if self.shortcut is None else self.shortcut(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNetStage(nn.Module):
    """``num_blocks`` basic blocks; the first may downsample by ``stride``."""

    def __init__(self, in_channels: int, out_channels: int, num_blocks: int, stride: int) -> None:
        super().__init__()
        blocks = [BasicBlock(in_channels, out_channels, stride)]
        blocks += [BasicBlock(out_channels, out_channels) for _ in range(num_blocks - 1)]
        self.blocks = nn.Sequential(*blocks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.blocks(x)


class Stem(nn.Module):
    """7x7 stride-2 conv + BN + ReLU (the max-pool lives in :class:`ResNet`)."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_channels, out_channels, 7, 2, 3, bias=False)
        self.bn = nn.BatchNorm2d(out_channels)
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.relu(self.bn(self.conv(x)))


class ResNet(nn.Module):
    """A ResNet feature extractor returning all five resolution levels.

    Args:
        widths: channels of stages 1..4 (the stem has ``widths[0]``).
        blocks: basic blocks per stage.
        in_channels: input image channels.

    Attributes:
        out_channels: channels of each returned map, stem first.
    """

    def __init__(
        self,
        widths: tuple[int, ...] = (64, 128, 256, 512),
        blocks: tuple[int, ...] = (2, 2, 2, 2),
        in_channels: int = 3,
    ) -> None:
        super().__init__()
        if len(widths) != len(blocks) or not widths:
            raise ValueError(f"widths {widths} and blocks {blocks} must be non-empty, equal length")
        if any(w < 1 for w in widths) or any(b < 1 for b in blocks) or in_channels < 1:
            raise ValueError(f"widths {widths}, blocks {blocks}, in_channels {in_channels} must all be >= 1")
        self.widths = tuple(int(w) for w in widths)
        self.blocks = tuple(int(b) for b in blocks)
        self.stem = Stem(in_channels, widths[0])
        self.pool = nn.MaxPool2d(3, 2, 1)
        stages, prev = [], widths[0]
        for i, (w, n) in enumerate(zip(widths, blocks, strict=True)):
            stages.append(ResNetStage(prev, w, n, stride=1 if i == 0 else 2))
            prev = w
        self.stages = nn.ModuleList(stages)
        self.out_channels: tuple[int, ...] = (self.widths[0], *self.widths)
        self._init_weights()

    def _init_weights(self) -> None:
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Feature maps ``[stem, stage1, ..., stageN]`` of ``x`` (B, C, H, W)."""
        if x.ndim != 4:
            raise ValueError(f"ResNet input must be (B, C, H, W), got shape {tuple(x.shape)}")
        feats = [self.stem(x)]  # (B, w0, H/2, W/2)
        y = self.pool(feats[0])  # (B, w0, H/4, W/4)
        for stage in self.stages:
            y = stage(y)  # stride doubles after stage 1
            feats.append(y)
        return feats


def resnet18(width: int = 64, in_channels: int = 3) -> ResNet:
    """ResNet-18 layout with stage widths ``(w, 2w, 4w, 8w)``; ``width=64`` is the original."""
    if width < 1:
        raise ValueError(f"resnet18 width must be >= 1, got {width}")
    return ResNet((width, 2 * width, 4 * width, 8 * width), (2, 2, 2, 2), in_channels)


_BLOCK_KEY = re.compile(r"^layer(\d)\.(\d+)\.(.+)$")


def _map_torchvision_key(key: str) -> str | None:
    """Our key for a torchvision ResNet key, or None for keys we drop (``fc.*``)."""
    if key.startswith("fc."):
        return None
    if key.startswith("conv1."):
        return "stem.conv." + key[len("conv1.") :]
    if key.startswith("bn1."):
        return "stem.bn." + key[len("bn1.") :]
    m = _BLOCK_KEY.match(key)
    if m is None:
        raise ValueError(f"unexpected key {key!r} in a torchvision ResNet state dict")
    stage, block, rest = int(m.group(1)) - 1, m.group(2), m.group(3)
    rest = rest.replace("downsample.", "shortcut.")
    return f"stages.{stage}.blocks.{block}.{rest}"


def map_torchvision_state_dict(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Rename a torchvision ResNet state dict's keys to this module's layout (drops ``fc``)."""
    out = {}
    for key, value in state.items():
        new = _map_torchvision_key(key)
        if new is not None:
            out[new] = value
    return out


def load_torchvision_resnet18(model: ResNet, path: str | os.PathLike[str]) -> ResNet:
    """Load torchvision-format ImageNet ResNet-18 weights from a local file into ``model``.

    Args:
        model: a :func:`resnet18` with ``width=64`` and 3 input channels.
        path: a ``torch.save``-d state dict (e.g. ``resnet18-f37072fd.pth``), loaded
            with ``weights_only=True`` so no arbitrary object is unpickled.

    Returns:
        ``model``, with its weights replaced.

    Raises:
        ValueError: the model is not a width-64 ResNet-18, or keys are missing,
            unexpected or of the wrong shape.
        FileNotFoundError: ``path`` does not exist.
    """
    if model.widths != (64, 128, 256, 512) or model.blocks != (2, 2, 2, 2):
        raise ValueError(
            f"ImageNet ResNet-18 weights need widths (64, 128, 256, 512) and blocks (2, 2, 2, 2), "
            f"got widths {model.widths} blocks {model.blocks}"
        )
    if not os.path.exists(path):
        raise FileNotFoundError(f"no ResNet-18 weights at {os.fspath(path)!r}")
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict):
        kind = type(state).__name__
        raise ValueError(f"{os.fspath(path)!r} does not hold a state dict (got {kind})")
    mapped = map_torchvision_state_dict(state)
    own = model.state_dict()
    missing = sorted(set(own) - set(mapped))
    unexpected = sorted(set(mapped) - set(own))
    wrong = sorted(k for k in set(own) & set(mapped) if own[k].shape != mapped[k].shape)
    if missing or unexpected or wrong:
        detail = [f"missing {missing[:5]}"] if missing else []
        detail += [f"unexpected {unexpected[:5]}"] if unexpected else []
        detail += [f"{k}: file {tuple(mapped[k].shape)} model {tuple(own[k].shape)}" for k in wrong]
        where = os.fspath(path)
        raise ValueError(f"ResNet-18 weights in {where!r} do not fit: " + "; ".join(detail[:8]))
    model.load_state_dict(mapped)
    return model
