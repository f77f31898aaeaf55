"""Learned agents learn on the toy (training reward before / after), save, load, and train from `lcd train`."""

from __future__ import annotations

import json
import shlex

import numpy as np
import pytest
import torch

from agents import dvrl, ppo, reinforce
from agents.cli import build_parser, main
from agents.common.agent import Agent
from agents.common.loading import LearnedAgent
from agents.common.sidecar import check_held_out, read_sidecar
from agents.common.toy import ToyAdmissionEnv
from agents.evaluation.load import load_agent
from agents.trainers import args_from_namespace

K = 16  # toy slots: small, so that a learning run takes seconds
TOY = {"env": "toy", "max_candidates": K, "eval_freq": 0, "checkpoint_freq": 0, "progress_bar": False,
       "tensorboard": False}  # fmt: skip
PPO_TOY = {"n_steps": 128, "batch_size": 64, "learning_rate": 1e-3, **TOY}


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def toy_return(policy: str, episodes: int = 300) -> float:
    """Mean episode return on the toy of ``policy``: 'all' (admit every candidate) or 'oracle'."""
    env = ToyAdmissionEnv(max_candidates=K)
    total = 0.0
    for ep in range(episodes):
        obs, _ = env.reset(seed=10_000 + ep)
        done = False
        while not done:
            admit = obs["valid"] > 0.5 if policy == "all" else env.candidate_truth()
            obs, reward, done, _, _ = env.step(np.concatenate([admit, [True]]).astype(np.int8))
            total += reward
    return total / episodes


def first_last(returns: list[float], share: float = 0.1) -> tuple[float, float]:
    n = max(1, int(len(returns) * share))
    return float(np.mean(returns[:n])), float(np.mean(returns[-n:]))


def test_toy_reference_returns():
    """The yardsticks of the learning tests: admitting everything is far from the (easy) oracle."""
    assert toy_return("oracle") == 200.0
    assert 110.0 < toy_return("all") < 140.0


def test_ppo_set_learns_the_toy_and_beats_the_flat_mlp(tmp_path):
    """2048 steps (1024 episodes): the set policy's training return rises past admit-all; the flat MLP's barely moves.

    An update every 64 steps at a 3e-3 rate: the margins of 4096 steps at 128 and 1e-3 (seed 0: a rise of
    74 against 76, 51 above admit-all against 49) in half the steps and half the gradient steps; with the
    candidate features zeroed the set policy ends below admit-all.
    """
    fast = {**PPO_TOY, "n_steps": 64, "batch_size": 64, "learning_rate": 3e-3}
    runs = {a: ppo.train(ppo.Args(agent=a, timesteps=2048, out=str(tmp_path / a), **fast))
            for a in ("ppo-set", "ppo-mlp")}  # fmt: skip
    (set_first, set_last), (_, mlp_last) = (first_last(runs[a].episode_returns) for a in runs)
    admit_all = toy_return("all")
    print(
        f"ppo-set {set_first:.1f} -> {set_last:.1f}; ppo-mlp last {mlp_last:.1f}; admit-all {admit_all:.1f}"
    )
    assert set_last > set_first + 40.0
    assert set_last > admit_all + 20.0  # it reads the features, not just the admission rate
    assert set_last > mlp_last + 20.0


@pytest.mark.slow  # about 45 s: sb3-contrib's masked distribution splits every bit into its own Categorical
def test_maskable_ppo_set_learns_the_toy(tmp_path):
    res = ppo.train(ppo.Args(agent="maskable-ppo-set", timesteps=4096, out=str(tmp_path), **PPO_TOY))
    first, last = first_last(res.episode_returns)
    print(f"maskable-ppo-set {first:.1f} -> {last:.1f}")
    assert last > first + 40.0 and last > toy_return("all") + 20.0


def test_reinforce_learns_the_toy_in_a_quarter_of_ppos_steps(tmp_path):
    """1024 steps (512 episodes): the scorer nearly reaches the oracle's 200."""
    res = reinforce.train(reinforce.Args(timesteps=1024, out=str(tmp_path), **TOY))
    first, last = first_last(res.episode_returns)
    print(f"reinforce {first:.1f} -> {last:.1f}")
    assert last > first + 60.0
    assert last > toy_return("all") + 40.0


@pytest.mark.parametrize(
    "agent", ["ppo-set", "ppo-mlp", "maskable-ppo-set", "maskable-ppo-mlp", "reinforce", "dvrl"]
)
def test_saved_agent_loads_and_acts(tmp_path, agent):
    trainer = {"reinforce": reinforce, "dvrl": dvrl}.get(agent, ppo)
    kwargs = {} if trainer is not ppo else {"n_steps": 32, "batch_size": 32, "n_epochs": 1}
    res = trainer.train(trainer.Args(agent=agent, timesteps=32, out=str(tmp_path), **TOY, **kwargs))
    meta, model_file = read_sidecar(tmp_path)
    assert model_file == res.model and meta["agent"] == agent and meta["max_candidates"] == K
    assert meta["env_id"] == "toy" and meta["timesteps"] == 32 and meta["command"].startswith("lcd train ")
    assert {"torch", "stable-baselines3", "gymnasium", "python"} <= set(meta["versions"])
    assert 0.0 < meta["wall_seconds"] < 600.0 and 0.0 < meta["cpu_seconds"]  # the run's cost, measured
    env = ToyAdmissionEnv(max_candidates=K)
    for path in (tmp_path, res.model, res.sidecar):  # the folder, the model file or the sidecar
        loaded = load_agent(str(path), env)
        assert isinstance(loaded, LearnedAgent) and isinstance(loaded, Agent) and loaded.name == agent
    obs, _ = env.reset(seed=3)
    for _ in range(20):  # deterministic, 0/1, padded slots never admitted
        loaded.reset(0)
        action = loaded.act(obs)
        assert action.shape == (K + 1,) and set(np.unique(action)) <= {0, 1}
        assert not action[:-1][obs["valid"] < 0.5].any()
        np.testing.assert_array_equal(action, loaded.act(obs))
        obs, _, done, _, _ = env.step(action)
        if done:
            obs, _ = env.reset()
    with pytest.raises(ValueError, match="candidate slots"):
        load_agent(str(tmp_path), ToyAdmissionEnv(max_candidates=K + 1))


def test_load_agent_falls_back_to_baselines_and_refuses_non_models(tmp_path):
    assert load_agent("paper").name == "paper"
    (tmp_path / "model.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="not an lcd agent sidecar"):
        load_agent(str(tmp_path))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="neither a saved model .* saved by `lcd train`"):
        load_agent(str(tmp_path / "empty"))
    (tmp_path / "file.zip").write_text("x")
    with pytest.raises(ValueError, match="no sidecar"):
        load_agent(str(tmp_path / "file.zip"))
    with pytest.raises(ValueError, match="unknown agent"):
        load_agent("no-such-agent-or-path")


def test_check_held_out():
    meta = {"agent": "ppo-set", "env_id": "LCD-Tiny-v0", "train_seeds": [0, 1]}
    check_held_out(meta, 2)
    check_held_out(meta, 2, "LCD-v0")  # the seed decides the room, whatever the LCD id
    with pytest.raises(ValueError, match="trained on episode seeds"):
        check_held_out(meta, 1)
    toy = {"agent": "ppo-set", "env_id": "toy", "train_seeds": None}
    check_held_out(toy, 1, "toy")  # on the toy: no rooms to hold out
    with pytest.raises(ValueError, match="trained on the toy env .* cannot be evaluated on LCD-Tiny-v0"):
        check_held_out(toy, 1, "LCD-Tiny-v0")
    for loophole, match in [({"train_seeds": None}, "names no training episode seeds"),
                            ({"train_seeds": []}, "names no training episode seeds"),
                            ({"train_seeds": ["0"]}, "names no training episode seeds"),
                            ({"env_id": None}, "names env id None, not one of LCD-v0"),
                            ({"env_id": "CartPole-v1"}, "names env id 'CartPole-v1'")]:  # fmt: skip
        with pytest.raises(ValueError, match=match):
            check_held_out({**meta, **loophole}, 7)  # no seed of it held out: refused all the same


def test_args_refuse_overlapping_seeds_and_unknown_agents():
    with pytest.raises(ValueError, match="held out"):
        ppo.Args(train_seeds=(0, 1), eval_seeds=(1,))
    with pytest.raises(ValueError, match="unknown learned agent"):
        ppo.Args(agent="dqn")


def test_lcd_train_cli_on_the_toy_and_its_recorded_command_parses(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["train", "--agent", "ppo-set", "--env", "toy", "--timesteps", "64", "--n-steps", "32",
               "--batch-size", "32", "--n-epochs", "1", "--max-candidates", str(K), "--eval-freq", "32",
               "--eval-seeds", "5,6", "--checkpoint-freq", "32", "--no-progress-bar", "--no-tensorboard",
               "--out", str(out)])  # fmt: skip
    assert rc == 0 and "model:" in capsys.readouterr().out
    assert (out / "model.zip").is_file() and (out / "eval" / "evaluations.npz").is_file()
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [
        "model_32_steps.zip",
        "model_64_steps.zip",
        "resume.pt",  # the loop, for --resume (agents.common.sb3_resume)
        "resume.zip",
    ]
    meta = json.loads((out / "model.json").read_text())
    assert meta["eval_seeds"] == [5, 6] and meta["args"]["n_steps"] == 32
    again = build_parser().parse_args(shlex.split(meta["command"])[1:])  # `lcd train ...` repeats the run
    assert again.agent == "ppo-set" and again.n_steps == 32 and again.tensorboard is False
    assert args_from_namespace(again).command() == meta["command"]
    assert main(["train", "--agent", "reinforce", "--env", "toy", "--n-steps", "8", "--out", str(out)]) == 2


def test_tensorboard_keys_are_namespaced(tmp_path):
    event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    args = {**TOY, "tensorboard": True, "eval_freq": 32}
    ppo.train(ppo.Args(agent="ppo-set", timesteps=64, n_steps=32, batch_size=32, n_epochs=1,
                                   out=str(tmp_path / "ppo"), **args))  # fmt: skip
    reinforce.train(reinforce.Args(timesteps=64, out=str(tmp_path / "rf"), **args))
    for run in ("ppo/tb/ppo-set_1", "rf/tb/reinforce_1"):
        acc = event_accumulator.EventAccumulator(str(tmp_path / run))
        acc.Reload()
        keys = acc.Tags()["scalars"]
        assert keys and all(
            k.split("/")[0] in ("rollout", "train", "time", "eval", "charts") for k in keys
        ), keys
        assert any(k.startswith("eval/") for k in keys) and any(k.startswith("train/") for k in keys)


def test_reinforce_with_leave_one_out_replays_learns_the_toy(tmp_path):
    """2 rollouts per drawn episode, each the other's baseline: it learns in as many steps as DVRL's average."""
    res = reinforce.train(reinforce.Args(timesteps=1024, samples_per_seed=2, out=str(tmp_path), **TOY))
    first, last = first_last(res.episode_returns)
    print(f"reinforce (leave-one-out) {first:.1f} -> {last:.1f}")
    assert last > first + 60.0
    assert last > toy_return("all") + 40.0


def test_toy_repeat_replays_the_last_episode_and_keeps_the_draws():
    env, plain = ToyAdmissionEnv(max_candidates=K), ToyAdmissionEnv(max_candidates=K)
    with pytest.raises(RuntimeError, match="nothing to repeat"):
        env.reset(options={"repeat": True})
    first, _ = env.reset(seed=1)
    again, _ = env.reset(options={"repeat": True})
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
    plain.reset(seed=1)
    nxt, want = env.reset()[0], plain.reset()[0]  # the replay did not move the draw of the next episode
    np.testing.assert_array_equal(nxt["candidates"], want["candidates"])


def _fold_set(root, train_seeds: list[list[int]], env_id: str = "toy"):
    """A cross-fitted set under ``root``: one small toy model per fold, its sidecar given ``train_seeds``.

    ``env_id`` is the id its sidecars name (an LCD id: as if trained there, for the refusals of compare).
    """
    import shutil

    base = root / "base"
    reinforce.train(reinforce.Args(timesteps=8, out=str(base), **TOY))
    folds = root / "folds"
    for i, seeds in enumerate(train_seeds):
        shutil.copytree(base, folds / f"fold{i}")
        side = folds / f"fold{i}" / "model.json"
        meta = json.loads(side.read_text())
        side.write_text(json.dumps({**meta, "train_seeds": seeds, "env_id": env_id}))
    return folds


def test_a_set_of_folds_evaluates_each_seed_with_the_fold_that_held_it_out(tmp_path):
    from agents.common.sidecar import fold_models, model_for_seed

    folds = _fold_set(tmp_path, [[1, 2], [0, 2], [0, 1]])
    assert [p.name for p in fold_models(folds)] == ["fold0", "fold1", "fold2"]
    assert fold_models(folds / "fold0") is None  # a single model
    for seed in (0, 1, 2):
        assert model_for_seed(folds, seed, "toy") == folds / f"fold{seed}"
    with pytest.raises(ValueError, match="3 folds .* held out episode seed 7"):
        model_for_seed(folds, 7, "toy")  # every fold qualifies: ambiguous
    with pytest.raises(ValueError, match="trained on episode seeds"):
        model_for_seed(folds / "fold0", 1, "toy")
    with pytest.raises(ValueError, match="fold0/model.json: agent reinforce was trained on the toy env"):
        model_for_seed(folds, 0)  # on an LCD env: toy folds name no LCD rooms
    env = ToyAdmissionEnv(max_candidates=K)
    agent = load_agent(str(folds), env, seed=1)
    assert isinstance(agent, LearnedAgent) and agent.name == str(folds) and agent.train_seeds == [0, 2]
    with pytest.raises(ValueError, match="set of folds"):
        load_agent(str(folds), env)
    (tmp_path / "nothing").mkdir()
    with pytest.raises(ValueError, match="neither a saved model"):
        fold_models(tmp_path / "nothing")


def test_leave_one_kind_out_folds_pick_the_fold_that_held_the_episodes_kind_out(tmp_path):
    from agents.common.sidecar import model_for_seed
    from lcd.sim.config import WORKSPACE_KINDS

    folds = _fold_set(tmp_path, [[0, 1, 2]] * 4)
    for i, held in enumerate(WORKSPACE_KINDS):  # fold i trained on the three other kinds
        side = folds / f"fold{i}" / "model.json"
        meta = json.loads(side.read_text())
        side.write_text(json.dumps({**meta, "train_workspaces": [k for k in WORKSPACE_KINDS if k != held]}))
    for i, kind in enumerate(WORKSPACE_KINDS):
        assert model_for_seed(folds, 911, "toy", kind) == folds / f"fold{i}"
    with pytest.raises(ValueError, match="4 folds .* held out episode seed 911;"):
        model_for_seed(folds, 911, "toy")  # without the kind: ambiguous
    with pytest.raises(ValueError, match="no fold held out episode seed 0 in living_room"):
        model_for_seed(folds, 0, "toy", "living_room")  # a training seed: no fold may


def test_a_set_where_no_fold_held_a_seed_out_is_refused_before_any_episode(tmp_path):
    from agents.evaluation.compare import EpisodeSpec, run_specs

    folds = _fold_set(tmp_path, [[0, 1], [0, 2]], env_id="LCD-Tiny-v0")
    with pytest.raises(ValueError, match="no fold held out episode seed 0"):
        run_specs(
            [EpisodeSpec(str(folds), "LR-1", 0)], tmp_path / "out", {"id": "LCD-Tiny-v0"}, progress=False
        )
    assert not (tmp_path / "out").exists()


def test_imitation_fits_the_oracle_on_toy_drives_and_generalises_to_unseen_ones(tmp_path):
    """Behaviour cloning's core on the toy (only the residual feature tells real from false)."""
    from stable_baselines3.common.logger import configure

    from agents import imitation
    from agents.common.networks import CandidateScorer
    from agents.common.scorer import ScorerAgent

    def drives(seeds):
        env, out, truth = ToyAdmissionEnv(max_candidates=K), [], []
        for s in seeds:
            out.append(env.reset(seed=s)[0])
            truth.append(env.candidate_truth() & (out[-1]["valid"] > 0.5))
        return out, truth

    obs, labels = drives(range(40))
    scorer = CandidateScorer(obs[0]["candidates"].shape[1], obs[0]["state"].shape[0])
    args = imitation.Args(epochs=200, progress_bar=False, tensorboard=False)
    torch.manual_seed(0)
    held_obs, held_labels = drives(range(500, 520))
    losses, held = imitation.fit(scorer, imitation.as_tensors(obs, labels), args, 200,
                                       configure(str(tmp_path), ["csv"]),
                                       held_out=imitation.as_tensors(held_obs, held_labels))  # fmt: skip
    assert losses[-1] < 0.5 * losses[0] and len(held) == 200 and held[-1] < 0.5 * held[0]
    agent = ScorerAgent(scorer.eval())
    test_obs, test_labels = drives(range(1000, 1100))
    hits = [
        (agent.act(o)[:-1][o["valid"] > 0.5] == lab[o["valid"] > 0.5]).mean()
        for o, lab in zip(test_obs, test_labels)
    ]
    assert np.mean(hits) > 0.95
    assert all(agent.act(o)[-1] == 1 for o in test_obs[:5])  # the oracle's filter bit


def test_imitation_picks_its_epochs_leaving_one_training_seed_out():
    from agents import imitation

    env, obs, labels, groups = ToyAdmissionEnv(max_candidates=K), [], [], []
    for s in range(30):
        obs.append(env.reset(seed=s)[0])
        labels.append(env.candidate_truth() & (obs[-1]["valid"] > 0.5))
        groups.append(s % 3)  # three "training seeds"
    drives = imitation.as_tensors(obs, labels)
    args = imitation.Args(epochs=60, progress_bar=False, tensorboard=False)
    epochs, curve = imitation.select_epochs(drives, np.array(groups), args)
    assert len(curve) == 60 and 1 <= epochs <= 60 and curve[epochs - 1] == min(curve)
    assert curve[-1] < curve[0]  # the toy's rule carries over to a held-out seed
    assert imitation.select_epochs(drives, np.zeros(30, int), args) == (
        60,
        [],
    )  # one seed: nothing to hold out


def test_reinforce_and_imitation_args_refuse_counts_below_one():
    from agents import imitation

    with pytest.raises(ValueError, match="samples_per_seed must be >= 1"):
        reinforce.Args(samples_per_seed=0)
    with pytest.raises(ValueError, match="episodes_per_update must be >= 1"):
        reinforce.Args(episodes_per_update=0)
    with pytest.raises(ValueError, match="epochs must be >= 1"):
        imitation.Args(epochs=0)
