"""The env's episode is the measurement tool's, and a protocol record imports as ``lcd compare``'s record.

Both drive one :class:`~lcd.lifelong.LifelongRun` with the same dataset, config and seed, so an agent that
acts as a protocol policy does (``paper``, ``oracle-touch``) gives the same detector and the same scores:
what lets a comparison of learned agents set them beside the benchmark's control episodes
(:mod:`agents.evaluation.imported`) without running those again.
"""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

import lcd_env  # noqa: F401  (registers the ids)
from agents.baselines import make_baseline
from agents.evaluation.episode import run_episode
from agents.evaluation.imported import import_records, main, parse_agent, protocol_episode
from agents.evaluation.report import read_records, report
from lcd.experiments.protocol import Episode, lifelong_config
from lcd.experiments.protocol import run_episode as run_protocol_episode
from lcd_env.settings import LIFELONG_V2

FAST = {"threshold": 0.2, "retrain_iterations": 4, "filter_epochs": 1, "synthetic_pairs": 8}
OVERRIDES = tuple({**LIFELONG_V2, **FAST}.items())


def _approx(x):
    return pytest.approx(x, rel=1e-12, abs=1e-12)


@pytest.fixture(scope="module")
def protocol_dir(gen1_cache, tmp_path_factory):
    """Two protocol records of LCD-Tiny-v2 with FAST's retraining (paper, oracle-touch; LR-1, seed 0)."""
    import torch

    out = tmp_path_factory.mktemp("protocol")
    before = torch.get_num_threads()
    for policy in ("paper", "oracle-touch"):
        ep = Episode(kind="living_room", group=1, seed=0, variant="v2", overrides=OVERRIDES, policy=policy,
                     drives=2, preset="tiny")  # fmt: skip
        run_protocol_episode(ep, out, gen1_cache)
    torch.set_num_threads(before)
    return out


@pytest.mark.parametrize("policy", ["paper", "oracle-touch"])
def test_an_env_episode_is_the_protocol_record_imported(policy, protocol_dir, gen1_cache, one_thread):
    record = json.loads((protocol_dir / "records" / f"LR-1_seed0_v2_{policy}.json").read_text())
    env = gym.make("LCD-Tiny-v2", workspace="living_room", test_group=1, rounds=2, cache_dir=gen1_cache,
                   lifelong=FAST)  # fmt: skip
    assert env.unwrapped.cfg == lifelong_config("tiny", **dict(OVERRIDES))
    played = run_episode(env, make_baseline(policy, env), seed=0).to_json()
    env.close()
    imported = protocol_episode(record, policy, "LCD-Tiny-v2")
    assert imported["provenance"]["env"] == {
        "id": "LCD-Tiny-v2",
        "rounds": 2,
        "lifelong": {k: v for k, v in FAST.items() if k != "threshold"},
    }
    assert imported["provenance"]["imported"]["policy"] == policy
    assert set(imported["test"]) == set(played["test"])
    for key, value in played["test"].items():
        assert imported["test"][key] == _approx(value), key
    assert imported["return"] == _approx(played["return"])
    assert imported["initial"]["gen1_sha256"] == played["initial"]["gen1_sha256"]
    for mine, theirs in zip([imported["initial"], *imported["steps"]], [played["initial"], *played["steps"]],
                            strict=True):  # fmt: skip
        for key in ("f_score", "average_precision", "precision", "recall"):
            assert mine[key] == _approx(theirs[key]), key
        for key in (
            "generation",
            "round",
            "admitted",
            "admitted_real",
            "filtered",
            "generic_kept",
            "candidates",
        ):
            assert mine.get(key, theirs.get(key)) == theirs.get(key), key
    for key in (k for k in played["steps"][-1] if k.startswith("test_")):
        assert imported["steps"][-1][key] == _approx(played["steps"][-1][key]), key
    assert played["steps"][-1]["admitted"] > 0


def test_imports_write_records_that_the_report_reads_beside_a_comparison(protocol_dir, tmp_path):
    paths = import_records(
        protocol_dir, tmp_path / "a", [("oracle-touch", "v2", "oracle-touch")], "LCD-Tiny-v2"
    )
    assert [p.relative_to(tmp_path / "a").as_posix() for p in paths] == [
        "episodes/oracle-touch/LR-1/seed0.json"
    ]
    assert import_records(protocol_dir, tmp_path / "a", [("oracle-touch", "v2", "oracle-touch")],
                          "LCD-Tiny-v2") == paths  # the same content again: nothing changes  # fmt: skip
    import_records(protocol_dir, tmp_path / "b", [("paper", "v2", "paper")], "LCD-Tiny-v2")
    records = read_records([tmp_path / "b", tmp_path / "a"])
    assert [r["agent"] for r in records] == ["paper", "oracle-touch"]
    files = report([tmp_path / "b", tmp_path / "a"])
    assert files["table"].parent == tmp_path / "b" and "oracle-touch" in files["table"].read_text()
    with pytest.raises(ValueError, match="are both paper's episode of LR-1, seed 0"):
        read_records([tmp_path / "b", tmp_path / "b"])
    other = tmp_path / "a" / "episodes" / "oracle-touch" / "LR-1" / "seed0.json"
    rec = json.loads(other.read_text())
    rec["initial"]["gen1_sha256"] = "0" * 64
    other.write_text(json.dumps(rec))
    with pytest.raises(ValueError, match="different generation-1 detectors of living_room, seed 0"):
        read_records([tmp_path / "b", tmp_path / "a"])


def test_an_import_names_its_records_machine_and_a_cluster_on_two_machines_is_refused(protocol_dir, tmp_path):
    from lcd.machine import machine

    import_records(protocol_dir, tmp_path / "a", [("oracle-touch", "v2", "oracle-touch")], "LCD-Tiny-v2")
    import_records(protocol_dir, tmp_path / "b", [("paper", "v2", "paper")], "LCD-Tiny-v2")
    path = tmp_path / "a" / "episodes" / "oracle-touch" / "LR-1" / "seed0.json"
    rec = json.loads(path.read_text())
    assert rec["provenance"]["machine"] == machine()  # the protocol record's
    assert len(read_records([tmp_path / "b", tmp_path / "a"])) == 2
    rec["provenance"]["machine"] = {**machine(), "cpu": "GenuineIntel family 6 model 143"}
    path.write_text(json.dumps(rec))
    with pytest.raises(
        ValueError, match=r"ran on different machines \(they differ in cpu\).*room LR, seed 0"
    ):
        read_records([tmp_path / "b", tmp_path / "a"])
    del rec["provenance"]["machine"]  # a record older than the field beside one that names its machine
    path.write_text(json.dumps(rec))
    with pytest.raises(ValueError, match=r"ran on different machines \(one names no machine\)"):
        read_records([tmp_path / "b", tmp_path / "a"])


def test_bad_imports_name_what_is_wrong(protocol_dir, tmp_path, capsys):
    record = json.loads((protocol_dir / "records" / "LR-1_seed0_v2_paper.json").read_text())
    with pytest.raises(ValueError, match="preset 'tiny', LCD-v2's is 'quick'"):
        protocol_episode(record, "paper", "LCD-v2")
    with pytest.raises(ValueError, match="3 drives, LCD-Tiny-v2 learns from 2"):
        protocol_episode({**record, "drives": 3}, "paper", "LCD-Tiny-v2")
    with pytest.raises(ValueError, match="not LCD-Tiny-v2's: unknown lifelong setting.*'colour'"):
        protocol_episode({**record, "lifelong": {**record["lifelong"], "colour": 1}}, "paper", "LCD-Tiny-v2")
    with pytest.raises(ValueError, match="an episode of LCD-Tiny-v2 has 3"):
        protocol_episode({**record, "generations": record["generations"][:2]}, "paper", "LCD-Tiny-v2")
    with pytest.raises(ValueError, match="one-drive protocol"):
        protocol_episode(record, "paper", "LCD-Tiny-v0")
    with pytest.raises(ValueError, match="unknown env id 'LCD-v7'"):
        protocol_episode(record, "paper", "LCD-v7")
    with pytest.raises(ValueError, match="expected NAME=VARIANT:POLICY"):
        parse_agent("noise-floor=v2-salt1")
    with pytest.raises(ValueError, match="no record of variant 'v2' and policy 'anti-oracle'"):
        import_records(protocol_dir, tmp_path, [("anti-oracle", "v2", "anti-oracle")], "LCD-Tiny-v2")
    import_records(protocol_dir, tmp_path, [("paper", "v2", "paper")], "LCD-Tiny-v2")
    (tmp_path / "episodes" / "paper" / "LR-1" / "seed0.json").write_text("{}")
    assert (
        main([str(protocol_dir), str(tmp_path), "--env-id", "LCD-Tiny-v2", "--agent", "paper=v2:paper"]) == 1
    )
    assert "exists with other content" in capsys.readouterr().err
