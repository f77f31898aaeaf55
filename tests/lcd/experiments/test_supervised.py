import numpy as np
import pytest

from lcd.align import AlignedRound
from lcd.data.pairs import PairBatch
from lcd.detect.generic import GENERIC_SYNTH
from lcd.experiments.supervised import SupervisedConfig, labelled_pairs, mixed_sampler, train_supervised


def _pairs(n, value):
    ref = np.full((n, 8, 8, 3), value, np.uint8)
    return PairBatch(ref, ref.copy(), np.zeros((n, 8, 8), bool), np.ones((n, 8, 8), bool))


def test_mixed_sampler_share():
    real = _pairs(5, 200)
    sample = mixed_sampler(real, lambda rng, n: _pairs(n, 7), real_share=0.25)
    b = sample(np.random.default_rng(0), 8)
    assert len(b) == 8
    assert (b.ref[:2] == 200).all() and (b.ref[2:] == 7).all()
    assert len(mixed_sampler(real, lambda rng, n: _pairs(n, 7), 1.0)(np.random.default_rng(0), 4)) == 4


def test_config_and_input_errors():
    with pytest.raises(ValueError, match="unknown supervised mode"):
        SupervisedConfig(mode="oracle")
    with pytest.raises(ValueError, match="real_share"):
        SupervisedConfig(real_share=0.0)
    with pytest.raises(ValueError, match="at least one labelled pair"):
        mixed_sampler(_pairs(1, 0).subset(slice(0, 0)), lambda rng, n: _pairs(n, 0), 0.5)
    unlabelled = AlignedRound("extra", _pairs(2, 0), (), labelled=False)
    with pytest.raises(ValueError, match="no ground truth"):
        labelled_pairs(unlabelled)


def test_decoder_recipe_needs_the_generic_detector(fast_budget):
    from lcd.priors import generic_bank

    refs = np.zeros((2, fast_budget.height, fast_budget.width, 3), np.uint8)
    bank = generic_bank(1, 0, size=16)
    pairs = PairBatch(refs, refs.copy(), np.zeros(refs.shape[:3], bool), np.ones(refs.shape[:3], bool))
    with pytest.raises(ValueError, match="pass generic="):
        train_supervised(pairs, refs, bank, fast_budget, GENERIC_SYNTH, 0)
