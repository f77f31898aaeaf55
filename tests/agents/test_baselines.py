"""The baseline agents, the episode runner, `lcd run` and the comparison runner on LCD-Tiny-v0."""

from __future__ import annotations

import json

import cv2
import gymnasium as gym
import numpy as np
import pytest

import lcd_env  # noqa: F401  (registers the ids)
from agents.baselines import BASELINES, FixedAgent, episode_env_kwargs, make_baseline
from agents.cli import main
from agents.common.agent import Agent
from agents.evaluation.compare import EpisodeSpec, run_specs, summarise, table_markdown, write_outputs
from agents.evaluation.episode import episode_table, run_episode
from lcd.lifelong import FIXED_POLICIES
from lcd_env.encoding import confidence_column

FAST = {"threshold": 0.2, "retrain_iterations": 4, "filter_epochs": 1, "synthetic_pairs": 8}


@pytest.fixture(scope="session")
def cache(gen1_cache):
    return gen1_cache


@pytest.fixture()
def env(cache):
    e = gym.make("LCD-Tiny-v0", workspace="living_room", test_group=1, cache_dir=cache, lifelong=FAST)
    yield e
    e.close()


def test_every_baseline_acts_as_documented(env):
    obs, info = env.reset(seed=0)
    valid = obs["valid"] > 0
    assert valid.sum() > 2, "the tiny room should give a few candidates"
    truth = env.unwrapped.candidate_truth()
    overlap = env.unwrapped.candidate_overlap()
    assert np.array_equal(truth, overlap >= 0.5) and not overlap[~valid].any()  # truth: most pixels real
    conf = confidence_column(obs["candidates"])
    for name in [b for b in BASELINES if b != "noisy-oracle"] + ["noisy-oracle:0.5"]:
        agent = make_baseline(name, env)
        assert isinstance(agent, Agent)
        agent.reset(0)
        a = agent.act(obs)
        assert a.shape == env.action_space.shape and env.action_space.contains(a.astype(np.int8))
        admit, filt = a[:-1].astype(bool), bool(a[-1])
        assert not admit[~valid].any()  # padded slots stay 0
        expected = {
            "paper": (valid, True),
            "paper-no-filter": (valid, False),
            "generic-only": (np.zeros_like(valid), False),
            "oracle": (truth & valid, True),
            "anti-oracle": (~truth & valid, True),
            "oracle-touch": ((overlap > 0) & valid, True),
            "noise-floor": (valid, True),  # the paper's admissions; its env differs, not its action
        }
        if name in expected:
            np.testing.assert_array_equal(admit, expected[name][0])
            assert filt == expected[name][1]
        if (
            name == "noisy-oracle:0.5"
        ):  # half of the valid slots (rounded either way) disagree with the oracle
            assert abs((admit != (truth & valid))[valid].sum() - valid.sum() / 2) <= 0.5 and filt
        if name == "confidence":  # the most confident half of the valid slots
            k = int(np.ceil(0.5 * valid.sum()))
            assert admit.sum() == k and conf[admit].min() >= conf[valid & ~admit].max()
    zero, one = make_baseline("random:0", env), make_baseline("random:1", env)
    assert not zero.act(obs)[:-1].any() and (one.act(obs)[:-1].astype(bool) == valid).all()
    r1, r2 = make_baseline("random:0.5"), make_baseline("random:0.5")
    r1.reset(3)
    r2.reset(3)
    np.testing.assert_array_equal(r1.act(obs), r2.act(obs))


@pytest.mark.parametrize(
    ("spec", "message"),
    [("greedy", "unknown agent 'greedy'"), ("random:x", "must be a number"), ("random:2", "in \\[0, 1\\]"),
     ("paper:1", "takes no parameter"), ("oracle", "needs the env"), ("confidence:0", "in \\(0, 1\\]"),
     ("anti-oracle", "the anti-oracle agent needs the env"), ("anti-oracle:1", "takes no parameter"),
     ("noise-floor:2", "takes no parameter"), ("noisy-oracle", "needs its flip share"),
     ("noisy-oracle:1.5", "flip share must be in \\[0, 1\\], got '1.5'"),
     ("noisy-oracle:-0.1", "flip share must be in \\[0, 1\\], got '-0.1'"),
     ("noisy-oracle:nan", "flip share must be in \\[0, 1\\], got 'nan'"), ("noisy-oracle:0.2", "needs the env")],
)  # fmt: skip
def test_bad_agent_specs(spec, message):
    with pytest.raises(ValueError, match=message):
        make_baseline(spec)


def test_the_fixed_agents_are_the_fixed_policies_of_lcd():
    assert BASELINES[: len(FIXED_POLICIES)] == tuple(FIXED_POLICIES)
    for name, policy in FIXED_POLICIES.items():
        agent = make_baseline(name)
        assert isinstance(agent, FixedAgent) and agent.name == name
        assert (agent.admit_all, agent.filter_generic) == (policy.admit_all, policy.filter_generic)


class _Truth:
    """The one method of the env the oracles read, without an env."""

    def __init__(self, truth: np.ndarray) -> None:
        self.unwrapped, self.truth = self, truth

    def candidate_truth(self) -> np.ndarray:
        return self.truth


def test_noisy_oracle_flips_a_share_of_the_valid_slots_reproducibly():
    truth = np.arange(24) % 3 == 0
    valid = np.arange(24) < 20
    obs = {"valid": valid.astype(np.float32)}
    oracle = (truth & valid).astype(np.int8)
    assert (make_baseline("noisy-oracle:0", _Truth(truth)).act(obs)[:-1] == oracle).all()
    anti = make_baseline("noisy-oracle:1", _Truth(truth)).act(obs)[:-1]
    np.testing.assert_array_equal(anti, make_baseline("anti-oracle", _Truth(truth)).act(obs)[:-1])
    assert not anti[~valid].any() and anti[valid].sum() == 20 - oracle.sum()
    agent, again = (
        make_baseline("noisy-oracle:0.25", _Truth(truth)),
        make_baseline("noisy-oracle:0.25", _Truth(truth)),
    )
    acts = []
    for a in (agent, again):
        a.reset(7)
        acts.append(np.stack([a.act(obs) for _ in range(3)]))
    np.testing.assert_array_equal(acts[0], acts[1])  # the reset seed decides the flips
    flips = (acts[0][:, :-1] != oracle).sum(axis=1)
    np.testing.assert_array_equal(flips, [5, 5, 5])  # 0.25 x 20 valid slots, exactly
    assert (acts[0][:, -1] == 1).all() and not acts[0][:, 20:-1].any()
    assert len({tuple(r) for r in acts[0]}) > 1  # other slots on other drives
    agent.reset(8)
    assert not (np.stack([agent.act(obs) for _ in range(3)]) == acts[0]).all()
    odd = make_baseline("noisy-oracle:0.13", _Truth(truth))  # 2.6 slots: 2 or 3, 2.6 on average
    odd.reset(0)
    counts = [int((odd.act(obs)[:-1] != oracle).sum()) for _ in range(400)]
    assert set(counts) == {2, 3} and np.mean(counts) == pytest.approx(2.6, abs=0.1)
    none_valid = odd.act({"valid": np.zeros(24, np.float32)})
    assert not none_valid[:-1].any() and none_valid[-1] == 1  # a drive without candidates admits nothing


def test_noise_floor_runs_under_a_shifted_retraining_seed():
    base = {"id": "LCD-Tiny-v0", "rounds": 1}
    assert episode_env_kwargs("paper", base) is base
    assert episode_env_kwargs("noise-floor", base) == {**base, "lifelong": {"retrain_seed": 1}}
    with_lifelong = {**base, "lifelong": {"retrain_iterations": 4, "retrain_seed": 2}}
    assert episode_env_kwargs("noise-floor", with_lifelong)["lifelong"] == {
        "retrain_iterations": 4,
        "retrain_seed": 3,
    }
    assert with_lifelong["lifelong"]["retrain_seed"] == 2  # the comparison's own settings are left alone
    with pytest.raises(ValueError, match="retrain_seed must be an int, got '1'"):
        episode_env_kwargs("noise-floor", {"lifelong": {"retrain_seed": "1"}})


def test_run_episode_and_table(env):
    ep = run_episode(env, make_baseline("paper"), seed=0)
    assert len(ep.steps) == 2 and ep.dataset == "LR-1"
    assert ep.episode_return == pytest.approx(ep.steps[-1]["f_score"] - ep.initial["f_score"])
    assert ep.steps[0]["admitted"] == ep.steps[0]["candidates"] - ep.steps[0]["truncated"]
    text = episode_table(ep)
    assert (
        "paper on LR-1, seed 0" in text and "test drive" in text and text.count("\n| ") == 4
    )  # header, generation 1, two drives
    json.dumps(ep.to_json())


def test_lcd_run_prints_a_per_drive_table(cache, tmp_path, capsys):
    out = tmp_path / "ep.json"
    argv = ["run", "--agent", "generic-only", "--workspace", "living_room", "--test-group", "1",
            "--seed", "0", "--preset", "tiny", "--rounds", "1", "--cache", cache, "--json", str(out)]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "generic-only on LR-1, seed 0" in text and "| 2 | group2 |" in text
    assert json.loads(out.read_text())["agent"] == "generic-only"
    assert main(["run", "--agent", "nope", "--preset", "tiny", "--cache", cache, "--rounds", "1"]) == 2
    assert "unknown agent 'nope'" in capsys.readouterr().err


def test_compare_runs_persists_and_resumes(cache, tmp_path, monkeypatch):
    import agents.evaluation.compare as compare_mod

    specs = [EpisodeSpec(a, "LR-1", 0) for a in ("paper", "generic-only", "noise-floor")]
    kw = {"id": "LCD-Tiny-v0", "cache_dir": cache, "rounds": 1, "lifelong": FAST}
    first = run_specs(specs, tmp_path, kw, progress=False)
    assert all(s.path(tmp_path).exists() for s in specs)
    paper, _, floor = first
    assert floor["provenance"]["env"]["lifelong"] == {**FAST, "retrain_seed": 1}
    assert paper["provenance"]["env"]["lifelong"] == FAST
    assert [s["admitted"] for s in floor["steps"]] == [s["admitted"] for s in paper["steps"]]
    assert floor["initial"] == paper["initial"]  # generation 1 is shared; the retraining streams are not
    assert floor["steps"][-1]["f_score"] != paper["steps"][-1]["f_score"] or floor["test"] != paper["test"]

    def nothing_to_run(backend):
        def run(work, units):
            assert not units, units
            return iter(())

        return run

    monkeypatch.setattr(compare_mod, "executor", nothing_to_run)
    again = run_specs(specs, tmp_path, {**kw, "cache_dir": "elsewhere"}, progress=False)  # read back
    assert again == first
    summary = summarise(first)
    assert set(summary["overall"]) == {"paper", "generic-only", "noise-floor"}
    assert summary["overall"]["noise-floor"]["clusters"] == 1
    text = table_markdown(summary)
    assert "| LR-1 |" in text and "| noise-floor | 1 |" in text
    files = write_outputs(first, summary, tmp_path / "out")
    rows = files["episodes_csv"].read_text().splitlines()
    assert len(rows) == 4 and rows[1].startswith("paper,LR-1,0,")
    for plot in ("bars", "generations"):
        image = cv2.imread(str(files[plot]))
        assert image is not None and image.shape[0] > 100, plot


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("[1]", "--lifelong must be a JSON object, got '[1]'"),
        ("{retrain", "--lifelong must be a JSON object"),
        ('{"retrain_steps": 5}', "unknown lifelong setting(s) 'retrain_steps'; valid: align,"),
    ],
)
def test_lcd_compare_names_a_bad_lifelong_override(value, message, tmp_path, capsys):
    argv = ["compare", "--preset", "tiny", "--datasets", "LR-1", "--seeds", "0", "--agents", "paper",
            "--lifelong", value, "--out", str(tmp_path), "--quiet"]  # fmt: skip
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "episodes").exists()  # refused before any episode
