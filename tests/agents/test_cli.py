import json

from agents.cli import main
from lcd.data.folder import read_folder
from lcd.data.png import read_png


def test_lcd_sim_writes_a_dataset_and_a_contact_sheet(tmp_path, capsys):
    out = tmp_path / "lr"
    assert (
        main(["sim", "--workspace", "LR", "--seed", "2", "--preset", "tiny", "--out", str(out), "--quiet"])
        == 0
    )
    folder = read_folder(out)
    assert folder.dataset_names == ["LR-1", "LR-2"]
    assert set(folder.round_names) == {"reference", "group1", "group2", "val_group1", "val_group2"}
    ds = folder.dataset("LR-1")
    assert ds.retrain.name == "group2" and ds.validation.name == "val_group2" and ds.test.name == "group1"
    sheet = read_png(out / "contact_sheet.png", "rgb")
    assert sheet.shape[0] > 200 and sheet.shape[1] >= 3 * 240
    meta = json.loads((out / "manifest.json").read_text())["meta"]
    assert meta["simulator"]["seed"] == 2
    assert "contact sheet" in capsys.readouterr().out


def test_lcd_sim_names_valid_workspaces(tmp_path, capsys):
    assert main(["sim", "--workspace", "kitchen", "--preset", "tiny", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "unknown workspace kind 'kitchen'" in err and "living_room (LR)" in err


def test_device_and_gen1_threads_flags_are_checked(tmp_path, capsys, monkeypatch):
    import torch

    monkeypatch.delenv("LCD_DEVICE", raising=False)  # restored after the test, whatever main() sets
    monkeypatch.delenv("LCD_GEN1_THREADS", raising=False)
    args = ["sim", "--workspace", "LR", "--preset", "tiny", "--out", str(tmp_path / "x"), "--quiet"]
    assert main(["--gen1-threads", "0", *args]) == 2
    assert "--gen1-threads must be >= 1, got 0" in capsys.readouterr().err
    if not torch.cuda.is_available():
        assert main(["--device", "cuda", *args]) == 2
        assert "--device: device 'cuda' asked for, but CUDA is not available here" in capsys.readouterr().err
    assert main(["--device", "cpu", "--gen1-threads", "3", *args]) == 0
    import os

    assert os.environ["LCD_DEVICE"] == "cpu" and os.environ["LCD_GEN1_THREADS"] == "3"


def test_protocol_flag_picks_the_registered_id(capsys):
    import gymnasium as gym
    import pytest

    import lcd_env  # noqa: F401
    from agents.commands import registered_id

    pairs = [
        ("tiny", "v0"),
        ("quick", "v0"),
        ("tiny", "v1"),
        ("quick", "v1"),
        ("tiny", "v2"),
        ("quick", "v2"),
    ]
    assert [registered_id(p, v) for p, v in pairs] == [
        "LCD-Tiny-v0", "LCD-v0", "LCD-Tiny-v1", "LCD-v1", "LCD-Tiny-v2", "LCD-v2"]  # fmt: skip
    assert all(registered_id(p, v) in gym.registry for p in ("tiny", "quick") for v in ("v1", "v2"))
    with pytest.raises(SystemExit) as exc:
        main(["compare", "--protocol", "v9", "--agents", "paper"])
    assert exc.value.code == 2 and "invalid choice: 'v9'" in capsys.readouterr().err


def test_lcd_compare_warm_only_trains_each_rooms_generation_1_once_and_runs_no_episode(tmp_path, capsys):
    cache, out = tmp_path / "cache", tmp_path / "cmp"
    args = ["compare", "--preset", "tiny", "--protocol", "v1", "--datasets", "LR-1,LR-2", "--seeds", "0",
            "--agents", "paper,oracle", "--cache", str(cache), "--out", str(out), "--warm-only", "--quiet"]  # fmt: skip
    assert main(args) == 0
    assert "generation 1 of 1 room(s)" in capsys.readouterr().out  # LR-1 and LR-2 of seed 0: one room
    (pt,) = cache.glob("gen1-*.pt")
    stamp = pt.stat().st_mtime_ns
    assert not out.exists()
    assert main(args) == 0  # from the cache: not trained again
    assert pt.stat().st_mtime_ns == stamp and list(cache.glob("gen1-*.pt")) == [pt]


def test_lcd_machine_prints_this_machine_as_records_name_it(capsys):
    import json

    from lcd.machine import machine, machine_id

    assert main(["machine"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == {"id": machine_id(), **machine()}
