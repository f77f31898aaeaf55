"""The validation-setting study: rank and step agreement computed by hand on made-up records."""

import math

import pytest

from agents.benchmark_validation import agreement, main, validation_score


def _gen(test_ap, val_f, val_ap, each=None):
    g = {"test": {"average_precision": test_ap, "f_score": test_ap},
         "validation": {"f_score": val_f, "average_precision": val_ap}}  # fmt: skip
    if each is not None:
        g["validation_each"] = [{"f_score": f, "average_precision": a} for f, a in each]
    return g


def _rec(policy, gens, seed=0):
    return {"dataset": "LR-1", "seed": seed, "variant": "v1", "policy": policy, "generations": gens}


def test_the_setting_that_ranks_as_the_test_does_scores_one_and_the_reversed_minus_one():
    # pooled AP follows the test exactly; the first drive's F is reversed; pooled F is constant
    recs = []
    for seed in (0, 1):
        for k, policy in enumerate(["a", "b", "c"]):
            t = 0.1 * (k + 1)
            first = _gen(0.0, 0.5, 0.5, each=[(0.5, 0.5), (0.5, 0.5)])
            last = _gen(t, 0.4, t, each=[(0.9 - t, 0.2), (0.0, 0.0)])
            recs.append(_rec(policy, [first, last], seed))
    got = {a.setting: a for a in agreement(recs)}
    assert got["AP, pooled drives"].rank_rho == pytest.approx(1.0)
    assert got["AP, pooled drives"].rank_units == 2
    assert got["F, first drive"].rank_rho == pytest.approx(-1.0)
    assert math.isnan(got["F, pooled drives"].rank_rho) and got["F, pooled drives"].rank_units == 0
    # steps: test +0.1, +0.2, +0.3 (twice); pooled AP changes -0.4, -0.3, -0.2: same order, opposite sign
    assert got["AP, pooled drives"].steps == 6
    assert got["AP, pooled drives"].step_rho == pytest.approx(1.0)
    assert got["AP, pooled drives"].step_sign == 0.0
    assert got["AP, first drive"].step_sign == 0.0  # 0.2 - 0.5 < 0 while the test rose


def test_one_drive_records_have_no_pooled_setting_and_bad_input_is_refused(tmp_path, capsys):
    g = _gen(0.3, 0.4, 0.5)
    assert validation_score(g, "f_score", "first") == 0.4
    assert validation_score(g, "f_score", "pooled") is None
    with pytest.raises(ValueError, match="which must be"):
        validation_score(g, "f_score", "mean")
    with pytest.raises(ValueError, match="no records"):
        agreement([])
    assert main([str(tmp_path)]) == 1 and "error" in capsys.readouterr().err
