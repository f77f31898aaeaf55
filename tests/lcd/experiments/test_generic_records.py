"""Merging `lcd generic` records into one table."""

from __future__ import annotations

import json

import pytest

from lcd.experiments.generic_vs_classical import main, merge_results


def _row(dataset: str, seed: int, generic: float) -> dict:
    return {"dataset": dataset, "seed": seed, "classical_f_score": 1.0, "generic_f_score": generic}


def test_halves_merge_in_dataset_order_into_one_table(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps([_row("LR-1", 1, 30.0), _row("LR-1", 0, 20.0)]))
    b.write_text(json.dumps([_row("CS-2", 0, 50.0)]))
    rows = merge_results([a, b])
    assert [(r["dataset"], r["seed"]) for r in rows] == [("CS-2", 0), ("LR-1", 0), ("LR-1", 1)]
    assert main([str(tmp_path / "out"), str(a), str(b)]) == 0
    table = (tmp_path / "out" / "table.md").read_text()
    assert table == capsys.readouterr().out
    assert "| LR-1 | 1.0 ± 0.0 | 25.0 ± 7.1 | 24.0 ± 7.1 | |" in table
    assert "| **mean** | 1.0 | 33.3 | 32.3 | |" in table


def test_a_duplicate_or_unreadable_record_is_named(tmp_path):
    a = tmp_path / "a.json"
    a.write_text(json.dumps([_row("LR-1", 0, 20.0)]))
    with pytest.raises(ValueError, match="LR-1 seed 0 is already in an earlier file"):
        merge_results([a, a])
    bad = tmp_path / "bad.json"
    bad.write_text("[{")
    with pytest.raises(ValueError, match="bad.json: not a readable results.json"):
        merge_results([bad])
