"""The object prior filter: learns a separable toy task, reproducible, saves and loads."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from lcd.priors.filter import EdgeClassifier, PriorFilter, filter_config
from lcd.priors.filter_config import FILTER_PRESETS, FilterConfig
from lcd.priors.filter_data import batches, sample_background_crops
from lcd.priors.types import ObjectPrior


def _rectangle(rng: np.random.Generator) -> ObjectPrior:
    """A crisp filled rectangle on a flat background: strong, straight edges."""
    h, w = (int(v) for v in rng.integers(20, 48, 2))
    rgb = np.full((h, w, 3), rng.integers(0, 256, 3), np.uint8)
    y0, x0 = (int(v) for v in rng.integers(2, 6, 2))
    rgb[y0 : h - y0, x0 : w - x0] = rng.integers(0, 256, 3)
    return ObjectPrior(rgb, np.ones((h, w), bool), "box", "detected")


def _noise(rng: np.random.Generator, h: int = 120, w: int = 160) -> np.ndarray:
    return rng.integers(0, 256, (h, w, 3), dtype=np.uint8)


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """One torch thread: reproducible scores, and no spinning threads on a shared CPU."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def toy():
    rng = np.random.default_rng(0)
    train = [_rectangle(rng) for _ in range(48)]
    backgrounds = [_noise(rng) for _ in range(4)]
    test_pos = [_rectangle(rng) for _ in range(40)]
    test_neg = [_noise(rng, *(int(v) for v in rng.integers(20, 48, 2))) for _ in range(40)]
    return train, backgrounds, test_pos, test_neg


@pytest.fixture(scope="module")
def fitted(toy):
    train, backgrounds, _, _ = toy
    f = PriorFilter(filter_config("tiny"))
    f.fit(train, backgrounds=backgrounds, rng=np.random.default_rng(1))
    return f


def test_learns_rectangles_versus_noise(toy, fitted):
    _, _, test_pos, test_neg = toy
    pos, neg = fitted.score(test_pos), fitted.score(test_neg)
    accuracy = ((pos >= 0.5).sum() + (neg < 0.5).sum()) / (len(pos) + len(neg))
    assert accuracy >= 0.85, (accuracy, pos.mean(), neg.mean())
    report = fitted.report
    assert report.positives == 48 and report.negatives == report.sampled_negatives == 48
    assert len(report.epoch_loss) == FILTER_PRESETS["tiny"].epochs
    assert report.epoch_loss[-1] < report.epoch_loss[0]


def test_filter_sets_scores_and_keeps_order(toy, fitted):
    _, _, test_pos, _ = toy
    kept, scores = fitted.filter(test_pos[:10], threshold=0.5)
    assert scores.shape == (10,) and scores.dtype == np.float64
    assert [k.filter_score for k in kept] == [float(s) for s in scores if s >= 0.5]
    assert all(k.filter_score is not None for k in kept) and test_pos[0].filter_score is None
    assert fitted.filter(test_pos[:3], threshold=1.0)[0] == [] or scores.max() == 1.0
    with pytest.raises(ValueError, match="threshold"):
        fitted.filter(test_pos, threshold=1.5)
    assert fitted.score([]).shape == (0,)


def test_same_seed_same_scores(toy):
    train, backgrounds, test_pos, test_neg = toy
    config = filter_config("tiny", epochs=1)
    state = torch.get_rng_state()
    runs = []
    for _ in range(2):
        f = PriorFilter(config)
        f.fit(train[:24], backgrounds=backgrounds, rng=np.random.default_rng(5))
        runs.append(f.score(test_pos[:8] + test_neg[:8]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert torch.equal(state, torch.get_rng_state())  # the global torch generator is untouched
    f.fit(train[:24], backgrounds=backgrounds, rng=np.random.default_rng(6))
    assert not np.array_equal(runs[0], f.score(test_pos[:8] + test_neg[:8]))


def test_save_load_round_trip(tmp_path, toy, fitted):
    _, _, test_pos, test_neg = toy
    fitted.save(tmp_path / "f")
    loaded = PriorFilter.load(tmp_path / "f")
    assert loaded.config == fitted.config
    items = test_pos[:5] + test_neg[:5]
    np.testing.assert_array_equal(loaded.score(items), fitted.score(items))
    assert json.loads((tmp_path / "f" / "filter.json").read_text())["config"]["preset"] == "tiny"
    with pytest.raises(FileNotFoundError, match="not a saved PriorFilter"):
        PriorFilter.load(tmp_path / "nothing")


def test_non_finite_loss_is_an_error(toy):
    train, backgrounds, _, _ = toy
    f = PriorFilter(filter_config("tiny", lr=1e30, epochs=3))
    with pytest.raises(FloatingPointError, match="non-finite loss"):
        f.fit(train[:16], backgrounds=backgrounds, rng=np.random.default_rng(0))


def test_fit_needs_positives_negatives_and_rng(toy):
    train, backgrounds, _, _ = toy
    f = PriorFilter(filter_config("tiny"))
    with pytest.raises(ValueError, match="negatives"):
        f.fit(train, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="positive"):
        f.fit([], backgrounds=backgrounds, rng=np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng"):
        f.fit(train, backgrounds=backgrounds)
    with pytest.raises(RuntimeError, match="not fitted"):
        f.score(train)


def test_presets_and_config_errors():
    assert set(FILTER_PRESETS) == {"tiny", "quick", "paper"}
    paper = filter_config("paper")
    assert (paper.edge_size, paper.batch_size, paper.lr, paper.epochs) == (224, 32, 1e-3, 10)
    assert paper.widths == (64, 128, 256, 512) and paper.blocks == (2, 2, 2, 2)
    assert filter_config("tiny", epochs=2).epochs == 2
    assert FilterConfig.from_dict(paper.to_dict()) == paper
    with pytest.raises(ValueError, match=r"valid ones: \['tiny', 'quick', 'paper'\]"):
        filter_config("huge")
    with pytest.raises(ValueError, match="unknown FilterConfig fields"):
        filter_config("tiny", epoch=3)
    with pytest.raises(ValueError, match="batch_size"):
        dataclasses.replace(paper, batch_size=1)


def test_paper_network_is_resnet18_on_edges():
    model = EdgeClassifier(filter_config("paper")).eval()
    n_params = sum(p.numel() for p in model.parameters())
    assert 11_000_000 < n_params < 11_300_000  # ResNet-18 (one input channel) + a linear head
    with torch.no_grad():
        assert model(torch.zeros(2, 1, 224, 224)).shape == (2,)


def test_background_crops_and_batches():
    rng = np.random.default_rng(0)
    images = [_noise(rng, 50, 70)]
    crops = sample_background_crops(images, 20, [(30, 10), (200, 200)], rng, (0.5, 2.0), 8)
    assert len(crops) == 20
    for c in crops:
        assert 8 <= c.shape[0] <= 50 and 8 <= c.shape[1] <= 70 and c.dtype == np.uint8
    again = sample_background_crops(
        images, 20, [(30, 10), (200, 200)], np.random.default_rng(0).spawn(1)[0], (0.5, 2.0), 8
    )
    assert len(again) == 20
    with pytest.raises(ValueError, match=r"backgrounds\[0\]"):
        sample_background_crops([np.zeros((5, 5))], 1, [(3, 3)], rng)
    parts = batches(33, 32, rng)
    assert [len(p) for p in parts] == [33] and sorted(np.concatenate(parts)) == list(range(33))
