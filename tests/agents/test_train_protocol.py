"""`lcd train` on the lifelong benchmark: its env ids, and its evaluation seeds never trained or tuned on."""

import pytest

from agents import imitation
from agents.common.args import CommonArgs
from lcd_env.benchmark import EVALUATION_SEEDS


@pytest.mark.parametrize(("preset", "protocol", "env_id"),
                         [("tiny", "v0", "LCD-Tiny-v0"), ("quick", "v0", "LCD-v0"),
                          ("tiny", "v1", "LCD-Tiny-v1"), ("quick", "v1", "LCD-v1")])  # fmt: skip
def test_the_protocol_picks_the_env_id(preset, protocol, env_id):
    args = CommonArgs(preset=preset, protocol=protocol, train_seeds=(0, 1), eval_seeds=(2,))
    assert args.env_spec()[0] == env_id
    assert "--protocol " + protocol in args.command()


@pytest.mark.parametrize("where", ["train_seeds", "eval_seeds"])
def test_the_benchmarks_evaluation_seeds_are_refused_for_training_and_tuning(where):
    seeds = {"train_seeds": (0, 1), "eval_seeds": (2,)}
    seeds[where] = (*seeds[where], EVALUATION_SEEDS[0])
    with pytest.raises(
        ValueError, match=f"seeds \\[{EVALUATION_SEEDS[0]}\\] are the benchmark's evaluation seeds"
    ):
        CommonArgs(protocol="v1", **seeds)
    CommonArgs(protocol="v0", **seeds)  # the paper's protocol has no declared evaluation seeds


def test_bad_protocol_and_imitation_target_are_refused_by_name():
    with pytest.raises(ValueError, match="protocol must be 'v0' or 'v1', got 'v2'"):
        CommonArgs(protocol="v2")
    with pytest.raises(ValueError, match="unknown imitation target 'touch'; valid: oracle, oracle-touch"):
        imitation.Args(target="touch")
    assert imitation.Args(target="oracle-touch").target == "oracle-touch"


def test_a_leave_one_kind_out_fold_trains_on_its_pool_and_records_it():
    args = imitation.Args(protocol="v1", workspace="CS,LR,CR", train_seeds=(0, 1), eval_seeds=(2,))
    kinds = ["convenience_store", "living_room", "conference_room"]
    assert args.record("model.pt", 256)["train_workspaces"] == kinds
    assert {opts["workspace"] for _, opts in imitation.episodes(args)} == set(kinds)
    assert len(imitation.episodes(args)) == 2 * 3 * 2  # seeds x kinds x groups
    with pytest.raises(ValueError, match="unknown workspace 'CS,garage'"):
        imitation.Args(workspace="CS,garage").train_workspaces()
