"""The set policies and the REINFORCE scorer: order invariance, padded slots never admitted, the toy env."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from agents.common.maskable import MaskableSetPolicy
from agents.common.networks import PAD_LOGIT, CandidateScorer, RunningNorm
from agents.common.policies import SetPolicy
from agents.common.toy import ToyAdmissionEnv, admission_f_score

K = 12


@pytest.fixture()
def toy() -> ToyAdmissionEnv:
    return ToyAdmissionEnv(max_candidates=K)


def _obs(n_valid: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    cand = np.zeros((K, 36), np.float32)
    cand[:n_valid] = rng.uniform(-1, 1, (n_valid, 36))
    valid = np.zeros(K, np.float32)
    valid[:n_valid] = 1
    return {"candidates": cand, "valid": valid, "state": rng.uniform(0, 1, 13).astype(np.float32)}


def _permuted(obs: dict[str, np.ndarray], perm: np.ndarray) -> dict[str, np.ndarray]:
    return {"candidates": obs["candidates"][perm], "valid": obs["valid"][perm], "state": obs["state"]}


def _policy(toy: ToyAdmissionEnv, maskable: bool, attention: bool) -> SetPolicy:
    if maskable:
        from sb3_contrib import MaskablePPO

        model = MaskablePPO(
            MaskableSetPolicy, toy, policy_kwargs={"attention": attention}, seed=0, device="cpu"
        )
    else:
        from stable_baselines3 import PPO

        model = PPO(SetPolicy, toy, policy_kwargs={"attention": attention}, seed=0, device="cpu")
    model.policy.set_training_mode(False)
    return model.policy


def _heads(policy: SetPolicy, obs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(K + 1,) admit + filter logits and the value of one observation."""
    tensor, _ = policy.obs_to_tensor(obs)
    with torch.no_grad():
        features = policy.extract_features(tensor)
        logits = policy.mlp_extractor.forward_actor(features)[0].numpy()
        value = policy.predict_values(tensor)[0].numpy()
    return logits, value


@pytest.mark.parametrize("maskable", [False, True], ids=["ppo", "maskable"])
@pytest.mark.parametrize("attention", [False, True], ids=["deepsets", "attention"])
def test_set_policy_is_invariant_to_candidate_order(toy, maskable, attention):
    policy = _policy(toy, maskable, attention)
    obs = _obs(7)
    for layer in policy.mlp_extractor.modules():  # untrained heads are ~0: make them matter
        if isinstance(layer, torch.nn.Linear):
            torch.nn.init.normal_(layer.weight, std=0.5)
    policy.mlp_extractor.cand_norm.update(torch.rand(50, 36) * 2)  # a normalisation that is not the identity
    logits, value = _heads(policy, obs)
    perm = np.random.default_rng(1).permutation(K)  # mixes valid and padded slots
    p_logits, p_value = _heads(policy, _permuted(obs, perm))
    np.testing.assert_allclose(p_logits[:-1], logits[:-1][perm], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(p_logits[-1], logits[-1], rtol=1e-5, atol=1e-5)  # filter logit
    np.testing.assert_allclose(p_value, value, rtol=1e-5, atol=1e-5)
    assert np.all(logits[7:-1] == PAD_LOGIT) and np.all(logits[:7] > PAD_LOGIT)
    assert np.std(logits[:7]) > 1e-3  # the candidates are told apart


@pytest.mark.parametrize("maskable", [False, True], ids=["ppo", "maskable"])
def test_set_policy_never_admits_padded_slots(toy, maskable):
    policy = _policy(toy, maskable, attention=False)
    for n in (0, 1, 5, K):
        obs = _obs(n, seed=n)
        tensor, _ = policy.obs_to_tensor(obs)
        batch = {k: v.repeat(256, *[1] * (v.dim() - 1)) for k, v in tensor.items()}
        with torch.no_grad():
            dist = policy.get_distribution(batch)
            actions = dist.get_actions(deterministic=False).numpy()  # sampled, without the env's mask
        assert actions.shape == (256, K + 1)
        assert not actions[:, n:K].any(), f"{n} valid slots: a padded slot was admitted"
        if n:
            assert actions[:, :n].any()  # the valid ones are admitted sometimes


def test_set_policy_handles_a_drive_without_candidates(toy):
    policy = _policy(toy, maskable=False, attention=True)
    logits, value = _heads(policy, _obs(0))
    assert np.all(np.isfinite(logits)) and np.all(np.isfinite(value))


def test_candidate_scorer_order_invariance_and_padding():
    torch.manual_seed(0)
    scorer = CandidateScorer(36, 13, hidden=16)
    torch.nn.init.normal_(scorer.admit.weight, std=0.5)
    obs = _obs(5)
    cand, valid = torch.tensor(obs["candidates"])[None], torch.tensor(obs["valid"] > 0.5)[None]
    state = torch.tensor(obs["state"])[None]
    scorer.update_norms(cand, valid, state)
    admit, filt = scorer(cand, valid, state)
    perm = torch.randperm(K)
    p_admit, p_filt = scorer(cand[:, perm], valid[:, perm], state)
    torch.testing.assert_close(p_admit, admit[:, perm])
    torch.testing.assert_close(p_filt, filt)
    assert torch.all(admit[0, 5:] == PAD_LOGIT)


def test_running_norm_matches_batch_moments():
    rng = np.random.default_rng(0)
    x = torch.tensor(rng.normal(3.0, 2.0, (300, 4)), dtype=torch.float32)
    norm = RunningNorm(4)
    for chunk in torch.split(x, [1, 50, 0, 249]):
        norm.update(chunk)
    torch.testing.assert_close(norm.mean, x.mean(0), rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(norm.var, x.var(0, unbiased=False), rtol=1e-4, atol=1e-4)


def test_toy_env_passes_the_checks_and_its_oracle_scores_100(toy):
    check_env(toy, skip_render_check=True)
    obs, _ = toy.reset(seed=0)
    total, steps = 0.0, 0
    done = False
    while not done:
        truth = toy.candidate_truth()
        mask = toy.action_masks().reshape(-1, 2)
        assert np.array_equal(mask[:-1, 1], obs["valid"] > 0.5) and mask[-1].all()
        obs, reward, done, _, _ = toy.step(np.concatenate([truth, [True]]).astype(np.int8))
        total, steps = total + reward, steps + 1
    assert steps == toy.rounds and total == 100.0 * steps


def test_admission_f_score():
    real = np.array([1, 1, 0, 0], bool)
    assert admission_f_score(real, real) == (100.0, 100.0, 100.0)
    p, r, f = admission_f_score(np.array([1, 0, 1, 0], bool), real)
    assert (p, r, f) == (50.0, 50.0, 50.0)
    assert admission_f_score(np.zeros(4, bool), np.zeros(4, bool))[2] == 100.0
    assert admission_f_score(np.zeros(4, bool), real)[2] == 0.0
