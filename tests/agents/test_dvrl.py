"""agents.dvrl: the value estimator learns the toy, its regulariser and marginal input, saving, loading, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from agents import dvrl
from agents.cli import main
from agents.common.loading import LearnedAgent
from agents.common.networks import CandidateScorer, marginal
from agents.common.scorer import ScorerAgent
from agents.common.sidecar import LEARNED, read_sidecar
from agents.common.toy import ToyAdmissionEnv
from agents.common.training import train_scorer
from agents.evaluation.load import load_agent
from lcd.candidates import feature_index

K = 16  # toy slots, as tests/agents/test_learned_training.py
TOY = {"env": "toy", "max_candidates": K, "eval_freq": 0, "checkpoint_freq": 0, "progress_bar": False,
       "tensorboard": False}  # fmt: skip


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def admit_all_return(episodes: int = 300) -> float:
    """Mean toy return of admitting every candidate (about 126)."""
    env, total = ToyAdmissionEnv(max_candidates=K), 0.0
    for ep in range(episodes):
        obs, _ = env.reset(seed=10_000 + ep)
        done = False
        while not done:
            obs, reward, done, _, _ = env.step(np.concatenate([obs["valid"] > 0.5, [True]]).astype(np.int8))
            total += float(reward)
    return total / episodes


def test_dvrl_learns_the_toy_and_beats_admit_all(tmp_path):
    """1024 drives (512 episodes), seed 0: from a coin flip per candidate (about 95) to near the oracle's 200.

    At the defaults the last tenth of the training episodes returns 197.9 (seeds 1, 2: 198.3, 198.7) and the
    deterministic policy 198.2 on unseen episodes. With the advantage's sign flipped it ends at 2.0, without
    the advantage (the regulariser alone) at 94.6.
    """
    res = dvrl.train(dvrl.Args(timesteps=1024, out=str(tmp_path), **TOY))
    n = len(res.episode_returns) // 10
    first, last = np.mean(res.episode_returns[:n]), np.mean(res.episode_returns[-n:])
    admit_all = admit_all_return()
    print(f"dvrl {first:.1f} -> {last:.1f}; admit-all {admit_all:.1f}")
    assert last > first + 60.0
    assert last > admit_all + 40.0
    env, agent, total = ToyAdmissionEnv(max_candidates=K), load_agent(str(tmp_path)), 0.0
    for ep in range(100):  # the saved estimator, deterministic, on episodes it never saw
        obs, _ = env.reset(seed=20_000 + ep)
        done = False
        while not done:
            obs, reward, done, _, _ = env.step(agent.act(obs))
            total += float(reward)
    assert total / 100 > admit_all + 40.0


@pytest.mark.parametrize("start", [-4.0, -2.5, 0.0, 2.5, 4.0])
def test_the_regulariser_pushes_the_mean_selection_probability_back_inside_its_bounds(start):
    """Alone (no advantage), gradient steps on the loss move mean(p) into [epsilon, threshold], and stop there."""
    args = dvrl.Args(epsilon=0.2, threshold=0.8, reg_coef=1.0)
    logits = torch.full((8,), start).add(torch.linspace(-0.5, 0.5, 8)).requires_grad_()
    optimizer = torch.optim.SGD([logits], lr=20.0)  # sigmoid's slope is small at |logit| 4
    before = float(torch.sigmoid(logits.detach()).mean())
    for _ in range(200):
        optimizer.zero_grad()
        p = torch.sigmoid(logits).mean()
        loss = dvrl.drive_loss(torch.zeros(()), 0.0, p, args)
        loss.backward()
        inside = args.epsilon <= float(p.detach()) <= args.threshold
        assert (float(logits.grad.abs().sum()) == 0.0) == inside  # a gradient exactly when outside
        if float(p.detach()) > args.threshold:
            assert (logits.grad > 0).all()  # descent lowers every probability
        elif float(p.detach()) < args.epsilon:
            assert (logits.grad < 0).all()
        optimizer.step()
    after = float(torch.sigmoid(logits.detach()).mean())
    assert args.epsilon - 1e-3 <= after <= args.threshold + 1e-3, (before, after)
    if args.epsilon <= before <= args.threshold:
        assert after == pytest.approx(before)  # inside the bounds it leaves the selection alone


def test_selection_penalty_is_zero_inside_and_linear_outside():
    p = torch.tensor([0.0, 0.05, 0.1, 0.5, 0.9, 0.95, 1.0])
    got = dvrl.selection_penalty(p, 0.1, 0.9)
    np.testing.assert_allclose(got.numpy(), [0.1, 0.05, 0.0, 0.0, 0.0, 0.05, 0.1], atol=1e-6)


def test_the_marginal_is_the_confidence_minus_the_mean_over_valid_slots_only():
    rng = np.random.default_rng(0)
    cand = rng.random((2, 6, 5)).astype(np.float32)
    valid = np.array([[1, 1, 0, 1, 0, 0], [0, 0, 0, 0, 0, 0]], bool)
    got = marginal(torch.as_tensor(cand), torch.as_tensor(valid), 3).numpy()
    want = np.where(valid[0], cand[0, :, 3] - cand[0, valid[0], 3].mean(), 0.0)  # naive reference
    np.testing.assert_allclose(got[0], want, atol=1e-6)
    assert abs(got[0][valid[0]].sum()) < 1e-6 and not got[1].any()  # centred; a drive without candidates: 0
    other = cand.copy()
    other[:, ~valid[0]] = 99.0  # whatever the padded slots hold
    np.testing.assert_array_equal(marginal(torch.as_tensor(other), torch.as_tensor(valid), 3).numpy(), got)


def test_the_estimator_reads_the_marginal_and_ignores_padded_slots():
    column = feature_index("prob_mean")
    net = CandidateScorer(36, 13, 16, marginal=column)
    assert net.config == {"n_features": 36, "n_state": 13, "hidden": 16, "marginal": column}
    assert CandidateScorer(36, 13, 16).config == {"n_features": 36, "n_state": 13, "hidden": 16}
    env = ToyAdmissionEnv(max_candidates=K)
    obs, _ = env.reset(seed=4)
    valid = obs["valid"] > 0.5
    assert 1 < valid.sum() < K
    net.update_norms(*(torch.as_tensor(np.asarray(x)).unsqueeze(0) for x in (obs["candidates"], valid, obs["state"])))  # fmt: skip
    assert net.cand_norm.mean.shape == (37,)  # the features, then the marginal
    agent = ScorerAgent(net)
    base = agent.logits(obs)[0].detach()
    padded = {**obs, "candidates": obs["candidates"].copy()}
    padded["candidates"][~valid] = 1.0  # padded slots changed: no valid slot's logit moves
    torch.testing.assert_close(agent.logits(padded)[0].detach()[:-1][valid], base[:-1][valid])
    shifted = {**obs, "candidates": obs["candidates"].copy()}
    shifted["candidates"][np.flatnonzero(valid)[0], column] += 0.5  # one confidence up: every marginal moves
    assert not torch.equal(agent.logits(shifted)[0].detach()[:-1][valid], base[:-1][valid])


def test_a_saved_model_reloads_and_acts_as_the_trained_one(tmp_path):
    args = dvrl.Args(timesteps=64, out=str(tmp_path), **TOY)
    trained: list[ScorerAgent] = []

    def learn(agent, env, evaluator, a):
        trained.append(agent)
        return dvrl.learn(agent, env, evaluator, a)

    res = train_scorer(args, dvrl.estimator(args), learn)
    meta, model_file = read_sidecar(tmp_path)
    assert model_file == res.model and meta["agent"] == "dvrl" and LEARNED["dvrl"] == ("DVRL", "scorer")
    assert (meta["algorithm"], meta["policy"]) == ("DVRL", "scorer")
    assert meta["scorer"]["marginal"] == feature_index("prob_mean") and meta["args"]["threshold"] == 0.9
    env = ToyAdmissionEnv(max_candidates=K)
    loaded = load_agent(str(tmp_path), env)  # the comparison's loader (`lcd compare --agents DIR`)
    assert isinstance(loaded, LearnedAgent) and loaded.name == "dvrl"
    obs, _ = env.reset(seed=7)
    for _ in range(30):
        action = loaded.act(obs)
        np.testing.assert_array_equal(action, trained[0].act(obs, deterministic=True))
        assert not action[:-1][obs["valid"] < 0.5].any()
        obs, _, done, _, _ = env.step(action)
        if done:
            obs, _ = env.reset()


def test_lcd_train_and_python_m_train_dvrl_and_refuse_foreign_flags(tmp_path, capsys):
    rc = main(["train", "--agent", "dvrl", "--env", "toy", "--timesteps", "16", "--max-candidates", str(K),
               "--threshold", "0.8", "--epsilon", "0.05", "--eval-freq", "8", "--eval-seeds", "5",
               "--checkpoint-freq", "8", "--no-progress-bar", "--no-tensorboard", "--out", str(tmp_path / "a")])  # fmt: skip
    assert rc == 0 and "model:" in capsys.readouterr().out
    meta = json.loads((tmp_path / "a" / "model.json").read_text())
    assert meta["agent"] == "dvrl" and meta["args"]["threshold"] == 0.8 and meta["args"]["epsilon"] == 0.05
    assert "--agent dvrl" in meta["command"] and (tmp_path / "a" / "eval" / "best_model.pt").is_file()
    assert main(["train", "--agent", "dvrl", "--env", "toy", "--samples-per-seed", "2"]) == 2
    assert "--samples-per-seed: not an option of agent dvrl" in capsys.readouterr().err
    assert dvrl.main(["--env", "toy", "--timesteps", "8", "--max-candidates", str(K), "--eval-freq", "0",
                      "--no-progress-bar", "--no-tensorboard", "--out", str(tmp_path / "b")]) == 0  # fmt: skip
    assert (tmp_path / "b" / "model.pt").is_file()
    helps = subprocess.run([sys.executable, "-m", "agents.dvrl", "--help"], capture_output=True, text=True,
                           check=True).stdout  # fmt: skip
    for flag in ("--epsilon", "--threshold", "--reg-coef", "--delta-momentum", "--marginal-feature",
                 "--drives-per-update"):  # fmt: skip
        assert flag in helps


def test_every_dvrl_flag_has_help_and_bad_arguments_are_refused():
    from agents.common.flags import field_help

    assert all(field_help(dvrl.Args).values())
    for bad, match in [({"epsilon": 0.9, "threshold": 0.9}, "epsilon < threshold"),
                       ({"threshold": 1.5}, "epsilon < threshold"),
                       ({"drives_per_update": 0}, "drives_per_update must be >= 1"),
                       ({"delta_momentum": 1.0}, "delta_momentum"),
                       ({"marginal_feature": "nope"}, "unknown marginal_feature 'nope'")]:  # fmt: skip
        with pytest.raises(ValueError, match=match):
            dvrl.Args(**bad)
    with pytest.raises(ValueError, match="not the DVRL agent"):
        dvrl.train(dvrl.Args(agent="reinforce"))


def test_delta_is_a_moving_average_per_drive_index():
    delta = dvrl.Delta(0.5)
    assert delta.advantage(0, 10.0) == 0.0  # the first reward is its own baseline
    assert delta.advantage(0, 20.0) == 10.0 and delta.mean[0] == 15.0
    assert delta.advantage(1, 3.0) == 0.0 and delta.mean == {0: 15.0, 1: 3.0}
