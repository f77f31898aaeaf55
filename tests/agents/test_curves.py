"""`python -m agents.curves`: learning curves and their table, read back against the sidecars and event files.

Two toy agents (REINFORCE, PPO with the set policy) train for a few seconds each with TensorBoard on; the
table's env steps, episodes, wall and CPU time must be their sidecars' and its final validation return the
rolling mean of the event file's ``charts/episode_return``, read here without ``agents.curves``.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from agents import curves, imitation, ppo, reinforce
from agents.common.toy import ToyAdmissionEnv

K = 16  # toy slots, as tests/agents/test_learned_training.py
STEPS = 256
TOY = {"env": "toy", "max_candidates": K, "timesteps": STEPS, "eval_freq": 0, "checkpoint_freq": 0,
       "progress_bar": False, "tensorboard": True}  # fmt: skip


@pytest.fixture(scope="module")
def toy_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A REINFORCE and a PPO run on the toy, 256 steps each (a few seconds), their folders."""
    root = tmp_path_factory.mktemp("curves")
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        reinforce.train(reinforce.Args(out=str(root / "reinforce"), **TOY))
        ppo.train(ppo.Args(agent="ppo-set", out=str(root / "ppo-set"), n_steps=128, batch_size=64, **TOY))
    finally:
        torch.set_num_threads(n)
    return {"reinforce": root / "reinforce", "ppo-set": root / "ppo-set"}


def table_rows(md: Path) -> dict[str, dict[str, str]]:
    """curves.md's table: agent -> column -> cell."""
    lines = [line for line in md.read_text().splitlines() if line.startswith("| ")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = [dict(zip(head, (c.strip() for c in line.strip("|").split("|")))) for line in lines[1:]]
    return {r["agent"]: r for r in rows}


def event_scalars(run: Path, tag: str) -> tuple[np.ndarray, np.ndarray]:
    """``tag``'s steps and values from the run's event file, by TensorBoard's own reader."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = (run / "tb").glob("*_1/events.out.tfevents.*")
    acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
    acc.Reload()
    points = acc.Scalars(tag)
    return np.array([p.step for p in points]), np.array([p.value for p in points])


def test_the_png_and_table_hold_the_sidecars_numbers_and_the_event_files_curves(toy_runs, tmp_path):
    png, md = curves.write([toy_runs["reinforce"], toy_runs["ppo-set"]], tmp_path / "fig" / "curves.png")
    assert md == tmp_path / "fig" / "curves.md" and png.stat().st_size > 10_000
    import matplotlib.image

    assert matplotlib.image.imread(png).shape[1] == 2 * 6 * 110  # two panels, 6 inches each at 110 dpi
    rows = table_rows(md)
    assert sorted(rows) == ["ppo-set", "reinforce"]
    for agent, run in toy_runs.items():
        meta, row = json.loads((run / "model.json").read_text()), rows[agent]
        assert row["env id"] == "toy" and row["folds"] == "1" and row["folder"] == f"`{run}`"
        assert int(row["env steps"]) == meta["timesteps"] == STEPS  # 2-drive episodes, 128-step rollouts
        assert int(row["episodes"]) == meta["episodes"] == STEPS // 2
        assert float(row["wall (s)"]) == pytest.approx(meta["wall_seconds"], abs=0.051)
        assert float(row["CPU (s)"]) == pytest.approx(meta["cpu_seconds"], abs=0.051)
        steps, values = event_scalars(run, "charts/episode_return")
        assert steps[-1] == STEPS and len(steps) == (STEPS // 8 if agent == "reinforce" else STEPS // 128)
        last_tenth = values[steps > STEPS - STEPS / 10].mean()
        assert float(row["validation return"]) == pytest.approx(last_tenth, abs=0.051)
        assert row["test F"] == row["test AP"] == "-"  # the toy has no test drive


def test_progress_csv_stands_in_for_a_missing_event_file_and_no_log_is_refused_by_name(
    toy_runs, tmp_path, capsys
):
    run = tmp_path / "rf"
    shutil.copytree(toy_runs["reinforce"], run)
    want = curves.read_run(toy_runs["reinforce"]).final(curves.RETURN, 0.1)
    (events,) = (run / "tb" / "reinforce_1").glob("events.out.tfevents.*")
    events.unlink()
    assert curves.read_run(run).final(curves.RETURN, 0.1) == pytest.approx(
        want, abs=1e-4
    )  # float32 in events
    shutil.rmtree(run / "tb")
    assert curves.main([str(toy_runs["ppo-set"]), str(run), "--out", str(tmp_path / "c.png")]) == 1
    err = capsys.readouterr().err
    assert f"{run}: no training log" in err and "--no-tensorboard" in err
    assert not (tmp_path / "c.png").exists()
    (tmp_path / "empty").mkdir()
    assert curves.main([str(tmp_path / "empty"), "--out", str(tmp_path / "c.png")]) == 1  # no model, no folds
    assert f"{tmp_path / 'empty'}: neither a saved model" in capsys.readouterr().err


def test_every_event_file_of_a_run_is_read_in_the_order_of_its_name_not_its_mtime(toy_runs, tmp_path):
    """A run resumed into the same log folder writes a second event file: both are read, and a step both hold
    takes the later file's value (later by the time in its name; a copy resets mtimes)."""
    from torch.utils.tensorboard import SummaryWriter

    run = tmp_path / "rf"
    shutil.copytree(toy_runs["reinforce"], run)
    where = run / "tb" / "reinforce_1"
    (first,) = where.glob("events.out.tfevents.*")
    steps, values = event_scalars(toy_runs["reinforce"], curves.RETURN)
    last = int(steps[-1])
    writer = SummaryWriter(str(where), filename_suffix=".resumed")
    writer.add_scalar(curves.RETURN, -7.0, last)  # overrides the first file's point at that step
    writer.add_scalar(curves.RETURN, 123.0, last + 10)
    writer.close()
    (second,) = set(where.glob("events.out.tfevents.*")) - {first}
    assert curves._written_at(second) > curves._written_at(first)
    later = second.stat().st_mtime + 100.0
    os.utime(first, (later, later))  # the older file now looks newer by mtime
    got_steps, got_values = curves.read_run(run).scalars[curves.RETURN]
    assert got_steps.tolist() == sorted({*steps.tolist(), last + 10})
    assert got_values[-1] == 123.0 and got_values[-2] == -7.0
    np.testing.assert_allclose(got_values[:-2], values[:-1], rtol=1e-6)
    bad = where / "events.out.tfevents.notatime.host"
    bad.write_bytes(b"")
    with pytest.raises(ValueError, match="notatime.host: not a TensorBoard event file name"):
        curves.read_run(run)


def test_test_scores_and_a_set_of_folds(toy_runs, tmp_path):
    """Test F and AP as the LCD envs log them; two folds of one run (one clock) and of two (clocks added)."""
    from stable_baselines3.common.logger import configure

    fold_a, fold_b = tmp_path / "set" / "a", tmp_path / "set" / "b"
    for fold, offset in ((fold_a, 0.0), (fold_b, 10.0)):
        shutil.copytree(toy_runs["reinforce"], fold)
        logger = configure(str(fold / "tb" / "reinforce_2"), ["tensorboard"])  # a later run: _2 is read
        for step in range(10, 110, 10):
            logger.record_mean("charts/episode_return", step / 10)
            logger.record_mean("charts/test_f_score", 40.0 + offset + step / 100)
            logger.record_mean("charts/test_average_precision", 50.0 + offset)
            logger.dump(step)
        logger.close()
    row = table_rows(curves.write([tmp_path / "set"], tmp_path / "c.png")[1])["reinforce (2 folds)"]
    # last tenth of 100 steps: the point at 100 alone; the mean over the folds
    assert (row["folds"], row["env steps"], row["validation return"]) == ("2", "100", "10.0")
    assert (float(row["test F"]), float(row["test AP"])) == (46.0, 55.0)
    meta = json.loads((toy_runs["reinforce"] / "model.json").read_text())
    assert float(row["wall (s)"]) == pytest.approx(meta["wall_seconds"], abs=0.051)  # copies: one clock, once
    runs = curves.read_curve(tmp_path / "set").runs
    wall, cpu = meta["wall_seconds"], meta["cpu_seconds"]
    for r, extra in zip(runs, (0.0, 1.0)):  # one process: the later sidecar 1 s later, its clock 1 s longer
        r.meta.update(created=meta["created"], wall_seconds=wall + extra, cpu_seconds=cpu + extra)
    runs[1].meta["created"] = _later(meta["created"], 1)
    assert curves.clock(runs) == pytest.approx((wall + 1.0, cpu + 1.0))
    runs[1].meta["created"] = _later(meta["created"], 60)  # started a minute later: another run
    # a sum of two measured times: (x) + (x + 1) need not round as 2x + 1 does
    assert curves.clock(runs) == pytest.approx((2 * wall + 1.0, 2 * cpu + 1.0))


def _later(created: str, seconds: int) -> str:
    import datetime

    at = datetime.datetime.strptime(created, "%Y-%m-%dT%H:%M:%S%z") + datetime.timedelta(seconds=seconds)
    return at.strftime("%Y-%m-%dT%H:%M:%S%z")


def test_imitations_curve_is_its_fit(tmp_path):
    """20 toy drives of two 'seeds': the table counts drives, the third panel draws the fit's losses."""
    env, obs, labels = ToyAdmissionEnv(max_candidates=K), [], []
    for s in range(20):
        obs.append(env.reset(seed=s)[0])
        labels.append(env.candidate_truth() & (obs[-1]["valid"] > 0.5))
    out = tmp_path / "bc"
    out.mkdir()
    args = imitation.Args(out=str(out), epochs=30, progress_bar=False, tensorboard=True)
    imitation._fit_and_save(args, obs, labels, np.arange(20) % 2)
    meta = json.loads((out / "model.json").read_text())
    run = curves.read_run(out)
    steps, loss = run.scalars["train/loss"]
    assert list(steps) == list(range(1, meta["epochs_selected"] + 1)) and loss[-1] == pytest.approx(
        meta["final_loss"], rel=1e-6
    )
    png, md = curves.write([out], tmp_path / "c.png")
    import matplotlib.image

    assert matplotlib.image.imread(png).shape[1] == 3 * 6 * 110  # the fit's panel added
    row = table_rows(md)["imitation"]
    assert (row["env steps"], row["episodes"], row["validation return"]) == ("20", "20", "-")
