import csv
import json

import pytest

from lcd.experiments.report import FIELDS, fmt, generations_table, methods_table, table1, write_rows

from .conftest import make_row

# final generation 3; the generation-2 rows (F 0) must be ignored by the tables
F = {
    ("LR-1", "paper-no-filter"): (40.0, 50.0),
    ("LR-1", "paper"): (46.0, 52.0),
    ("COR-2", "paper-no-filter"): (30.0, 34.0),
    ("COR-2", "paper"): (28.0, 30.0),
}
OLD = {"paper": "proposed", "paper-no-filter": "proposed_no_filter"}  # the methods' names before


@pytest.fixture
def rows():
    out = []
    for (ds, method), values in F.items():
        for seed, f in enumerate(values):
            out.append(make_row(ds, seed, method, 0.0, generation=2))
            out.append(make_row(ds, seed, method, f, generation=3))
    for ds in ("COR-2", "LR-1"):
        for seed in (0, 1):
            out.append(make_row(ds, seed, "generic", 20.0 + seed))
            out.append(make_row(ds, seed, "supervised", 70.0))
    return out


def test_table1_numbers(rows):
    lines = table1(rows).splitlines()
    assert "2 seed(s) (0, 1), generation 3" in lines[0]
    assert lines[2] == "| dataset | without filter | with filter | difference |"
    body = lines[4:7]
    assert body[0] == "| LR-1 | 45.0 ± 7.1 | 49.0 ± 4.2 | +4.0 ± 2.8 |"  # paper order: LR before COR
    assert body[1] == "| COR-2 | 32.0 ± 2.8 | 29.0 ± 1.4 | -3.0 ± 1.4 |"
    # average: per seed over datasets (35, 42), (37, 41), (+2, -1); then mean ± std over seeds
    assert body[2] == "| **average** | 38.5 ± 4.9 | 39.0 ± 2.8 | +0.5 ± 2.1 |"
    assert "helps (mean difference > 0) on 1 of 2 datasets" in lines[-1]


def test_table1_without_both_lifelong_methods_says_so(rows):
    only = [r for r in rows if r["method"] in ("generic", "supervised")]
    assert "needs the methods paper and paper-no-filter" in table1(only)


def test_one_seed_prints_no_spread():
    rows = [make_row("CS-1", 0, "paper", 12.34), make_row("CS-1", 0, "paper-no-filter", 10.0)]
    assert "| CS-1 | 10.0 | 12.3 | +2.3 |" in table1(rows)


def test_methods_and_generations_tables(rows):
    text = methods_table(rows)
    assert text.splitlines()[0] == "| dataset | supervised | generic | paper-no-filter | paper |"
    assert "| LR-1 | 70.0 ± 0.0 | 20.5 ± 0.7 | 45.0 ± 7.1 | 49.0 ± 4.2 |" in text
    gens = generations_table(rows, "paper")
    assert gens.splitlines()[0] == "| dataset (paper) | gen 1 | gen 2 | gen 3 |"
    assert "| COR-2 | 20.5 ± 0.7 | 0.0 ± 0.0 | 29.0 ± 1.4 |" in gens


def test_rows_written_under_the_old_method_names_make_the_same_tables(rows):
    old = [{**r, "method": OLD.get(r["method"], r["method"])} for r in rows]
    assert any(r["method"] == "proposed" for r in old)
    assert table1(old) == table1(rows)
    assert methods_table(old) == methods_table(rows)
    assert generations_table(old, "proposed") == generations_table(rows, "paper")


def test_fmt():
    assert fmt([]) == "—"
    assert fmt([1.0]) == "1.0"
    assert fmt([1.0, 3.0], sign=True) == "+2.0 ± 1.4"


def test_write_rows_csv_and_json(rows, tmp_path):
    js, cs = write_rows(rows, tmp_path, {"preset": "tiny"})
    data = json.loads(js.read_text())
    assert data["meta"] == {"preset": "tiny"} and data["rows"] == rows
    with open(cs) as fh:
        read = list(csv.DictReader(fh))
    assert list(read[0]) == list(FIELDS) and len(read) == len(rows)
    assert read[0]["generation"] == "2" and read[-1]["generation"] == ""  # supervised: no generation
