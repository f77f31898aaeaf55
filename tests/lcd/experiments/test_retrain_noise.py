"""The retraining-noise table: families of salted variants, their spread over salts, pooled over datasets."""

import json

import numpy as np
import pytest

from lcd.experiments.retrain_noise import family_of, main, spreads, table


def _rec(dataset, variant, policy, first, last):
    gens = [{"test": {"average_precision": first, "f_score": first}},
            {"test": {"average_precision": last, "f_score": last / 2}}]  # fmt: skip
    return {"dataset": dataset, "seed": 0, "variant": variant, "policy": policy, "generations": gens}


def test_salted_variants_join_their_family():
    assert family_of("cos-salt12") == ("cos", 12)
    assert family_of("cos") == ("cos", 0)
    assert family_of("v1-salt") == ("v1-salt", 0)  # no number: a name of its own


def test_the_spread_is_the_sd_over_salts_pooled_as_the_root_mean_variance():
    finals = {"LR-1": [0.20, 0.22, 0.27], "CR-1": [0.40, 0.40]}
    recs = [_rec(ds, "cos" + ("" if k == 0 else f"-salt{k}"), "paper", 0.1, x)
            for ds, xs in finals.items() for k, x in enumerate(xs)]  # fmt: skip
    recs.append(_rec("CS-1", "cos", "paper", 0.1, 0.9))  # one salt only: no spread, left out
    (row,) = spreads(recs)
    sd_lr = float(np.std([20.0, 22.0, 27.0], ddof=1))
    assert row.family == "cos" and row.datasets == 2 and row.salts == 2
    assert row.per_dataset_sd == pytest.approx({"CR-1 seed 0": 0.0, "LR-1 seed 0": sd_lr})
    assert row.pooled_sd == pytest.approx(np.sqrt(sd_lr**2 / 2))
    assert row.mean == pytest.approx((23.0 + 40.0) / 2)
    assert row.gain_over_gen1 == pytest.approx((13.0 + 30.0) / 2)
    assert spreads(recs, "f_score")[0].pooled_sd == pytest.approx(row.pooled_sd / 2)
    assert "| cos | paper | 2 | 2 | 31.5 | +21.5 |" in table([row], "average_precision")
    with pytest.raises(ValueError, match="unknown score 'iou'"):
        spreads(recs, "iou")


def test_the_command_names_a_folder_without_salted_pairs(tmp_path, capsys):
    (tmp_path / "records").mkdir()
    (tmp_path / "records" / "a.json").write_text(json.dumps(_rec("LR-1", "v1", "paper", 0.1, 0.2)))
    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path)])
    assert exc.value.code == 2 and "two retraining salts" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([str(tmp_path / "missing")])
    assert "not a folder of records" in capsys.readouterr().err
