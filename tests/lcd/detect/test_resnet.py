"""ResNet: output shapes, width scaling and torchvision key mapping."""

from __future__ import annotations

import pytest
import torch

from lcd.detect.resnet import ResNet, load_torchvision_resnet18, resnet18


def _torchvision_layout_state(width: int = 64, seed: int = 0) -> dict[str, torch.Tensor]:
    """A ResNet-18 state dict in torchvision's key layout, built by hand (random values)."""
    g = torch.Generator().manual_seed(seed)
    state: dict[str, torch.Tensor] = {}

    def bn(prefix: str, c: int) -> None:
        state[f"{prefix}.weight"] = torch.rand(c, generator=g)
        state[f"{prefix}.bias"] = torch.rand(c, generator=g)
        state[f"{prefix}.running_mean"] = torch.rand(c, generator=g)
        state[f"{prefix}.running_var"] = torch.rand(c, generator=g) + 0.5
        state[f"{prefix}.num_batches_tracked"] = torch.tensor(7)

    state["conv1.weight"] = torch.randn(width, 3, 7, 7, generator=g)
    bn("bn1", width)
    prev = width
    for layer, w in enumerate((width, 2 * width, 4 * width, 8 * width), start=1):
        for block in range(2):
            cin = prev if block == 0 else w
            p = f"layer{layer}.{block}"
            state[f"{p}.conv1.weight"] = torch.randn(w, cin, 3, 3, generator=g)
            bn(f"{p}.bn1", w)
            state[f"{p}.conv2.weight"] = torch.randn(w, w, 3, 3, generator=g)
            bn(f"{p}.bn2", w)
            if block == 0 and layer > 1:
                state[f"{p}.downsample.0.weight"] = torch.randn(w, cin, 1, 1, generator=g)
                bn(f"{p}.downsample.1", w)
        prev = w
    state["fc.weight"] = torch.randn(1000, 8 * width, generator=g)
    state["fc.bias"] = torch.randn(1000, generator=g)
    return state


def test_feature_shapes_and_channels() -> None:
    model = ResNet(widths=(4, 8, 16, 32), blocks=(1, 1, 1, 1))
    feats = model(torch.zeros(2, 3, 64, 96))
    assert model.out_channels == (4, 4, 8, 16, 32)
    strides = (2, 4, 8, 16, 32)
    expected = [(2, c, 64 // s, 96 // s) for c, s in zip(model.out_channels, strides, strict=True)]
    assert [tuple(f.shape) for f in feats] == expected


def test_resnet18_width_scales_all_stages() -> None:
    assert resnet18(width=8).out_channels == (8, 8, 16, 32, 64)
    assert resnet18().out_channels == (64, 64, 128, 256, 512)


def test_bad_config_raises() -> None:
    with pytest.raises(ValueError, match="equal length"):
        ResNet(widths=(4, 8), blocks=(1,))
    with pytest.raises(ValueError, match="width"):
        resnet18(width=0)


def test_torchvision_key_mapping_loads_every_tensor(tmp_path) -> None:
    state = _torchvision_layout_state()
    path = tmp_path / "resnet18.pth"
    torch.save(state, path)
    model = load_torchvision_resnet18(resnet18(), path)
    own = model.state_dict()
    assert torch.equal(own["stem.conv.weight"], state["conv1.weight"])
    assert torch.equal(own["stem.bn.running_var"], state["bn1.running_var"])
    assert torch.equal(own["stages.2.blocks.1.conv2.weight"], state["layer3.1.conv2.weight"])
    shortcut_bias = own["stages.3.blocks.0.shortcut.1.bias"]
    assert torch.equal(shortcut_bias, state["layer4.0.downsample.1.bias"])
    n_mapped = sum(1 for k in state if not k.startswith("fc."))
    assert len(own) == n_mapped


def test_torchvision_loading_errors(tmp_path) -> None:
    state = _torchvision_layout_state()
    path = tmp_path / "w.pth"
    torch.save(state, path)
    with pytest.raises(ValueError, match="widths"):
        load_torchvision_resnet18(resnet18(width=32), path)
    del state["layer2.0.conv1.weight"]
    torch.save(state, path)
    with pytest.raises(ValueError, match="missing"):
        load_torchvision_resnet18(resnet18(), path)
    state = _torchvision_layout_state()
    state["layer1.0.conv1.weight"] = torch.zeros(64, 64, 1, 1)
    torch.save(state, path)
    with pytest.raises(ValueError, match="layer1|stages.0"):
        load_torchvision_resnet18(resnet18(), path)
    with pytest.raises(FileNotFoundError):
        load_torchvision_resnet18(resnet18(), tmp_path / "absent.pth")
