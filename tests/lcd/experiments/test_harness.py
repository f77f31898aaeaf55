"""The experiment harness: one record per unit, written as it finishes, read back and checked on resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lcd.experiments.harness import InProcess, ProcessPool, RecordStore, differing_keys


def square(n: int) -> dict[str, int]:
    """A unit's work (module level: a process pool pickles it by name)."""
    return {"n": n, "square": n * n}


def store(root: Path, **kwargs) -> RecordStore[int]:
    return RecordStore(lambda n: root / "records" / f"unit{n}.json", **kwargs)


def test_a_second_run_reads_the_finished_units_back_and_runs_only_the_rest(tmp_path):
    ran: list[int] = []

    def work(n: int) -> dict[str, int]:
        ran.append(n)
        return square(n)

    s = store(tmp_path)
    first = dict(s.run([1, 2], work))
    assert ran == [1, 2] and first == {1: square(1), 2: square(2)}
    assert json.loads((tmp_path / "records" / "unit2.json").read_text()) == square(2)
    stamp = (tmp_path / "records" / "unit1.json").stat().st_mtime_ns
    done, todo = s.split([1, 2, 3])
    assert done == first and todo == [3]
    assert dict(s.run(todo, work)) == {3: square(3)} and ran == [1, 2, 3]
    assert (tmp_path / "records" / "unit1.json").stat().st_mtime_ns == stamp  # read, not rewritten
    assert s.split([1, 2, 3]) == ({n: square(n) for n in (1, 2, 3)}, [])


def test_a_record_under_an_older_name_counts_as_the_units(tmp_path):
    s = store(tmp_path, aliases=lambda n: [tmp_path / "records" / f"old{n}.json"])
    (tmp_path / "records").mkdir()
    (tmp_path / "records" / "old1.json").write_text(json.dumps(square(1)))
    assert s.find(1) == tmp_path / "records" / "old1.json" and s.find(2) is None
    assert s.split([1, 2]) == ({1: square(1)}, [2])


@pytest.mark.parametrize("text", ['{"n": ', "[1, 2]", "\udcff"])
def test_an_unreadable_record_is_refused_by_name(tmp_path, text):
    s = store(tmp_path, noun="episode")
    path = tmp_path / "records" / "unit7.json"
    path.parent.mkdir()
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    with pytest.raises(
        ValueError, match=r"unit7\.json: not a readable episode record \(.*\); delete it to rerun"
    ):
        s.split([7])


def test_a_record_made_under_other_settings_is_refused_naming_the_keys_that_differ(tmp_path):
    settings = {"preset": "tiny", "rounds": (1, 2)}
    s = store(tmp_path, identity=lambda n: settings, hint="use a new --out")
    (rec,) = [r for _, r in s.run([1], square)]
    assert rec == {**square(1), "identity": {"preset": "tiny", "rounds": [1, 2]}}  # stamped last, JSON-native
    assert s.split([1]) == ({1: rec}, [])  # the same settings: read back
    settings["preset"] = "quick"
    with pytest.raises(
        ValueError,
        match=r"unit1\.json: this unit was recorded under other settings "
        r"\(preset: recorded 'tiny', now 'quick'\); use a new --out",
    ):
        s.split([1])
    bare = tmp_path / "records" / "unit2.json"
    bare.write_text(json.dumps(square(2)))  # a record without an identity
    with pytest.raises(ValueError, match=r"unit2\.json: .*preset: recorded None"):
        s.split([2])
    lenient = store(tmp_path, identity=lambda n: settings, require=False)
    assert lenient.split([2]) == ({2: square(2)}, [])  # read as it is: the caller may warn
    assert differing_keys({"a": 1, "b": 2}, {"a": 1, "c": 3}) == ["b", "c"]
    (tmp_path / "records" / "unit3.json").write_text(json.dumps({**square(3), "identity": [1]}))
    with pytest.raises(
        ValueError, match=r"unit3\.json: not a readable unit record \('identity' is not a JSON"
    ):
        s.split([3])


@pytest.mark.parametrize("start_method", ["spawn", "forkserver"])
def test_the_process_pool_gives_the_in_process_records(tmp_path, start_method):
    units = [3, 1, 4, 5]
    inprocess = dict(InProcess()(square, units))
    pooled = dict(store(tmp_path).run(units, square, ProcessPool(2, start_method)))
    assert pooled == inprocess and list(inprocess) == units
    assert {n: json.loads((tmp_path / "records" / f"unit{n}.json").read_text()) for n in units} == inprocess
