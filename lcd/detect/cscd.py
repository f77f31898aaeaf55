"""The Siamese change detector (CSCD-Net style), split into encode and decode.

::

    ref  (B,3,H,W) -> normalise -> ResNet "ref"  -> r0 r1 r2 r3 r4   (strides 2 4 8 16 32)
    live (B,3,H,W) -> normalise -> ResNet "live" -> l0 l1 l2 l3 l4
                                  corr(r0, l0) at 1/2, corr(r2, l2) at 1/8 (LeakyReLU 0.1)

    features = [s2 = r0|l0|corr_fine, s4 = r1|l1, s8 = r2|l2|corr_coarse, s16 = r3|l3, s32 = r4|l4]
    (s2 = corr_fine alone with decoder_fine="corr_readout", below)

    decoder (U-Net, coarse to fine): at each level a 1x1 lateral conv of the skip,
    concatenated with the upsampled coarser output, then 3x3 conv+BN+ReLU (x depth);
    1x1 classifier at 1/2 resolution, bilinear upsampling of the logit to (H, W).

    decoder_fine="corr_readout" (the quick preset): s2 = corr_fine alone,
    and the 1/2 level has no convs: the classifier runs at 1/4, its logit is
    upsampled to 1/2 and a linear 1x1 read-out of the fine correlation is added.
    The branches' own 1/2 maps feed the fine correlation but are not kept, so
    the retraining cache holds 25 channels at 1/2 instead of 89 (quick), and no
    ReLU channel sits between the finest evidence and the logit: the 4-wide
    "convs" level of the quick preset lost its one change channel on some
    rooms (every output under 0.5; docs/detector.md).

As in CSCD-Net (Sakurada et al., ``cscdnet.py``) the two encoder branches have
separate weights (``enc1_*`` / ``enc2_*`` there, both initialised from the same
ImageNet ResNet-18), and correlation joins them at 1/8 and 1/2 resolution.
Differences, chosen for CPU budgets: no extra stride-64 conv5/conv6 block (the
decoder starts at ResNet stage 4), and light lateral-conv decoder levels
instead of residual decoder blocks.

Everything :meth:`CSCDNet.encode` computes depends only on the encoder, so a
frozen encoder's output (correlation included) can be cached and
:meth:`CSCDNet.decode` trained from the cache.

Input: float tensors (B, 3, H, W), RGB in the uint8 range [0, 255]; the model
divides by 255 and normalises with the ImageNet mean and std inside, so the
same weights work with ImageNet-pretrained encoders.
"""

from __future__ import annotations

import os

import torch
import torch.nn.functional as F
from torch import nn

from lcd.detect.config import DetectorConfig
from lcd.detect.correlation import Correlation
from lcd.detect.resnet import ResNet, load_torchvision_resnet18

__all__ = ["CSCDNet", "Features", "UNetDecoder"]

Features = list[torch.Tensor]  # [s2, s4, s8, s16, s32], each (B, C_i, H_i, W_i)

_IMAGENET_MEAN = (0.485, 0.456, 0.406)
_IMAGENET_STD = (0.229, 0.224, 0.225)


def _conv_bn_relu(cin: int, cout: int) -> list[nn.Module]:
    return [nn.Conv2d(cin, cout, 3, 1, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]


class DecoderLevel(nn.Module):
    """One U-Net level: lateral 1x1 of the skip, concat upsampled coarser map, 3x3 convs."""

    def __init__(self, skip_channels: int, coarser_channels: int, width: int, depth: int) -> None:
        super().__init__()
        self.lateral = nn.Conv2d(skip_channels, width, 1)
        layers = _conv_bn_relu(width + coarser_channels, width)
        for _ in range(depth - 1):
            layers += _conv_bn_relu(width, width)
        self.convs = nn.Sequential(*layers)

    def forward(self, skip: torch.Tensor, coarser: torch.Tensor | None) -> torch.Tensor:
        x = self.lateral(skip)  # (B, width, h, w)
        if coarser is not None:
            up = F.interpolate(coarser, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = torch.cat([x, up], dim=1)  # (B, width + coarser, h, w)
        return self.convs(x)


class UNetDecoder(nn.Module):
    """Coarse-to-fine decoder over features ``[s2, s4, s8, s16, s32]`` to a 1/2-res logit.

    ``fine_readout=True``: the 1/2 level is a linear read-out of its skip added
    to the upsampled 1/4 logit (see the module docstring; ``widths[-1]`` unused).
    """

    def __init__(
        self,
        skip_channels: tuple[int, ...],
        widths: tuple[int, ...],
        depth: int,
        fine_readout: bool = False,
    ) -> None:
        super().__init__()
        if len(skip_channels) != len(widths):
            raise ValueError(f"{len(skip_channels)} skip levels but {len(widths)} decoder widths")
        coarse_first = list(reversed(skip_channels))
        conv_levels = len(widths) - 1 if fine_readout else len(widths)
        levels, prev = [], 0
        for skip, width in zip(coarse_first[:conv_levels], widths[:conv_levels], strict=True):
            levels.append(DecoderLevel(skip, prev, width, depth))
            prev = width
        self.levels = nn.ModuleList(levels)  # coarse (1/32) to fine (1/2, or 1/4 before a read-out)
        self.classifier = nn.Conv2d(prev, 1, 1)
        # a 1x1 conv to one channel, as a matrix product over the channels-last skip (faster on CPU)
        self.fine_readout = nn.Linear(coarse_first[-1], 1, bias=False) if fine_readout else None

    def forward(self, features: Features) -> torch.Tensor:
        x = None
        for level, skip in zip(self.levels, reversed(features)):  # with a read-out the finest is left
            x = level(skip, x)
        logit = self.classifier(x)
        if self.fine_readout is None:
            return logit  # (B, 1, H/2, W/2)
        fine = features[0]  # (B, C, H/2, W/2)
        up = F.interpolate(logit, size=fine.shape[-2:], mode="bilinear", align_corners=False)
        return up + self.fine_readout(fine.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)  # (B, 1, H/2, W/2)


class CSCDNet(nn.Module):
    """Siamese ResNet encoders + correlation + U-Net decoder -> change logits.

    Args:
        cfg: the detector config (encoder width/blocks, correlation, decoder).
    """

    pixel_mean: torch.Tensor  # (1, 3, 1, 1) buffer, set in __init__
    pixel_std: torch.Tensor  # (1, 3, 1, 1) buffer, set in __init__

    def __init__(self, cfg: DetectorConfig) -> None:
        super().__init__()
        self.cfg = cfg
        w = cfg.encoder_width
        widths = (w, 2 * w, 4 * w, 8 * w)
        self.encoder_ref = ResNet(widths, cfg.encoder_blocks)
        self.encoder_live = ResNet(widths, cfg.encoder_blocks)
        self.corr_fine = Correlation(cfg.corr_fine_max_disp, cfg.corr_fine_stride)  # at 1/2
        self.corr_coarse = Correlation(cfg.corr_coarse_max_disp, cfg.corr_coarse_stride)  # 1/8
        c = self.encoder_ref.out_channels
        self._fine_readout = cfg.decoder_fine == "corr_readout"
        self.feature_channels: tuple[int, ...] = (
            self.corr_fine.out_channels if self._fine_readout else 2 * c[0] + self.corr_fine.out_channels,
            2 * c[1],
            2 * c[2] + self.corr_coarse.out_channels,
            2 * c[3],
            2 * c[4],
        )
        self.decoder = UNetDecoder(
            self.feature_channels, cfg.decoder_widths, cfg.decoder_depth, self._fine_readout
        )
        mean = torch.tensor(_IMAGENET_MEAN).view(1, 3, 1, 1) * 255.0
        std = torch.tensor(_IMAGENET_STD).view(1, 3, 1, 1) * 255.0
        self.register_buffer("pixel_mean", mean, persistent=False)
        self.register_buffer("pixel_std", std, persistent=False)
        self._encoder_frozen = False

    # --- encoder -------------------------------------------------------------------------
    def encoders(self) -> list[ResNet]:
        """The two encoder branches (everything :meth:`encode` has weights in)."""
        return [self.encoder_ref, self.encoder_live]

    def _check_input(self, ref: torch.Tensor, live: torch.Tensor) -> None:
        if ref.ndim != 4 or ref.shape[1] != 3 or ref.shape != live.shape:
            raise ValueError(
                f"ref and live must both be (B, 3, H, W), got {tuple(ref.shape)} and {tuple(live.shape)}"
            )
        if not ref.is_floating_point() or not live.is_floating_point():
            raise ValueError(f"ref/live must be float tensors in [0, 255], got {ref.dtype}, {live.dtype}")

    def _normalise(self, x: torch.Tensor) -> torch.Tensor:
        # channels-last: CPU (oneDNN) convs with few output channels run about 2x faster
        x = (x - self.pixel_mean) / self.pixel_std  # (B, 3, H, W)
        return x.contiguous(memory_format=torch.channels_last)

    def encode_ref(self, ref: torch.Tensor) -> Features:
        """The reference branch's five maps of ``ref`` (what :meth:`encode` takes as ``ref_maps``)."""
        return self.encoder_ref(self._normalise(ref))

    def encode(self, ref: torch.Tensor, live: torch.Tensor, ref_maps: Features | None = None) -> Features:
        """Features ``[s2, s4, s8, s16, s32]`` of a pair (float, [0, 255], (B, 3, H, W)).

        ``ref_maps``: :meth:`encode_ref` of this very ``ref``, computed before
        (``lcd.detect.ref_cache``); the reference branch is then not run again.
        """
        self._check_input(ref, live)
        r = self.encode_ref(ref) if ref_maps is None else ref_maps  # 5 maps
        v = self.encoder_live(self._normalise(live))
        cf = F.leaky_relu(self.corr_fine(r[0], v[0]), 0.1)  # (B, Df, H/2, W/2)
        cc = F.leaky_relu(self.corr_coarse(r[2], v[2]), 0.1)  # (B, Dc, H/8, W/8)
        feats = [
            cf if self._fine_readout else torch.cat([r[0], v[0], cf], dim=1),
            torch.cat([r[1], v[1]], dim=1),
            torch.cat([r[2], v[2], cc], dim=1),
            torch.cat([r[3], v[3]], dim=1),
            torch.cat([r[4], v[4]], dim=1),
        ]
        return [f.contiguous(memory_format=torch.channels_last) for f in feats]

    # --- decoder -------------------------------------------------------------------------
    def decode(self, features: Features, size: tuple[int, int] | None = None) -> torch.Tensor:
        """Change logits (B, 1, H, W) from :meth:`encode` output.

        Args:
            features: the five feature maps of :meth:`encode`.
            size: output (H, W) in pixels; default twice the 1/2-resolution map.
        """
        if len(features) != 5:
            raise ValueError(f"decode needs 5 feature maps, got {len(features)}")
        got = tuple(f.shape[1] for f in features)
        if got != self.feature_channels:
            want = self.feature_channels
            raise ValueError(f"feature channels {got} do not match the model's {want}")
        logits = self.decoder(features)  # (B, 1, H/2, W/2)
        if size is None:
            size = (2 * features[0].shape[-2], 2 * features[0].shape[-1])
        return F.interpolate(logits, size=size, mode="bilinear", align_corners=False)

    def forward(
        self, ref: torch.Tensor, live: torch.Tensor, ref_maps: Features | None = None
    ) -> torch.Tensor:
        """Change logits (B, 1, H, W) of pairs of float (B, 3, H, W) images in [0, 255]."""
        return self.decode(self.encode(ref, live, ref_maps), size=(ref.shape[-2], ref.shape[-1]))

    # --- freezing --------------------------------------------------------------------------
    @property
    def encoder_frozen(self) -> bool:
        """True after :meth:`freeze_encoder`: encoder weights fixed, its BN in eval mode."""
        return self._encoder_frozen

    def freeze_encoder(self) -> CSCDNet:
        """Fix the encoder: no gradients, BatchNorm statistics frozen (eval mode) for good."""
        self._encoder_frozen = True
        for enc in self.encoders():
            enc.requires_grad_(False)
            enc.eval()
        return self

    def train(self, mode: bool = True) -> CSCDNet:
        super().train(mode)
        if self._encoder_frozen:
            for enc in self.encoders():
                enc.eval()
        return self

    def load_imagenet_encoders(self, path: str | os.PathLike[str]) -> CSCDNet:
        """Initialise both branches from one torchvision-format ResNet-18 file (width 64)."""
        for enc in self.encoders():
            load_torchvision_resnet18(enc, path)
        return self
