import dataclasses

import numpy as np
import pytest
import torch

import lcd.detect.generic
from lcd.detect.config import detector_config
from lcd.detect.generic import GENERIC_SYNTH, gen1_threads, generation1_key, generic_detector
from lcd.experiments.datasets import ALL_DATASETS, parse_datasets
from lcd.priors.types import ObjectPrior

CFG = dataclasses.replace(detector_config("tiny"), gen1_iterations=2, batch_size=2)


def _refs(seed=0):
    return np.random.default_rng(seed).integers(0, 255, (3, 48, 64, 3), dtype=np.uint8)


def _priors():
    return [ObjectPrior(np.full((5, 5, 3), 200, np.uint8), np.ones((5, 5), bool), "box", "generic")]


def test_key_depends_on_everything_that_decides_the_detector():
    base = generation1_key(_refs(), _priors(), CFG, GENERIC_SYNTH, 0)
    assert base == generation1_key(_refs(), _priors(), CFG, GENERIC_SYNTH, 0)
    assert base != generation1_key(_refs(1), _priors(), CFG, GENERIC_SYNTH, 0)
    assert base != generation1_key(_refs(), _priors(), CFG, GENERIC_SYNTH, 1)
    assert base != generation1_key(_refs(), _priors(), dataclasses.replace(CFG, lr=1e-4), GENERIC_SYNTH, 0)
    assert base != generation1_key(
        _refs(), _priors(), CFG, dataclasses.replace(GENERIC_SYNTH, noise_std=0.0), 0
    )
    other = [ObjectPrior(np.full((5, 5, 3), 201, np.uint8), np.ones((5, 5), bool), "box", "generic")]
    assert base != generation1_key(_refs(), other, CFG, GENERIC_SYNTH, 0)


def test_generic_detector_is_cached(tmp_path):
    a, cached_a = generic_detector(_refs(), _priors(), CFG, 0, cache_dir=tmp_path, progress=False)
    b, cached_b = generic_detector(_refs(), _priors(), CFG, 0, cache_dir=tmp_path, progress=False)
    assert not cached_a and cached_b
    sa, sb = a.state_dict(), b.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert len(list(tmp_path.glob("gen1-*.pt"))) == 1


def test_generic_detector_checks_the_frame_size(tmp_path):
    with pytest.raises(ValueError, match="do not match the detector input"):
        generic_detector(np.zeros((2, 40, 40, 3), np.uint8), _priors(), CFG, 0, cache_dir=tmp_path)


def test_dataset_selection():
    assert len(parse_datasets("all")) == 8 and len(ALL_DATASETS) == 8
    assert parse_datasets("COR-2,LR-1") == [("living_room", 1), ("corridor", 2)]
    with pytest.raises(ValueError, match="unknown dataset 'XX-1'"):
        parse_datasets("XX-1")


def test_retrain_only_fields_share_one_generation1_detector(tmp_path):
    other = dataclasses.replace(CFG, retrain_iterations=CFG.retrain_iterations + 5, cache_dtype="float16")
    assert generation1_key(_refs(), _priors(), CFG, GENERIC_SYNTH, 0) == generation1_key(
        _refs(), _priors(), other, GENERIC_SYNTH, 0
    )
    generic_detector(_refs(), _priors(), CFG, 0, cache_dir=tmp_path, progress=False)
    model, cached = generic_detector(_refs(), _priors(), other, 0, cache_dir=tmp_path, progress=False)
    assert cached and model.cfg == other


def test_key_holds_the_generation1_thread_count(monkeypatch):
    monkeypatch.delenv("LCD_GEN1_THREADS", raising=False)
    assert gen1_threads() == 2
    two = generation1_key(_refs(), _priors(), CFG, GENERIC_SYNTH, 0)
    assert two == generation1_key(_refs(), _priors(), CFG, GENERIC_SYNTH, 0, threads=2)
    assert two != generation1_key(_refs(), _priors(), CFG, GENERIC_SYNTH, 0, threads=1)
    monkeypatch.setenv("LCD_GEN1_THREADS", "1")
    assert gen1_threads() == 1
    assert generation1_key(_refs(), _priors(), CFG, GENERIC_SYNTH, 0) != two


@pytest.mark.parametrize("raw", ["0", "-2", "two", "1.5"])
def test_bad_gen1_threads_named(monkeypatch, raw):
    monkeypatch.setenv("LCD_GEN1_THREADS", raw)
    with pytest.raises(ValueError, match=f"LCD_GEN1_THREADS must be an integer >= 1, got '{raw}'"):
        gen1_threads()


def test_training_runs_at_the_generation1_threads_and_restores_the_callers(tmp_path, monkeypatch):
    seen = []
    real = lcd.detect.generic.train_generation1

    def spy(*args, **kwargs):
        seen.append(torch.get_num_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(lcd.detect.generic, "train_generation1", spy)
    monkeypatch.setenv("LCD_GEN1_THREADS", "2")  # the default outside the tests
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        one, _ = generic_detector(_refs(), _priors(), CFG, 0, cache_dir=tmp_path, progress=False, threads=2)
        assert seen == [2] and torch.get_num_threads() == 1
        # the episode's own thread count does not change which detector it gets
        again, cached = generic_detector(_refs(), _priors(), CFG, 0, cache_dir=tmp_path, progress=False)
        assert cached and seen == [2]
    finally:
        torch.set_num_threads(before)
    with pytest.raises(ValueError, match="threads must be >= 1"):
        generic_detector(_refs(), _priors(), CFG, 0, cache_dir=tmp_path, progress=False, threads=0)


def test_training_says_what_it_does_and_where_it_caches(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("LCD_PROGRESS", raising=False)
    generic_detector(_refs(), _priors(), CFG, 0, cache_dir=tmp_path, progress=None, threads=1)
    err = capsys.readouterr().err
    path = next(tmp_path.glob("gen1-*.pt"))
    assert f"lcd: training generation 1 (seed 0): 2 steps at 1 torch thread(s), to be cached as {path}" in err
    assert "lcd: generation 1 trained in" in err
    monkeypatch.setenv("LCD_PROGRESS", "0")  # lcd --quiet
    generic_detector(_refs(), _priors(), CFG, 1, cache_dir=tmp_path, progress=None, threads=1)
    assert capsys.readouterr().err == ""
