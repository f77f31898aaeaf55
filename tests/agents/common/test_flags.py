"""agents.common.flags: argparse generated from dataclass fields (types, help, defaults), and the trainers' mains."""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
from dataclasses import dataclass, field
from typing import Any

import pytest

from agents import imitation, ppo, reinforce
from agents.common import flags
from agents.common.args import CommonArgs
from agents.trainers import ARGS, add_train_arguments, args_from_namespace


@dataclass(frozen=True)
class Optionals:
    clip: float | None = None
    """an optional float"""
    steps: int | None = None
    """an optional int"""
    warm: bool | None = None
    """an optional switch"""
    seeds: tuple[int, ...] = (0, 1)
    """some seeds"""
    extra: dict[str, Any] = field(default_factory=dict)
    """a JSON object"""
    name: str = "x"
    rate: float = field(default=0.5, metadata={"help": "from the metadata"})
    """not this one"""


def parser_of(*classes: type, **kwargs: Any) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="t")
    flags.add_arguments(parser, classes, **kwargs)
    return parser


def test_each_field_type_becomes_a_typed_flag_and_optional_fields_parse():
    ns = parser_of(Optionals).parse_args(
        ["--clip", "0.25", "--steps", "3", "--warm", "--seeds", "2,5", "--extra", '{"a": 1}', "--rate", "2"]
    )
    assert (ns.clip, ns.steps, ns.warm, ns.seeds, ns.extra, ns.rate) == (0.25, 3, True, (2, 5), {"a": 1}, 2.0)
    assert parser_of(Optionals).parse_args(["--no-warm"]).warm is False
    values = flags.given(parser_of(Optionals).parse_args(["--steps", "4"]), (Optionals,))
    assert values == {"steps": 4}  # the flags left out keep the dataclass's defaults
    assert flags.build(Optionals, values) == Optionals(steps=4)


def test_help_comes_from_the_docstring_or_the_metadata_with_the_default():
    helps = {a.dest: a.help for a in parser_of(Optionals)._actions}
    assert helps["clip"] == "an optional float"
    assert helps["seeds"] == "some seeds (default 0,1)"
    assert helps["rate"] == "from the metadata (default 0.5)"
    assert helps["name"] == "(default x)"


@pytest.mark.parametrize(
    "argv, message",
    [(["--steps", "x"], "argument --steps: invalid int value: 'x'"),
     (["--seeds", "1,a"], "argument --seeds: expected comma-separated int values, got '1,a'"),
     (["--extra", "[1]"], "argument --extra: expected a JSON object, got '[1]'")],
)  # fmt: skip
def test_a_bad_value_is_argparses_usage_error(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        parser_of(Optionals).parse_args(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_a_type_without_a_parser_or_two_types_for_one_name_fail_when_the_parser_is_built():
    @dataclass(frozen=True)
    class Listed:
        names: list[str] = field(default_factory=list)

    @dataclass(frozen=True)
    class Other:
        steps: str = "3"

    with pytest.raises(
        TypeError, match=r"Listed.names: no command-line parser for a field of type list\[str\]"
    ):
        parser_of(Listed)
    with pytest.raises(
        TypeError, match="field 'steps' is int | None in Optionals but <class 'str'> in Other"
    ):
        parser_of(Optionals, Other)


def test_lcd_train_has_a_flag_with_help_for_every_field_of_every_trainer():
    parser = argparse.ArgumentParser()
    add_train_arguments(parser)
    actions = {a.dest: a for a in parser._actions if a.dest != "help"}
    assert set(actions) == {f.name for cls in ARGS for f in dataclasses.fields(cls)}
    undocumented = [d for d, a in actions.items() if not a.help or a.help.startswith("(default")]
    assert not undocumented, undocumented
    assert (
        actions["agent"].required and actions["rounds"].type is int and actions["lifelong"].metavar == "JSON"
    )


def test_lcd_train_picks_the_agents_trainer_and_refuses_the_flags_of_another():
    parser = argparse.ArgumentParser()
    add_train_arguments(parser)
    args = args_from_namespace(parser.parse_args(["--agent", "reinforce", "--samples-per-seed", "2"]))
    assert type(args) is reinforce.Args and args.samples_per_seed == 2 and args.out == "runs/agents/reinforce"
    assert type(args_from_namespace(parser.parse_args(["--agent", "maskable-ppo-set"]))) is ppo.Args
    with pytest.raises(ValueError, match="--epochs, --n-steps: not an option of agent reinforce"):
        args_from_namespace(parser.parse_args(["--agent", "reinforce", "--n-steps", "8", "--epochs", "2"]))
    assert issubclass(imitation.Args, CommonArgs)


def test_a_trainers_main_trains_and_exits_2_or_1_with_one_line(tmp_path, capsys):
    toy = ["--env", "toy", "--timesteps", "8", "--eval-freq", "0", "--checkpoint-freq", "0", "--max-candidates", "8",
           "--no-progress-bar", "--no-tensorboard", "--out", str(tmp_path / "rf")]  # fmt: skip
    assert reinforce.main(toy) == 0 and (tmp_path / "rf" / "model.pt").is_file()
    with pytest.raises(SystemExit) as exc:  # not a PPO agent: a usage error
        ppo.main(["--agent", "reinforce"])
    assert exc.value.code == 2 and "argument --agent: invalid choice: 'reinforce'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # refused by Args: a usage error too
        reinforce.main(["--samples-per-seed", "0"])
    assert exc.value.code == 2 and "samples_per_seed must be >= 1, got 0" in capsys.readouterr().err
    im = ["--env", "toy", "--no-progress-bar", "--no-tensorboard", "--out", str(tmp_path / "im")]
    assert imitation.main(im) == 1  # a runtime refusal: one line, exit 1
    assert capsys.readouterr().err == (
        "python -m agents.imitation: error: the imitation agent trains on an LCD env (it reads candidate_truth() "
        "of its rooms)\n"
    )


def test_python_m_runs_a_trainers_main():
    out = subprocess.run([sys.executable, "-m", "agents.imitation", "--help"], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert out.returncode == 0 and out.stdout.startswith("usage: python -m agents.imitation")
    assert "--target STR" in out.stdout and "Train a per-candidate admission scorer" in out.stdout
