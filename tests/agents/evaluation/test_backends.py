"""The comparison runner's backends: in-process, local process pool and Ray give identical episodes."""

from __future__ import annotations

import shutil

import pytest

from agents.evaluation.backends import Backend
from agents.evaluation.compare import EpisodeSpec, run_specs

FAST = {"threshold": 0.2, "retrain_iterations": 4, "filter_epochs": 1, "synthetic_pairs": 8}
GRID = [EpisodeSpec(a, d, 0) for d in ("LR-1", "LR-2") for a in ("paper", "random:0.5")]


@pytest.fixture(scope="module")
def kw(gen1_cache):
    return {"id": "LCD-Tiny-v0", "cache_dir": gen1_cache, "rounds": 1, "lifelong": FAST}


@pytest.fixture(scope="module")
def inprocess_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("inprocess")


@pytest.fixture(scope="module")
def inprocess(kw, inprocess_dir):
    return run_specs(GRID, inprocess_dir, kw, progress=False)


def _copy_records(specs, src, dst) -> None:
    """The records an in-process run wrote for ``specs``, where a comparison in ``dst`` reads them."""
    for spec in specs:
        spec.path(dst).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(spec.path(src), spec.path(dst))


def test_the_process_pool_gives_the_in_process_numbers(inprocess, kw, tmp_path):
    pooled = run_specs(GRID, tmp_path, kw, progress=False, backend=Backend("pool", workers=2))
    assert pooled == inprocess
    assert {r["threads"] for r in pooled} == {1} and len({r["test"]["f_score"] for r in pooled}) > 1


def test_ray_gives_the_in_process_numbers(inprocess, kw, tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed")  # CI installs it: see Makefile
    assert run_specs(GRID, tmp_path, kw, progress=False, backend=Backend("ray", workers=2)) == inprocess


def test_an_interrupted_comparison_resumes_without_redoing_episodes(inprocess, inprocess_dir, kw, tmp_path):
    _copy_records(GRID[:2], inprocess_dir, tmp_path)  # the run that was cut short: its first two episodes
    stamps = {s: s.path(tmp_path).stat().st_mtime_ns for s in GRID[:2]}
    resumed = run_specs(GRID, tmp_path, kw, progress=False, backend=Backend("pool", workers=2))
    assert resumed == inprocess
    assert {s: s.path(tmp_path).stat().st_mtime_ns for s in GRID[:2]} == stamps  # read, not rerun
    GRID[3].path(tmp_path).write_text('{"agent": ')  # a record cut short by hand
    with pytest.raises(ValueError, match=r"seed0\.json: not a readable episode record .*delete it to rerun"):
        run_specs(GRID, tmp_path, kw, progress=False)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"name": "dask"}, "unknown backend 'dask'; valid: inprocess, pool, ray"),
        ({"name": "pool", "workers": 0}, "backend workers must be an int >= 1, got 0"),
        ({"threads": 1.5}, "backend threads must be an int >= 1, got 1.5"),
        ({"name": "pool", "address": "auto"}, "--address is for the ray backend, not 'pool'"),
    ],
)
def test_bad_backend_settings_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Backend(**kwargs)


def test_a_record_made_under_other_settings_is_refused_and_an_old_one_read_with_a_warning(
    inprocess, inprocess_dir, kw, tmp_path
):
    import json

    _copy_records(GRID[:1], inprocess_dir, tmp_path)  # a record the in-process comparison made
    (rec,) = run_specs(GRID[:1], tmp_path, kw, progress=False)
    assert rec == inprocess[0]
    assert rec["provenance"]["env"]["rounds"] == 1 and "cache_dir" not in rec["provenance"]["env"]
    other = {**kw, "lifelong": {**FAST, "retrain_iterations": 5}}
    with pytest.raises(
        ValueError,
        match=r"seed0\.json: this episode was recorded under other settings "
        r"\(env: recorded .*'retrain_iterations': 4.*now .*'retrain_iterations': 5",
    ):
        run_specs(GRID[:1], tmp_path, other, progress=False)
    with pytest.raises(ValueError, match=r"threads: recorded 1, now 2"):
        run_specs(GRID[:1], tmp_path, kw, progress=False, backend=Backend(threads=2))
    path = GRID[0].path(tmp_path)
    old = {k: v for k, v in json.loads(path.read_text()).items() if k != "provenance"}
    path.write_text(json.dumps(old))
    with pytest.warns(UserWarning, match="1 episode records .* carry no provenance"):
        assert run_specs(GRID[:1], tmp_path, kw, progress=False) == [old]


def test_provenance_names_the_learned_model_file_a_seed_uses(tmp_path):
    import json

    from agents.evaluation.compare import provenance

    for k, train in enumerate(([1, 2], [0, 2])):
        fold = tmp_path / f"fold{k}"
        fold.mkdir()
        (fold / "model.pt").write_bytes(b"weights %d" % k)
        (fold / "model.json").write_text(
            json.dumps(
                {
                    "format": "lcd.agent/1",
                    "agent": "reinforce",
                    "model_file": "model.pt",
                    "env_id": "LCD-v0",
                    "train_seeds": train,
                }
            )
        )
    kw = {"id": "LCD-v0", "cache_dir": "a", "rounds": 1}
    p0 = provenance(EpisodeSpec(str(tmp_path), "LR-1", 0), kw, 1)
    p1 = provenance(EpisodeSpec(str(tmp_path), "LR-1", 1), {**kw, "cache_dir": "b"}, 1)
    assert p0["env"] == p1["env"] == {"id": "LCD-v0", "rounds": 1}
    assert p0["model"] != p1["model"]  # seed 0 reads fold0, seed 1 fold1
    (tmp_path / "fold0" / "model.pt").write_bytes(b"retrained")
    assert provenance(EpisodeSpec(str(tmp_path), "LR-1", 0), kw, 1)["model"] != p0["model"]
    assert "model" not in provenance(EpisodeSpec("paper", "LR-1", 0), kw, 1)


def test_generation1_is_trained_once_per_room_before_parallel_episodes(inprocess, kw, tmp_path):
    """In a cache holding what the comparisons above trained (the living room of seed 0) that room is found,
    the corridor of seed 3 trained: each room once, whatever the datasets of the room."""
    from agents.evaluation.backends import warm_generation1

    cache = tmp_path / "cache"
    shutil.copytree(kw["cache_dir"], cache)
    before = {f.name: f.stat().st_mtime_ns for f in cache.glob("gen1-*.pt")}
    specs = [("paper", "LR-1", 0), ("oracle", "LR-2", 0), ("paper", "COR-1", 3)]
    assert warm_generation1(specs, {**kw, "cache_dir": str(cache)}, progress=False) == 2  # LR and COR rooms
    stamps = {f.name: f.stat().st_mtime_ns for f in cache.glob("gen1-*.pt")}
    assert len(stamps) == len(before) + 1  # the corridor's
    assert {n: stamps[n] for n in before} == before  # the living room's: found, not retrained
    assert warm_generation1(specs, {**kw, "cache_dir": str(cache)}, progress=False) == 2
    assert {f.name: f.stat().st_mtime_ns for f in cache.glob("gen1-*.pt")} == stamps  # found, not retrained


def test_an_episode_joining_a_cluster_begun_on_another_machine_is_refused_before_any_work(tmp_path):
    import json

    from agents.evaluation.compare import check_one_machine
    from lcd.machine import machine

    begun = EpisodeSpec("paper", "LR-1", 0).path(tmp_path)
    begun.parent.mkdir(parents=True)
    rec = {
        "agent": "paper",
        "dataset": "LR-1",
        "seed": 0,
        "provenance": {"machine": {**machine(), "cpu": "other"}},
    }
    begun.write_text(json.dumps(rec))
    with pytest.raises(
        ValueError, match=r"seed0.json \(room LR, seed 0\) ran on cpu 'other', not this machine's"
    ):
        run_specs([EpisodeSpec("random:0.5", "LR-2", 0)], tmp_path, {"id": "LCD-Tiny-v0", "rounds": 1})
    assert not EpisodeSpec("random:0.5", "LR-2", 0).path(tmp_path).exists()
    begun.write_text(json.dumps({**rec, "provenance": {}}))
    with pytest.raises(ValueError, match="names no machine"):
        check_one_machine(tmp_path, [("random:0.5", "LR-2", 0)])
    check_one_machine(tmp_path, [("random:0.5", "CR-1", 0), ("paper", "my-room", 0), ("paper", "kitchen", 0)])
    begun.write_text(json.dumps({**rec, "provenance": {"machine": machine()}}))
    check_one_machine(tmp_path, [("random:0.5", "LR-2", 0)])
