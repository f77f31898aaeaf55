from agents.cli import main


def test_lcd_paper_prints_table1_and_the_files(tmp_path, fast_budget, capsys):
    out = tmp_path / "paper"
    argv = ["paper", "--preset", "tiny", "--datasets", "LR-1", "--seeds", "0", "--out", str(out),
            "--cache", str(tmp_path / "cache"), "--figure-frames", "2", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "| dataset | without filter | with filter | difference |" in text and "| LR-1 |" in text
    for name in ("results.csv", "table1.md", "figure3.png", "figure4.png"):
        assert f"{name}: {out / name}" in text


def test_lcd_paper_takes_the_old_method_names_with_a_note(tmp_path, capsys):
    argv = ["paper", "--methods", "generic,proposed", "--generations", "0", "--out", str(tmp_path), "--quiet"]
    assert main(argv) == 1  # stops at the bad --generations, after reading --methods
    err = capsys.readouterr().err.splitlines()
    assert "lcd paper: --methods: deprecated name: 'proposed' is now 'paper' (still accepted for now)" in err


def test_lcd_paper_bad_selections_exit_2(tmp_path, capsys):
    for flag, value, msg in (("--methods", "oracle", "unknown method"), ("--seeds", "0,x", "integers"),
                             ("--datasets", "LR-9", "unknown dataset")):  # fmt: skip
        assert main(["paper", flag, value, "--out", str(tmp_path / "o"), "--quiet"]) == 2
        assert msg in capsys.readouterr().err
