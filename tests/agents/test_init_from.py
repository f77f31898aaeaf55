"""`--init-from MODEL` (agents.common.init_from): reinforce and dvrl start from a saved scorer's weights and only
from them; mismatched networks are refused by name; the sidecar unites both models' seeds and kinds, so the
held-out rules refuse whatever either model saw; a set of leave-one-kind-out folds gives the fold of the run's kinds.
"""

from __future__ import annotations

import hashlib
import json
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from agents import dvrl, imitation, reinforce
from agents.cli import build_parser, main
from agents.common import init_from
from agents.common.init_from import resolve, union
from agents.common.networks import CandidateScorer
from agents.common.sidecar import check_held_out, model_for_seed
from agents.common.toy import ToyAdmissionEnv
from agents.common.training import Progress, train_scorer
from agents.trainers import args_from_namespace
from lcd.sim.config import WORKSPACE_KINDS

K = 16  # toy slots, as tests/agents/test_learned_training.py
TOY = {"env": "toy", "max_candidates": K, "eval_freq": 0, "checkpoint_freq": 0, "progress_bar": False,
       "tensorboard": False}  # fmt: skip
TINY_V1 = {"preset": "tiny", "protocol": "v1", "workspace": "living_room", "train_seeds": (0, 1),
           "eval_seeds": (9,), "eval_freq": 0, "checkpoint_freq": 0, "progress_bar": False,
           "tensorboard": False}  # fmt: skip


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def weights(folder: Path) -> dict[str, torch.Tensor]:
    return torch.load(folder / "model.pt", weights_only=True)


def same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor], buffers: bool = True) -> bool:
    """Equal tensors under every key (``buffers=False``: the weights only, not the RunningNorm statistics)."""
    keys = [k for k in a if buffers or "norm." not in k]
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in keys)


def no_updates(agent, env, evaluator, args) -> Progress:
    """A ``learn`` that steps nothing: the saved model is the start."""
    return Progress(next_eval=0, next_ckpt=0)


def toy_model(trainer, out: Path, **kwargs) -> Path:
    trainer.train(trainer.Args(out=str(out), **{**TOY, "timesteps": 64, "seed": 1, **kwargs}))
    return out


def edit_sidecar(folder: Path, **fields) -> None:
    side = folder / "model.json"
    side.write_text(json.dumps({**json.loads(side.read_text()), **fields}))


def imitation_model(out: Path, **kwargs) -> Path:
    """Behaviour cloning of the toy's oracle on 20 toy drives (its sidecar names LCD-v0's defaults)."""
    env, obs, labels = ToyAdmissionEnv(max_candidates=K), [], []
    for s in range(20):
        obs.append(env.reset(seed=s)[0])
        labels.append(env.candidate_truth() & (obs[-1]["valid"] > 0.5))
    args = imitation.Args(out=str(out), epochs=20, progress_bar=False, tensorboard=False, **kwargs)
    out.mkdir(parents=True)
    imitation._fit_and_save(args, obs, labels, np.zeros(len(obs), int))
    return out


def test_reinforce_starts_from_the_saved_weights_and_names_them(tmp_path):
    src = toy_model(reinforce, tmp_path / "src")
    net = lambda f, s: CandidateScorer(f, s, 64)  # noqa: E731  (reinforce's network)
    train_scorer(reinforce.Args(out=str(tmp_path / "a"), init_from=str(src), **TOY), net, no_updates)
    train_scorer(reinforce.Args(out=str(tmp_path / "b"), **TOY), net, no_updates)
    assert same(weights(tmp_path / "a"), weights(src))  # weights and input statistics, bit for bit
    assert not same(weights(tmp_path / "b"), weights(src), buffers=False)  # the seeded start is another
    # the smallest budget (one episode, one update) at learning rate 0: the weights stay the source's
    res = reinforce.train(reinforce.Args(out=str(tmp_path / "c"), init_from=str(src / "model.pt"), **TOY,
                                         timesteps=1, learning_rate=0.0))  # fmt: skip
    assert same(weights(tmp_path / "c"), weights(src), buffers=False)
    assert (
        weights(tmp_path / "c")["cand_norm.count"] > weights(src)["cand_norm.count"]
    )  # the statistics go on
    meta, source = json.loads(res.sidecar.read_text()), json.loads((src / "model.json").read_text())
    assert meta["init_from"] == {
        "path": str(src / "model.pt"), "set": None, "agent": "reinforce", "commit": source["commit"],
        "sha256": hashlib.sha256((src / "model.pt").read_bytes()).hexdigest(),
        "train_seeds": None, "train_workspaces": None, "gen1_sha256": None,
    }  # fmt: skip
    assert meta["commit"] and meta["train_seeds"] is None  # toy from toy: no seeds on either side
    assert meta["gen1_sha256"] is None  # nor any detector
    assert "init_from" not in json.loads((tmp_path / "b" / "model.json").read_text())


@pytest.mark.parametrize("trainer", [reinforce, dvrl])
def test_a_start_equal_to_the_seeded_initialisation_trains_bit_for_bit_as_without_it(tmp_path, trainer):
    """Only the start weights change: the network is still seeded, the sampling and episode draws as before."""
    net = dvrl.estimator(dvrl.Args()) if trainer is dvrl else (lambda f, s: CandidateScorer(f, s, 64))
    train_scorer(trainer.Args(out=str(tmp_path / "init"), **TOY), net, no_updates)  # the seeded network
    plain = trainer.train(trainer.Args(out=str(tmp_path / "plain"), timesteps=64, **TOY))
    warm = trainer.train(trainer.Args(out=str(tmp_path / "warm"), timesteps=64, init_from=str(tmp_path / "init"),
                                      **TOY))  # fmt: skip
    assert warm.episode_returns == plain.episode_returns
    assert same(weights(tmp_path / "warm"), weights(tmp_path / "plain"))
    assert not same(weights(tmp_path / "warm"), weights(tmp_path / "init"), buffers=False)  # it did train


def test_dvrl_starts_from_an_estimator_and_refuses_other_networks_by_name(tmp_path):
    src = toy_model(dvrl, tmp_path / "dvrl")
    dvrl.train(dvrl.Args(out=str(tmp_path / "a"), init_from=str(src), **TOY, timesteps=1, learning_rate=0.0))
    assert same(weights(tmp_path / "a"), weights(src), buffers=False)
    scorer = toy_model(reinforce, tmp_path / "rf")
    with pytest.raises(
        ValueError, match=r"rf/model.pt: its network does not match .* marginal absent vs \d+"
    ):
        dvrl.train(dvrl.Args(out=str(tmp_path / "b"), init_from=str(scorer), **TOY))
    narrow = toy_model(reinforce, tmp_path / "narrow", hidden=32)
    with pytest.raises(
        ValueError, match=r"'hidden': 32.*\(source\) vs .*'hidden': 64.*differing: hidden 32 vs 64"
    ):
        reinforce.train(reinforce.Args(out=str(tmp_path / "c"), init_from=str(narrow), **TOY))
    ppo_like = tmp_path / "ppo"  # a sidecar of the set policy: no CandidateScorer
    shutil.copytree(scorer, ppo_like)
    edit_sidecar(ppo_like, agent="ppo-set")
    with pytest.raises(
        ValueError, match="agent ppo-set is a PPO model with the set policy, not a CandidateScorer"
    ):
        reinforce.train(reinforce.Args(out=str(tmp_path / "d"), init_from=str(ppo_like), **TOY))
    assert not any((tmp_path / x).exists() for x in "bcd")  # refused before any training


def test_behaviour_cloning_starts_reinforce_and_with_the_marginal_dvrl(tmp_path):
    bc = imitation_model(tmp_path / "bc")
    bc_dvrl = imitation_model(tmp_path / "bc-dvrl", marginal_feature="prob_mean")
    assert (
        json.loads((bc_dvrl / "model.json").read_text())["scorer"]
        == dvrl.estimator(dvrl.Args())(36, 13).config
    )
    for trainer, src in ((reinforce, bc), (dvrl, bc_dvrl)):
        out = tmp_path / f"{trainer.__name__}"
        res = trainer.train(
            trainer.Args(out=str(out), init_from=str(src), **TOY, timesteps=1, learning_rate=0.0)
        )
        assert same(weights(out), weights(src), buffers=False)
        meta = json.loads(res.sidecar.read_text())
        assert meta["init_from"]["agent"] == "imitation" and meta["train_seeds"] == [0, 1, 2, 3]  # the BC's
    with pytest.raises(
        ValueError, match="marginal absent vs .*imitation fits that shape with --marginal-feature"
    ):
        dvrl.train(dvrl.Args(out=str(tmp_path / "x"), init_from=str(bc), **TOY))
    with pytest.raises(ValueError, match="unknown marginal_feature 'nope'"):
        imitation.Args(marginal_feature="nope")


def test_the_sidecar_unites_both_models_seeds_and_kinds_and_the_held_out_rules_refuse_them(tmp_path):
    src = toy_model(reinforce, tmp_path / "src")
    edit_sidecar(src, env_id="LCD-Tiny-v1", train_seeds=[5, 0], train_workspaces=["corridor"])
    net = lambda f, s: CandidateScorer(f, s, 64)  # noqa: E731
    run = tmp_path / "sets" / "a"
    args = reinforce.Args(out=str(run), init_from=str(src), cache_dir=str(tmp_path / "cache"), **TINY_V1)
    meta = json.loads(train_scorer(args, net, no_updates).sidecar.read_text())
    assert meta["env_id"] == "LCD-Tiny-v1" and meta["args"]["train_seeds"] == [0, 1]  # the run's own flag
    assert meta["train_seeds"] == [0, 1, 5] and meta["train_workspaces"] == ["living_room", "corridor"]
    assert meta["init_from"]["train_seeds"] == [5, 0] and meta["init_from"]["train_workspaces"] == [
        "corridor"
    ]
    for seed in (0, 1, 5):  # 5: only the source trained on it
        with pytest.raises(ValueError, match=r"trained on episode seeds \[0, 1, 5\]"):
            check_held_out(meta, seed, "LCD-Tiny-v1")
    check_held_out(meta, 9, "LCD-Tiny-v1")
    # two folds held out by kind: "a" trained on living_room (and, through its start, corridor), "b" on corridor
    shutil.copytree(run, tmp_path / "sets" / "b")
    edit_sidecar(tmp_path / "sets" / "b", train_workspaces=["corridor"])
    assert model_for_seed(tmp_path / "sets", 9, "LCD-Tiny-v1", "living_room") == tmp_path / "sets" / "b"
    with pytest.raises(ValueError, match="no fold held out episode seed 9 in corridor"):
        model_for_seed(tmp_path / "sets", 9, "LCD-Tiny-v1", "corridor")  # "a" saw corridor through its start
    with pytest.raises(ValueError, match="no fold held out episode seed 5 in conference_room"):
        model_for_seed(tmp_path / "sets", 5, "LCD-Tiny-v1", "conference_room")
    # the run's evaluation seeds must be held out from the start too
    bad = reinforce.Args(out=str(tmp_path / "bad"), init_from=str(src), **{**TINY_V1, "eval_seeds": (5,)})
    with pytest.raises(
        ValueError, match=r"trained on episode seeds \[5\], which this run's --eval-seeds \(5\)"
    ):
        train_scorer(bad, net, no_updates)
    assert not (tmp_path / "bad").exists()
    assert union(None, None) is None and union([3, 1], [1, 2]) == [3, 1, 2]


def test_a_set_of_leave_one_kind_out_folds_gives_the_fold_of_the_runs_kinds(tmp_path):
    base = toy_model(reinforce, tmp_path / "base")
    folds = tmp_path / "folds"
    for held in WORKSPACE_KINDS:  # fold <kind>: trained on the three other kinds
        shutil.copytree(base, folds / held)
        edit_sidecar(folds / held, train_workspaces=[k for k in WORKSPACE_KINDS if k != held])
    pool = ",".join(reversed([k for k in WORKSPACE_KINDS if k != "living_room"]))  # order does not matter
    res = reinforce.train(reinforce.Args(out=str(tmp_path / "a"), init_from=str(folds), workspace=pool, **TOY,
                                         timesteps=1))  # fmt: skip
    init = json.loads(res.sidecar.read_text())["init_from"]
    assert init["path"] == str(folds / "living_room" / "model.pt") and init["set"] == str(folds)
    with pytest.raises(
        ValueError,
        match=r"no fold trained on exactly the kinds of --workspace \(living_room\); "
        r"its folds' train_workspaces: \{'conference_room': \['convenience_store'",
    ):
        resolve(folds, ("living_room",))
    seed_folds = tmp_path / "seed-folds"  # folds by seed, every one on the same kinds: ambiguous
    for i in range(2):
        shutil.copytree(folds / "corridor", seed_folds / f"fold{i}")
    kinds = [k for k in WORKSPACE_KINDS if k != "corridor"]
    with pytest.raises(ValueError, match=r"2 folds \(fold0, fold1\) trained on exactly"):
        resolve(seed_folds, kinds)


def test_init_from_is_a_flag_of_the_scorer_trainers_only(tmp_path, capsys):
    src = toy_model(reinforce, tmp_path / "src")
    rc = main(["train", "--agent", "reinforce", "--env", "toy", "--init-from", str(src), "--timesteps", "2",
               "--max-candidates", str(K), "--eval-freq", "0", "--checkpoint-freq", "0", "--no-progress-bar",
               "--no-tensorboard", "--out", str(tmp_path / "a")])  # fmt: skip
    assert rc == 0
    command = json.loads((tmp_path / "a" / "model.json").read_text())["command"]
    again = args_from_namespace(build_parser().parse_args(shlex.split(command)[1:]))
    assert again.init_from == str(src)
    capsys.readouterr()
    for agent in ("ppo-set", "imitation"):
        assert main(["train", "--agent", agent, "--init-from", str(src)]) == 2
        assert f"--init-from: not an option of agent {agent}" in capsys.readouterr().err


def test_the_sidecar_unites_both_models_gen1_digests_and_a_room_with_two_is_refused(tmp_path):
    """``gen1_sha256`` names every room either model trained in, as ``train_seeds`` every seed; a source without
    the field (a sidecar older than it) adds nothing, and ``init_from.gen1_sha256`` says so (null)."""
    a, b, c = "a" * 64, "b" * 64, "c" * 64
    src = toy_model(reinforce, tmp_path / "src")
    theirs = {"5/corridor": c, "0/corridor": a}
    edit_sidecar(
        src, env_id="LCD-Tiny-v1", train_seeds=[5, 0], train_workspaces=["corridor"], gen1_sha256=theirs
    )
    net = lambda f, s: CandidateScorer(f, s, 64)  # noqa: E731
    args = reinforce.Args(
        out=str(tmp_path / "a"), init_from=str(src), cache_dir=str(tmp_path / "cache"), **TINY_V1
    )
    meta = json.loads(
        train_scorer(args, net, no_updates).sidecar.read_text()
    )  # no episode, no room of its own
    assert meta["gen1_sha256"] == {"0/corridor": a, "5/corridor": c}  # sorted by room
    assert meta["init_from"]["gen1_sha256"] == theirs
    own = {"train_seeds": [0, 1], "train_workspaces": ["living_room"], "gen1_sha256": {"1/living_room": b}}
    merged = init_from.merge(own, init_from.source(src, ["living_room"]))
    assert merged["gen1_sha256"] == {"0/corridor": a, "1/living_room": b, "5/corridor": c}
    assert list(merged) == list(own) + ["init_from"]  # the field stays where the run's record has it
    edit_sidecar(src, gen1_sha256={"1/living_room": c})  # the same room, another detector
    with pytest.raises(ValueError, match=rf"src/model.pt: .*room 1/living_room: two generation-1 detectors, {b} "
                                         rf"and then {c}"):  # fmt: skip
        init_from.merge(own, init_from.source(src, ["living_room"]))
    older = json.loads((src / "model.json").read_text())
    del older["gen1_sha256"]  # as the sidecars under agents/models/
    (src / "model.json").write_text(json.dumps(older))
    merged = init_from.merge(own, init_from.source(src, ["living_room"]))
    assert merged["gen1_sha256"] == own["gen1_sha256"] and merged["init_from"]["gen1_sha256"] is None
    toy = {**own, "gen1_sha256": None}  # a toy run from a toy model: no detector on either side
    assert init_from.merge(toy, init_from.source(src, ["living_room"]))["gen1_sha256"] is None
    edit_sidecar(src, gen1_sha256=["1/living_room"])
    with pytest.raises(ValueError, match=r"its sidecar's gen1_sha256 is \['1/living_room'\], not an object"):
        init_from.source(src, ["living_room"])


@pytest.mark.parametrize(
    "damage, why",
    [("garbage", "(not a file of tensors: "), ("truncated", "(Invalid argument: a truncated file?)"),
     ("empty", "(the file ends early)"), ("head", "(PytorchStreamReader failed reading zip archive: not a ZIP")],
)  # fmt: skip
def test_a_damaged_model_file_exits_1_naming_it(tmp_path, capsys, damage, why):
    src = toy_model(reinforce, tmp_path / "src")
    model = src / "model.pt"
    data = model.read_bytes()
    cut = {"garbage": b"not a torch file\n" * 8, "truncated": data[: len(data) // 2], "empty": b"",
           "head": data[:10]}  # fmt: skip
    model.write_bytes(cut[damage])
    rc = main(["train", "--agent", "reinforce", "--env", "toy", "--init-from", str(src), "--timesteps", "2",
               "--max-candidates", str(K), "--eval-freq", "0", "--checkpoint-freq", "0", "--no-progress-bar",
               "--no-tensorboard", "--out", str(tmp_path / "a")])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"lcd train: error: --init-from {model}: not a saved state_dict {why}"), err
    assert not (tmp_path / "a").exists()  # refused before anything is written
