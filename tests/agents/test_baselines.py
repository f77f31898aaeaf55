"""The baseline agents, the episode runner, `lcd run` and the comparison runner on LCD-Tiny-v0."""

from __future__ import annotations

import json

import cv2
import gymnasium as gym
import numpy as np
import pytest

import lcd_env  # noqa: F401  (registers the ids)
from agents.baselines import BASELINES, Agent, make_baseline
from agents.cli import main
from agents.compare import (
    EpisodeSpec,
    paired_sign_flip_p,
    run_specs,
    summarise,
    table_markdown,
    write_outputs,
)
from agents.episode import episode_table, run_episode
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
    conf = confidence_column(obs["candidates"])
    for name in BASELINES:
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
        }
        if name in expected:
            np.testing.assert_array_equal(admit, expected[name][0])
            assert filt == expected[name][1]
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
     ("paper:1", "takes no parameter"), ("oracle", "needs the env"), ("confidence:0", "in \\(0, 1\\]")],
)  # fmt: skip
def test_bad_agent_specs(spec, message):
    with pytest.raises(ValueError, match=message):
        make_baseline(spec)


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
    import agents.compare as compare_mod

    specs = [EpisodeSpec(a, "LR-1", 0) for a in ("paper", "generic-only")]
    kw = {"id": "LCD-Tiny-v0", "cache_dir": cache, "rounds": 1, "lifelong": FAST}
    first = run_specs(specs, tmp_path, kw, progress=False)
    assert all(s.path(tmp_path).exists() for s in specs)

    def nothing_to_run(plain, *args):
        assert not plain, plain
        return iter(())

    monkeypatch.setattr(compare_mod, "run_backend", nothing_to_run)
    again = run_specs(specs, tmp_path, {**kw, "cache_dir": "elsewhere"}, progress=False)  # read back
    assert again == first
    summary = summarise(first)
    assert set(summary["overall"]) == {"paper", "generic-only"}
    assert "| LR-1 |" in table_markdown(summary)
    files = write_outputs(first, summary, tmp_path / "out")
    rows = files["episodes_csv"].read_text().splitlines()
    assert len(rows) == 3 and rows[1].startswith("paper,LR-1,0,")
    for plot in ("bars", "generations"):
        image = cv2.imread(str(files[plot]))
        assert image is not None and image.shape[0] > 100, plot


def test_paired_sign_flip_p_values():
    assert paired_sign_flip_p(np.zeros(5)) == 1.0
    # all 8 differences positive: only the all-plus and all-minus patterns reach the mean
    assert paired_sign_flip_p(np.ones(8)) == pytest.approx(2 / 256)
    assert paired_sign_flip_p(np.array([1.0, -1.0, 1.0, -1.0])) == 1.0


@pytest.mark.parametrize(
    ("value", "message"),
    [("[1]", "--lifelong must be a JSON object, got '[1]'"), ("{retrain", "--lifelong must be a JSON object"),
     ('{"retrain_steps": 5}', "unknown lifelong setting(s) 'retrain_steps'; valid: align,")],
)
def test_lcd_compare_names_a_bad_lifelong_override(value, message, tmp_path, capsys):
    argv = ["compare", "--preset", "tiny", "--datasets", "LR-1", "--seeds", "0", "--agents", "paper",
            "--lifelong", value, "--out", str(tmp_path), "--quiet"]  # fmt: skip
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "episodes").exists()  # refused before any episode
