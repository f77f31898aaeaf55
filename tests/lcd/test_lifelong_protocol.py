"""The lifelong protocol's retraining options: rejection that teaches, balanced batches, the retraining salt."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from lcd.detect.checkpoint import load_checkpoint
from lcd.detect.config import detector_config
from lcd.detect.generic import GENERIC_SYNTH
from lcd.detect.train import build_detector, retrain_decoder
from lcd.kb import DetectedEntry, RejectedEntry, verify
from lcd.lifelong import Admission, LifelongRun, lifelong_config
from lcd.lifelong.generation import retrain_rate
from lcd.lifelong.training import balanced_set, pseudo_pairs
from lcd.sim import Workspace

NEGATIVE = lifelong_config("tiny", threshold=0.2, rejected="negative")


@pytest.fixture(scope="module")
def dataset():
    with Workspace("living_room", seed=0, preset="tiny") as ws:
        return ws.dataset(test_group=1, seen_test=True)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("gen1cache")


def _admit(bits_of):
    def policy(obs, ctx):
        return Admission(bits_of(len(obs)), False, "test")

    return policy


REJECT_ALL = _admit(lambda n: np.zeros(n, bool))
ADMIT_ALL = _admit(lambda n: np.ones(n, bool))


def _one_generation(root, dataset, cfg, cache, policy):
    run = LifelongRun(root, dataset, cfg, seed=0, cache_dir=cache)
    obs = run.observe(dataset.retrain.name)
    result = run.apply(obs, policy(obs, run.context(dataset.retrain.name)))
    return run, obs, result


@pytest.fixture(scope="module")
def rejected_run(dataset, cache, tmp_path_factory):
    root = tmp_path_factory.mktemp("rejected")
    run, obs, result = _one_generation(root, dataset, NEGATIVE, cache, REJECT_ALL)
    yield run, obs, result
    run.close()


def test_rejected_candidates_are_kept_and_teach_not_change(rejected_run):
    run, obs, result = rejected_run
    assert len(obs) > 0
    rows = run.kb.entries(2, kind="detected")
    assert len(rows) == len(obs) and all(isinstance(e, RejectedEntry) for e in rows)
    assert (
        result.admitted == 0
        and result.kb_counts["rejected"] == len(obs)
        and result.kb_counts["detected"] == 0
    )
    pairs = pseudo_pairs(run.kb, 2, NEGATIVE)
    assert pairs is not None and len(pairs) == len(set(obs.frame_of.tolist()))
    assert not pairs.change.any() and pairs.valid.any()  # every pixel of those frames: not change
    assert verify(run.root / "kb").ok


def test_ignore_mode_drops_the_frames_whose_candidates_were_all_rejected(rejected_run):
    run, _, _ = rejected_run
    assert pseudo_pairs(run.kb, 2, replace(NEGATIVE, rejected="ignore")) is None


def test_ignore_mode_stores_no_rejected_candidates(dataset, cache, tmp_path):
    cfg = replace(NEGATIVE, rejected="ignore")
    run, obs, result = _one_generation(tmp_path, dataset, cfg, cache, REJECT_ALL)
    with run:
        assert len(obs) > 0 and run.kb.count(kind="detected") == 0 and "rejected" not in result.kb_counts


def test_a_negative_run_resumes_with_its_results(rejected_run, dataset, cache):
    run, _, result = rejected_run
    with LifelongRun(run.root.parent / "resumed", dataset, NEGATIVE, seed=0, cache_dir=cache) as fresh:
        obs = fresh.observe(dataset.retrain.name)
        fresh.apply(obs, Admission(np.zeros(len(obs), bool), False, "test"))
    with LifelongRun(run.root.parent / "resumed", dataset, NEGATIVE, seed=0, cache_dir=cache) as again:
        assert again.generation == 2 and again.results[-1].to_json() == result.to_json()


def test_balanced_batches_share_their_randomness_whatever_was_admitted(
    rejected_run, dataset, cache, tmp_path
):
    cfg = replace(NEGATIVE, sampling="balanced", kb_share=0.6)
    admitted, _, _ = _one_generation(tmp_path, dataset, NEGATIVE, cache, ADMIT_ALL)
    with admitted:
        assert all(
            isinstance(e, DetectedEntry) for e in admitted.kb.entries(2, kind="detected", source="detected")
        )
        a, ia = balanced_set(admitted.kb, 2, cfg, GENERIC_SYNTH, seed=5, iterations=40, batch_size=4)
    b, ib = balanced_set(rejected_run[0].kb, 2, cfg, GENERIC_SYNTH, seed=5, iterations=40, batch_size=4)
    n_frames = len(pseudo_pairs(rejected_run[0].kb, 2, cfg))
    assert np.array_equal(ia, ib) and ia.shape == (40, 4)
    assert abs(np.mean(ia < n_frames) - 0.6) < 0.1  # share of slots from the knowledge base's frames
    assert np.array_equal(a.live[:n_frames], b.live[:n_frames])  # the same frames, labelled differently
    assert a.change[:n_frames].any() and not b.change[:n_frames].any()
    same = [k for k in range(n_frames, len(a)) if np.array_equal(a.live[k], b.live[k])]
    assert len(same) >= 0.3 * (len(a) - n_frames)  # the pairs both drew from the generic bank are identical


def test_balanced_index_reaches_every_source_and_stays_in_range(rejected_run):
    cfg = replace(NEGATIVE, sampling="balanced", kb_share=1.0)
    pairs, index = balanced_set(
        rejected_run[0].kb, 2, cfg, GENERIC_SYNTH, seed=0, iterations=30, batch_size=4
    )
    n_frames = len(pseudo_pairs(rejected_run[0].kb, 2, cfg))
    assert index.max() < n_frames  # kb_share 1: only the knowledge base's frames
    cfg = replace(cfg, kb_share=0.0)
    pairs, index = balanced_set(
        rejected_run[0].kb, 2, cfg, GENERIC_SYNTH, seed=0, iterations=30, batch_size=4
    )
    assert index.min() >= n_frames and index.max() < len(pairs)


def test_retrain_seed_salts_the_retraining_and_zero_keeps_the_identity(dataset, cache, tmp_path):
    assert "retrain_seed" not in NEGATIVE.to_dict()
    assert replace(NEGATIVE, retrain_seed=1).to_dict()["retrain_seed"] == 1
    weights = []
    for salt in (0, 1):
        run, _, _ = _one_generation(tmp_path / str(salt), dataset, replace(NEGATIVE, retrain_seed=salt), cache,
                                    REJECT_ALL)  # fmt: skip
        with run:
            weights.append(load_checkpoint(run.checkpoint_path(2))[0].state_dict())
    assert any(not torch.equal(weights[0][k], weights[1][k]) for k in weights[0])


def test_the_seen_group_test_is_scored_and_recorded(rejected_run, dataset):
    _, _, result = rejected_run
    assert dataset.test_seen is not None and dataset.test_seen.name == "seen_group2"
    assert dataset.test_seen.groups == (2,) and dataset.test_seen.name in dataset.rounds()
    d = result.to_json()
    assert set(d["test_seen"]) == {"precision", "recall", "f_score", "average_precision"}
    assert 0.0 <= d["test"]["average_precision"] <= 1.0


@pytest.mark.parametrize(
    "field, value",
    [("rejected", "drop"), ("sampling", "uniform"), ("kb_share", 1.5), ("kb_share", -0.1), ("kb_share", True),
     ("retrain_seed", -1), ("retrain_seed", True), ("retrain_schedule", "linear")],
)  # fmt: skip
def test_bad_protocol_values_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field.replace("_", ".") if field != "rejected" else "rejected mode"):
        lifelong_config("tiny", **{field: value})


def test_the_cosine_retrain_schedule_falls_from_the_rate_to_zero_and_constant_keeps_the_identity():
    assert retrain_rate("constant", 1e-3, 300) is None
    rate = retrain_rate("cosine", 1e-3, 300)
    assert rate is not None and rate(0) == 1e-3 and rate(150) == pytest.approx(5e-4)
    assert all(rate(i) > rate(i + 1) > 0 for i in range(299))
    assert "retrain_schedule" not in NEGATIVE.to_dict()
    assert replace(NEGATIVE, retrain_schedule="cosine").to_dict()["retrain_schedule"] == "cosine"
    with pytest.raises(ValueError, match="schedule 'step'"):
        retrain_rate("step", 1e-3, 300)


def test_retraining_refuses_an_index_of_the_wrong_shape_or_range():
    cfg = replace(detector_config("tiny"), retrain_iterations=2)
    model = build_detector(cfg, seed=0)
    with Workspace("living_room", seed=0, preset="tiny") as ws:
        ref = ws.drive("reference").frames[0].rgb
    from lcd.data.pairs import PairBatch

    pairs = PairBatch(
        ref[None], ref[None], np.zeros((1, *ref.shape[:2]), bool), np.ones((1, *ref.shape[:2]), bool)
    )
    with pytest.raises(ValueError, match="shape"):
        retrain_decoder(model, cfg, pairs, 0, progress=False, index=np.zeros((3, cfg.batch_size), np.int64))
    with pytest.raises(ValueError, match="outside"):
        retrain_decoder(model, cfg, pairs, 0, progress=False, index=np.ones((2, cfg.batch_size), np.int64))


def test_several_validation_drives_are_pooled_into_one_score(dataset, cache, tmp_path):
    from lcd.metrics import average_precision, pooled_scores

    with Workspace("living_room", seed=0, preset="tiny") as ws:
        two = ws.dataset(test_group=1, validation_drives=2)
        with pytest.raises(ValueError, match="validation_drives must be an int >= 1"):
            ws.dataset(test_group=1, validation_drives=0)
    assert [r.name for r in two.validations] == ["val_group2", "val_group2_2"]
    assert two.validation_extra[0].groups == (2,) and "val_group2_2" in two.rounds()
    assert two.validation.frames[0].rgb.tobytes() == dataset.validation.frames[0].rgb.tobytes()
    with LifelongRun(tmp_path, two, NEGATIVE, seed=0, cache_dir=cache) as run:
        got = run.results[-1].validation
        a, b = run.aligned("val_group2"), run.aligned("val_group2_2")
        from lcd.detect.train import predict

        prob = np.concatenate([predict(run.model, x.pairs.ref, x.pairs.live) for x in (a, b)])
        change = np.concatenate([a.pairs.change, b.pairs.change])
        valid = np.concatenate([a.pairs.valid, b.pairs.valid])
        want = pooled_scores(prob > NEGATIVE.threshold, change, valid)
        assert got.f_score == pytest.approx(want.f_score)
        assert got.average_precision == pytest.approx(average_precision(prob, change, valid))
        each = run.results[-1].validation_each  # each drive alone, for the validation-setting study
        assert each is not None and len(each) == 2
        n = len(a.pairs.change)
        assert each[0].average_precision == pytest.approx(
            average_precision(prob[:n], a.pairs.change, a.pairs.valid)
        )
        assert each[1].f_score == pytest.approx(
            pooled_scores(prob[n:] > NEGATIVE.threshold, b.pairs.change, b.pairs.valid).f_score)  # fmt: skip
        line = run.results[-1].to_json()
        assert [v["f_score"] for v in line["validation_each"]] == [e.f_score for e in each]
    with LifelongRun(tmp_path, two, NEGATIVE, seed=0, cache_dir=cache) as again:  # resumed from metrics.jsonl
        assert again.results[-1].validation_each == each
    ident = json.loads((tmp_path / "run.json").read_text())
    assert ident["validation"] == ["val_group2", "val_group2_2"]
    with LifelongRun(tmp_path / "one", dataset, NEGATIVE, seed=0, cache_dir=cache) as one:
        assert "validation_each" not in one.results[-1].to_json()  # one drive: records read as before
