"""The protocol measurement's command: variants, policies, tables and figures from records."""

import json

import numpy as np
import pytest

from lcd.experiments.protocol import _parse_variant, contrasts, main, summary
from lcd.lifelong import PolicyContext, noisy_oracle_policy


def test_variants_parse_json_values_and_refuse_bad_ones():
    assert _parse_variant("bal=rejected=negative,kb_share=0.8,pseudo_pairs=false") == (
        "bal", {"rejected": "negative", "kb_share": 0.8, "pseudo_pairs": False})  # fmt: skip
    with pytest.raises(Exception, match="expected NAME=key=value"):
        _parse_variant("bal")
    with pytest.raises(SystemExit) as exc:  # a bad override fails before any work
        main(["/tmp/unused", "--variant", "x=kb_share=2"])
    assert exc.value.code == 2


def test_a_protocol_stands_for_its_overrides_and_later_keys_override_it():
    from lcd.lifelong.config import PROTOCOL_OVERRIDES

    assert _parse_variant("v1=protocol=v1") == ("v1", PROTOCOL_OVERRIDES["v1"])
    name, ov = _parse_variant("v1-salt1=protocol=v1,retrain_seed=1,kb_share=0.2")
    assert ov == {**PROTOCOL_OVERRIDES["v1"], "retrain_seed": 1, "kb_share": 0.2}
    with pytest.raises(Exception, match="unknown protocol 'v9'"):
        _parse_variant("x=protocol=v9")


@pytest.mark.parametrize("policy", ["noisy-oracle:1.5", "noisy-oracle:x", "greedy"])
def test_bad_policies_are_refused(policy, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path), "--policies", policy])
    assert exc.value.code == 2 and "policy" in capsys.readouterr().err


class _Obs:
    def __init__(self, n):
        self.n = n


def test_noisy_oracle_flips_its_share_and_repeats():
    real = np.arange(10) % 2 == 1

    def truth_of(obs):
        return [type("T", (), {"is_real": bool(x)})() for x in real]

    ctx = PolicyContext(2, "group2", {}, 0.0, np.zeros(0))
    a = noisy_oracle_policy(truth_of, 0.3, seed=4)(_Obs(10), ctx).admit
    b = noisy_oracle_policy(truth_of, 0.3, seed=4)(_Obs(10), ctx).admit
    assert np.array_equal(a, b) and int((a != real).sum()) == 3
    assert np.array_equal(noisy_oracle_policy(truth_of, 1.0, seed=4)(_Obs(10), ctx).admit, ~real)
    with pytest.raises(ValueError, match="share in"):
        noisy_oracle_policy(truth_of, -0.1, seed=0)


def _record(policy, ap, real):
    gen = {"test": {"f_score": ap / 2, "average_precision": ap}, "test_seen": {"f_score": 0.1, "average_precision": 0.2},
           "admitted_real": real}  # fmt: skip
    first = {**gen, "admitted_real": None, "test": {"f_score": 0.1, "average_precision": 0.25}}
    return {"dataset": "LR-1", "seed": 0, "variant": "v", "policy": policy, "generations": [first, gen, gen]}


def test_summary_and_figures_from_records(tmp_path):
    (tmp_path / "records").mkdir()
    for i, (policy, ap, real) in enumerate(
        [("paper", 0.3, 0.5), ("oracle", 0.4, 1.0), ("anti-oracle", 0.1, 0.0)]
    ):
        (tmp_path / "records" / f"{i}.json").write_text(json.dumps(_record(policy, ap, real)))
    table = summary(tmp_path)
    assert "| v | oracle | 1 | 20.0 | 40.0 | 10.0 | 20.0 | 100 |" in table
    lines = contrasts(tmp_path).splitlines()  # paper 30, generation 1 25, anti-oracle 10, oracle 40
    assert lines[2] == "| v | 1 | 30.0 | +5.0 (+5.0) | +20.0 (+20.0) | +10.0 (+10.0) | - | - |"
    assert main([str(tmp_path), "--figures", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig" / "generations.png").stat().st_size > 10_000
    assert (tmp_path / "fig" / "dose_response.png").stat().st_size > 10_000


def test_records_of_the_old_policy_name_none_read_as_generic_only(tmp_path, capsys):
    from lcd.experiments.protocol import POLICIES, Episode, _done

    assert "generic-only" in POLICIES and "none" not in POLICIES
    (tmp_path / "records").mkdir()
    ep = Episode("living_room", 1, 0, "v", (), "generic-only", 2, "tiny")
    assert not _done(tmp_path, ep)
    old = tmp_path / "records" / "LR-1_seed0_v_none.json"  # as written before the rename
    old.write_text(json.dumps(_record("none", 0.2, None)))
    assert _done(tmp_path, ep)
    assert "| v | generic-only | 1 |" in summary(tmp_path)
    argv = [str(tmp_path), "--policies", "none", "--variant", "v=", "--datasets", "LR-1", "--seeds", "0",
            "--drives", "2", "--preset", "tiny"]  # fmt: skip
    assert main(argv) == 0  # the old record is the episode: nothing to run
    out, err = capsys.readouterr()
    assert "1 episodes, 0 to run" in out and "'none' is now 'generic-only'" in err


def test_several_validation_drives_score_each_and_name_the_episode(tmp_path, capsys):
    from lcd.experiments.protocol import Episode, run_episode

    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path), "--validation-drives", "0"])
    assert exc.value.code == 2 and "--validation-drives must be >= 1" in capsys.readouterr().err
    ep = Episode("living_room", 1, 0, "v1", (), "paper", 2, "tiny", validation_drives=2)
    assert ep.name == "LR-1_seed0_v1_paper_val2"
    assert Episode("living_room", 1, 0, "v1", (), "paper", 2, "tiny").name == "LR-1_seed0_v1_paper"
    rec = run_episode(ep, tmp_path, str(tmp_path / "cache"))
    assert rec["validation_drives"] == 2
    assert json.loads((tmp_path / "records" / f"{ep.name}.json").read_text()) == rec
    assert len(rec["generations"]) == 3  # generation 1, then one a drive
    for gen in rec["generations"]:
        assert len(gen["validation_each"]) == 2
        assert all(
            0.0 <= v[k] <= 1.0 for v in gen["validation_each"] for k in ("f_score", "average_precision")
        )


def test_an_episode_joining_a_cluster_begun_on_another_machine_is_refused(tmp_path, capsys):
    from lcd.experiments.protocol import Episode, check_one_machine
    from lcd.machine import machine

    (tmp_path / "records").mkdir()
    begun = {"workspace": "living_room", "seed": 0, "machine": {**machine(), "cpu": "another CPU"}}
    (tmp_path / "records" / "LR-1_seed0_v1_paper.json").write_text(json.dumps(begun))
    argv = [str(tmp_path), "--preset", "tiny", "--datasets", "LR-2", "--seeds", "0", "--policies", "paper"]
    with pytest.raises(SystemExit):
        main(argv)
    err = capsys.readouterr().err
    assert "LR-1_seed0_v1_paper.json (room living_room, seed 0) ran on cpu 'another CPU'" in err
    assert "a cluster's episodes run whole on one machine" in err
    ep = Episode("living_room", 2, 0, "v1", (), "paper", 1, "tiny")
    (tmp_path / "records" / "LR-1_seed0_v1_paper.json").write_text(json.dumps({**begun, "machine": None}))
    with pytest.raises(ValueError, match="names no machine"):
        check_one_machine(tmp_path, [ep])
    (tmp_path / "records" / "LR-1_seed0_v1_paper.json").write_text(
        json.dumps({**begun, "machine": machine()})
    )
    check_one_machine(tmp_path, [ep])  # this machine's cluster: goes on
    check_one_machine(tmp_path, [Episode("corridor", 1, 0, "v1", (), "paper", 1, "tiny")])  # another room
