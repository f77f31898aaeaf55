"""Learned agents on the real LCD-Tiny-v0: a few training steps run, the model loads into `lcd run`."""

from __future__ import annotations

import dataclasses
import json

import pytest

from agents import dvrl, ppo, reinforce
from agents.cli import main
from agents.common.envs import make_env
from agents.evaluation.episode import run_episode
from agents.evaluation.load import load_agent

FAST = {"threshold": 0.2, "retrain_iterations": 4, "filter_epochs": 1, "synthetic_pairs": 8}  # cheap steps
EVAL_SEED = 9  # held out from the seed pool [0, 1]; the env tests use it too, so its generation 1 is cached


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def lcd_args(trainer, gen1_cache: str, out: str, **kwargs):
    kwargs = {"timesteps": 4, "eval_freq": 4, "checkpoint_freq": 4, **kwargs}
    return trainer.Args(preset="tiny", workspace="living_room", train_seeds=(0, 1), eval_seeds=(EVAL_SEED,),
                        lifelong=FAST, cache_dir=gen1_cache, out=out, progress_bar=False, tensorboard=False,
                        **kwargs)  # fmt: skip


def test_ppo_set_trains_on_lcd_tiny_and_runs_in_lcd_run(gen1_cache, tmp_path, capsys):
    # one 2-drive episode, one update, one evaluation and one checkpoint at its end
    steps = {"timesteps": 2, "eval_freq": 2, "checkpoint_freq": 2, "n_steps": 2, "batch_size": 2}
    res = ppo.train(lcd_args(ppo, gen1_cache, str(tmp_path), agent="ppo-set", n_epochs=1, **steps))
    meta = json.loads(res.sidecar.read_text())
    assert (
        meta["env_id"] == "LCD-Tiny-v0"
        and meta["train_seeds"] == [0, 1]
        and meta["eval_seeds"] == [EVAL_SEED]
    )
    assert meta["env_kwargs"]["lifelong"] == FAST and meta["env_kwargs"]["seed_pool"] == [0, 1]
    # the rooms reset (the episode's and SB3's reset after it), found under Monitor through the VecEnv
    assert meta["gen1_sha256"] and set(meta["gen1_sha256"]) <= {"0/living_room", "1/living_room"}
    assert all(len(d) == 64 for d in meta["gen1_sha256"].values())
    assert len(res.episode_returns) == 1  # 2 steps of a 2-drive episode
    assert (tmp_path / "eval" / "evaluations.npz").is_file()
    # SB3's checkpoint, and the loop saved at the end for --resume (agents.common.sb3_resume)
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "model_2_steps.zip",
        "resume.pt",
        "resume.zip",
    ]
    rc = main(["run", "--agent", str(tmp_path), "--preset", "tiny", "--workspace", "living_room",
               "--seed", str(EVAL_SEED), "--rounds", "1", "--cache", gen1_cache])  # fmt: skip
    captured = capsys.readouterr()
    assert rc == 0 and "ppo-set on LR-" in captured.out and "warning" not in captured.err
    rc = main(["run", "--agent", str(tmp_path), "--preset", "tiny", "--seed", "0", "--rounds", "1",
               "--cache", gen1_cache])  # fmt: skip
    assert rc == 0 and "trained on episode seeds [0, 1]" in capsys.readouterr().err  # warned, not refused
    # the comparison refuses it on its training seeds and runs it on held-out ones
    from agents.evaluation.compare import EpisodeSpec, run_specs

    kw = {"id": "LCD-Tiny-v0", "cache_dir": gen1_cache, "rounds": 1, "lifelong": FAST}
    with pytest.raises(ValueError, match=r"trained on episode seeds \[0, 1\]"):
        run_specs([EpisodeSpec(str(tmp_path), "LR-1", 0)], tmp_path / "cmp", kw, progress=False)
    (rec,) = run_specs([EpisodeSpec(str(tmp_path), "LR-1", EVAL_SEED)], tmp_path / "cmp", kw, progress=False)
    assert rec["agent"] == str(tmp_path) and rec["seed"] == EVAL_SEED and "f_score" in rec["test"]


@pytest.mark.slow  # 20-50 s each (cache warm or not); the PPO test above covers the same machinery
@pytest.mark.parametrize("agent", ["maskable-ppo-set", "reinforce", "dvrl"])
def test_maskable_ppo_reinforce_and_dvrl_train_on_lcd_tiny(gen1_cache, tmp_path, agent):
    if agent == "reinforce":
        res = reinforce.train(lcd_args(reinforce, gen1_cache, str(tmp_path), episodes_per_update=1))
    elif agent == "dvrl":
        res = dvrl.train(lcd_args(dvrl, gen1_cache, str(tmp_path), drives_per_update=1))
    else:
        res = ppo.train(lcd_args(ppo, gen1_cache, str(tmp_path), agent=agent, n_steps=4,
                                       batch_size=4, n_epochs=1))  # fmt: skip
    meta = json.loads(res.sidecar.read_text())
    assert meta["gen1_sha256"] and set(meta["gen1_sha256"]) <= {"0/living_room", "1/living_room"}
    env = make_env(meta["env_id"], {**meta["env_kwargs"], "seed_pool": None})
    try:
        ep = run_episode(env, load_agent(str(tmp_path), env), EVAL_SEED)
    finally:
        env.close()
    assert ep.agent == agent and len(ep.steps) == 2 and "f_score" in ep.test


def test_pool_seeds_repeat_replays_the_episode_and_keeps_the_draws(gen1_cache):
    """The leave-one-out replays of REINFORCE: same room, group and observation; later draws unchanged."""
    from agents.common.envs import PoolSeeds

    kw = {"workspace": "random", "seed_pool": [0, 1], "cache_dir": gen1_cache, "rounds": 1, "lifelong": FAST}
    env, plain = (PoolSeeds(make_env("LCD-Tiny-v0", kw)) for _ in range(2))
    try:
        with pytest.raises(RuntimeError, match="nothing to repeat"):
            env.reset(options={"repeat": True})
        # draw seed 54: the replayed episode in the convenience store (seed 0), the next two draws in
        # the living room (seed 1, groups 1 and 2), rooms whose generation 1 the other tests cache
        obs, info = env.reset(seed=54)
        again, info2 = env.reset(options={"repeat": True})
        assert (info2["dataset"], info2["seed"]) == (info["dataset"], info["seed"])
        for key in obs:
            assert (obs[key] == again[key]).all(), key
        plain.reset(seed=54)
        for _ in range(2):  # the replay left the draw of the next episodes where it was (a replay that
            # moves the generator already fails the first: LR-2 drawn for LR-1)
            assert env.reset()[1]["dataset"] == plain.reset()[1]["dataset"]
            assert env.unwrapped.episode_seed == plain.unwrapped.episode_seed
    finally:
        env.close()
        plain.close()


def test_imitation_on_lcd_tiny_collects_one_drive_per_room_and_names_what_it_lacks(gen1_cache, tmp_path):
    """The tiny detector finds no real object (its generation 1 is 100 steps): a clear error, no model."""
    from agents import imitation

    args = imitation.Args(preset="tiny", workspace="living_room", train_seeds=(0, 1), eval_seeds=(EVAL_SEED,),
                                lifelong=FAST, cache_dir=gen1_cache, out=str(tmp_path), rounds=1,
                                progress_bar=False, tensorboard=False)  # fmt: skip
    assert imitation.episodes(args) == [(s, {"workspace": "living_room", "test_group": g})
                                              for s in (0, 1) for g in (1, 2)]  # fmt: skip
    observations, labels, seeds, kinds, _ = imitation.collect(args)
    assert len(observations) == 4 and all(lab.shape == (64,) for lab in labels)
    assert seeds.tolist() == [0, 0, 1, 1] and kinds.tolist() == ["living_room"] * 4
    assert all(not lab[o["valid"] < 0.5].any() for o, lab in zip(observations, labels))
    with pytest.raises(ValueError, match="needs real and false candidates"):
        imitation.train(args)
    assert not (tmp_path / "model.pt").exists()


def test_an_imitation_sidecar_names_the_generation_1_of_exactly_the_rooms_visited(gen1_cache, tmp_path):
    """LCD-Tiny-v1, oracle-touch (the tiny detector's candidates touch real objects): training seed 5 is never
    reached (4 drives: seeds 0 and 1, both groups), so the sidecar names rooms 0 and 1 with their digests."""
    from agents import imitation
    from lcd.detect.checkpoint import load_checkpoint, state_digest

    args = imitation.Args(preset="tiny", protocol="v1", workspace="living_room", train_seeds=(0, 1, 5),
                          eval_seeds=(EVAL_SEED,), lifelong=FAST, cache_dir=gen1_cache, out=str(tmp_path), rounds=1,
                          timesteps=4, target="oracle-touch", epochs=20, progress_bar=False, tensorboard=False)  # fmt: skip
    meta = json.loads(imitation.train(args).sidecar.read_text())
    assert meta["train_seeds"] == [0, 1, 5] and meta["drives"] == 4
    env, want = make_env("LCD-Tiny-v1", {**meta["env_kwargs"], "seed_pool": None}), {}
    try:
        for seed in (0, 1):
            env.reset(seed=seed, options={"test_group": 1})
            gen1, _, _ = load_checkpoint(env.unwrapped.run.checkpoint_path(1))
            want[f"{seed}/living_room"] = state_digest(gen1.state_dict())
    finally:
        env.close()
    assert meta["gen1_sha256"] == want and len(set(want.values())) == 2


def test_a_fit_from_saved_drives_is_the_fit_that_collected_them(gen1_cache, tmp_path):
    """LCD-Tiny-v1, 2 drives per episode: a leave-one-kind-out run saves its drives; a pooled model fitted from
    them has the bits of a pooled run that collects its own, and names the drives file it came from."""
    from agents import imitation
    from agents.common.drives import file_sha256

    common = dict(preset="tiny", protocol="v1", train_seeds=(0,), eval_seeds=(EVAL_SEED,), lifelong=FAST,
                  cache_dir=gen1_cache, rounds=2, target="oracle-touch", epochs=20, progress_bar=False,
                  tensorboard=False)  # fmt: skip
    folds = tmp_path / "folds"
    imitation.train(imitation.Args(workspace="living_room,conference_room", leave_one_kind_out=True, out=str(folds),
                                   **common))  # fmt: skip
    assert (folds / "drives.npz").is_file() and (folds / "living_room" / "model.pt").is_file()
    fitted = imitation.train(imitation.Args(workspace="living_room,conference_room", drives=str(folds),
                                            out=str(tmp_path / "from_drives"), **common))  # fmt: skip
    collected = imitation.train(imitation.Args(workspace="living_room,conference_room",
                                               out=str(tmp_path / "collected"), **common))  # fmt: skip
    assert file_sha256(fitted.model) == file_sha256(collected.model)
    meta = json.loads(fitted.sidecar.read_text())
    assert meta["drives_from"] == {
        "path": str(folds / "drives.npz"),
        "sha256": file_sha256(folds / "drives.npz"),
    }
    assert sorted(meta["gen1_sha256"]) == ["0/conference_room", "0/living_room"]
    assert meta["gen1_sha256"] == json.loads(collected.sidecar.read_text())["gen1_sha256"]
    one_kind = imitation.train(imitation.Args(workspace="living_room", drives=str(folds), out=str(tmp_path / "lr"),
                                              **common))  # fmt: skip
    assert json.loads(one_kind.sidecar.read_text())["drives"] == 4  # 1 seed x 2 groups x 2 drives of one kind
    swapped = imitation.train(imitation.Args(workspace="conference_room,living_room", drives=str(folds),
                                             out=str(tmp_path / "swapped"), **common))  # fmt: skip
    fresh = imitation.train(imitation.Args(workspace="conference_room,living_room", out=str(tmp_path / "fresh"),
                                           **common))  # fmt: skip
    assert (
        file_sha256(swapped.model) == file_sha256(fresh.model) != file_sha256(fitted.model)
    )  # the run's order
    assert json.loads((folds / "drives.json").read_text())["commits"] == [meta["commit"]]


def test_saved_drives_are_refused_when_they_cannot_be_the_runs(gen1_cache, tmp_path):
    """Another target, a missing room, changed bytes: each refused by name before anything is fitted."""
    from agents import imitation

    common = dict(preset="tiny", protocol="v1", eval_seeds=(EVAL_SEED,), lifelong=FAST, cache_dir=gen1_cache,
                  rounds=1, epochs=5, progress_bar=False, tensorboard=False, workspace="living_room")  # fmt: skip
    src = tmp_path / "src"
    imitation.train(imitation.Args(train_seeds=(0,), target="oracle-touch", out=str(src), **common))
    with pytest.raises(ValueError, match="another spec .*target"):
        imitation.train(imitation.Args(train_seeds=(0,), target="oracle", drives=str(src), out=str(tmp_path / "a"),
                                       **common))  # fmt: skip
    with pytest.raises(ValueError, match="no drives of room.*1/living_room"):
        imitation.train(imitation.Args(train_seeds=(0, 1), target="oracle-touch", drives=str(src),
                                       out=str(tmp_path / "b"), **common))  # fmt: skip
    cut = tmp_path / "cut"  # 2 groups x 2 drives, cut after 3
    imitation.train(imitation.Args(train_seeds=(0,), target="oracle-touch", out=str(cut), **{**common, "rounds": 2},
                                   timesteps=3))  # fmt: skip
    with pytest.raises(ValueError, match="fewer drives than a whole room.*cut short"):
        imitation.train(imitation.Args(train_seeds=(0,), target="oracle-touch", drives=str(cut),
                                       out=str(tmp_path / "d"), **{**common, "rounds": 2}))  # fmt: skip
    npz = src / "drives.npz"
    npz.write_bytes(npz.read_bytes() + b"\0")
    with pytest.raises(ValueError, match="do not match the sha256"):
        imitation.train(imitation.Args(train_seeds=(0,), target="oracle-touch", drives=str(src),
                                       out=str(tmp_path / "c"), **common))  # fmt: skip
    assert not (tmp_path / "c" / "model.pt").exists()


def test_an_interrupted_collection_resumes_from_its_episode_parts(gen1_cache, tmp_path):
    """Every episode collected to its end is saved under OUT/drives.parts; a rerun reads those back and runs
    only the missing ones, and fits the bits of the run that collected everything."""
    from agents import imitation
    from agents.common.drives import file_sha256

    args = imitation.Args(preset="tiny", protocol="v1", workspace="living_room", train_seeds=(0,),
                          eval_seeds=(EVAL_SEED,), lifelong=FAST, cache_dir=gen1_cache, out=str(tmp_path), rounds=2,
                          target="oracle-touch", epochs=20, progress_bar=False, tensorboard=False)  # fmt: skip
    first = file_sha256(imitation.train(args).model)
    parts = sorted((tmp_path / "drives.parts").glob("*.npz"))
    assert [p.name for p in parts] == ["seed0-living_room-group1.npz", "seed0-living_room-group2.npz"]
    kept = parts[0].stat().st_mtime_ns
    parts[1].unlink()  # as if the run had stopped during the second episode
    (tmp_path / "model.pt").unlink()
    assert file_sha256(imitation.train(args).model) == first
    assert parts[0].stat().st_mtime_ns == kept and parts[1].is_file()
    other = dataclasses.replace(args, target="oracle")
    with pytest.raises(ValueError, match="drives.parts: episodes collected under another spec"):
        imitation.train(other)


def test_episode_parts_of_another_drive_count_are_refused(gen1_cache, tmp_path):
    """A part that holds other than the run's drives per episode (the spec leaves rounds unset, so the env id's
    default decides: parts from code with another default) is refused, the folder named."""
    import numpy as np

    from agents import imitation

    args = imitation.Args(preset="tiny", protocol="v1", workspace="living_room", train_seeds=(0,),
                          eval_seeds=(EVAL_SEED,), lifelong=FAST, cache_dir=gen1_cache, out=str(tmp_path),
                          target="oracle-touch", epochs=5, progress_bar=False, tensorboard=False)  # fmt: skip
    imitation.train(args)  # LCD-Tiny-v1's 2 drives an episode
    part = tmp_path / "drives.parts" / "seed0-living_room-group1.npz"
    with np.load(part) as data:
        arrays = {k: data[k][:1] if data[k].ndim else data[k] for k in data.files}
    np.savez_compressed(part, **arrays)
    with pytest.raises(ValueError, match="1 drives, this run collects 2 an episode; remove .*drives.parts"):
        imitation.train(args)
