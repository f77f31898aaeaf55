"""`lcd train` on the lifelong benchmark: its env ids, and its evaluation seeds never trained or tuned on."""

import pytest

from agents import imitation
from agents.common.args import CommonArgs
from lcd_env.benchmark import BENCHMARK_SEEDS, EVALUATION_SEEDS


@pytest.mark.parametrize(("preset", "protocol", "env_id"),
                         [("tiny", "v0", "LCD-Tiny-v0"), ("quick", "v0", "LCD-v0"),
                          ("tiny", "v1", "LCD-Tiny-v1"), ("quick", "v1", "LCD-v1"),
                          ("tiny", "v2", "LCD-Tiny-v2"), ("quick", "v2", "LCD-v2")])  # fmt: skip
def test_the_protocol_picks_the_env_id(preset, protocol, env_id):
    args = CommonArgs(preset=preset, protocol=protocol, train_seeds=(0, 1), eval_seeds=(2,))
    assert args.env_spec()[0] == env_id
    assert "--protocol " + protocol in args.command()


@pytest.mark.parametrize("protocol", ["v1", "v2"])
@pytest.mark.parametrize("where", ["train_seeds", "eval_seeds"])
@pytest.mark.parametrize("benchmark", sorted(BENCHMARK_SEEDS))
def test_the_benchmarks_evaluation_seeds_are_refused_for_training_and_tuning(where, protocol, benchmark):
    seed = BENCHMARK_SEEDS[benchmark][-1]  # any id's seeds, at either lifelong protocol
    assert seed in EVALUATION_SEEDS
    seeds = {"train_seeds": (0, 1), "eval_seeds": (2,)}
    seeds[where] = (*seeds[where], seed)
    with pytest.raises(ValueError, match=f"seeds \\[{seed}\\] are the benchmark's evaluation seeds"):
        CommonArgs(protocol=protocol, **seeds)
    CommonArgs(protocol="v0", **seeds)  # the paper's protocol has no declared evaluation seeds


def test_bad_protocol_and_imitation_target_are_refused_by_name():
    with pytest.raises(ValueError, match="protocol must be 'v0', 'v1' or 'v2', got 'v3'"):
        CommonArgs(protocol="v3")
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


def test_leave_one_kind_out_fits_each_fold_as_its_own_run_would(tmp_path):
    """fit_folds on drives of three kinds: fold k is the model a run on the two other kinds fits, bit for bit."""
    import json

    import numpy as np

    rng = np.random.default_rng(0)
    kinds_all = ["convenience_store", "living_room", "conference_room"]
    observations, labels, seeds, kinds = [], [], [], []
    for seed in (0, 1):
        for kind in kinds_all:
            valid = np.zeros(8, np.float32)
            valid[:6] = 1
            cand = rng.uniform(-1, 1, (8, 36)).astype(np.float32)
            observations.append(
                {"candidates": cand, "valid": valid, "state": rng.uniform(0, 1, 10).astype(np.float32)}
            )
            labels.append((cand[:, 0] > 0) & (valid > 0))
            seeds.append(seed)
            kinds.append(kind)
    args = imitation.Args(protocol="v1", workspace="CS,LR,CR", train_seeds=(0, 1), eval_seeds=(2,), epochs=5,
                          leave_one_kind_out=True, out=str(tmp_path / "set"), progress_bar=False,
                          tensorboard=False)  # fmt: skip
    gen1 = {f"{s}/{k}": f"{i:064x}" for i, (s, k) in enumerate(zip(seeds, kinds))}  # a digest per room
    results = imitation.fit_folds(args, observations, labels, np.array(seeds), np.array(kinds), gen1)
    assert [r.model.parent.name for r in results] == kinds_all
    for held, res in zip(kinds_all, results):
        meta = json.loads(res.sidecar.read_text())
        assert meta["train_workspaces"] == [k for k in kinds_all if k != held] and meta["drives"] == 4
        assert meta["gen1_sha256"] == {r: d for r, d in gen1.items() if r.split("/")[1] != held}
        assert len(meta["gen1_sha256"]) == 4  # 2 seeds x the fold's 2 kinds
        assert "--no-leave-one-kind-out" in meta["command"]
        alone = imitation.Args(**{**vars(args), "workspace": ",".join(meta["train_workspaces"]),
                                  "leave_one_kind_out": False, "out": str(tmp_path / f"alone-{held}")})  # fmt: skip
        keep = [i for i, k in enumerate(kinds) if k != held]
        imitation._fit_and_save(alone, [observations[i] for i in keep], [labels[i] for i in keep],
                                np.array(seeds)[keep])  # fmt: skip
        assert (tmp_path / f"alone-{held}" / "model.pt").read_bytes() == res.model.read_bytes()
    with pytest.raises(ValueError, match="leave_one_kind_out needs a --workspace of two or more kinds"):
        imitation.Args(workspace="living_room", leave_one_kind_out=True)
