"""The ``lcd`` command line: its parser, and the exit status and one error line of every command.

Exit status: 0 done; 1 a runtime failure (a missing, unreadable or damaged
file, a full disk, a refused model, a training that diverged, a missing
optional package); 2 a usage error (argparse's: an unknown option, a value of
the wrong type; and a flag value a command refuses); 130 interrupted
(Ctrl-C), after one line saying what was saved. An expected failure prints
one line, ``lcd COMMAND: error: ...`` naming the file or value and the
problem, and no traceback. What each command does is in :mod:`agents.commands`.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import cast

from agents import commands
from agents.commands import UsageError
from agents.common.flags import EXPECTED_FAILURES, one_line
from lcd.sim.config import PRESETS, WORKSPACE_KINDS

EXIT_FAILURE, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130
PRESET_HELP = "tiny (tests), quick (CPU experiments) or paper (the paper's resolution and budgets)"
PROTOCOL_CHOICES = (
    "v0",
    "v1",
    "v2",
)  # lcd.lifelong.config.PROTOCOL_OVERRIDES' keys (a test keeps them equal)
PROTOCOL_HELP = "v0: the paper's (LCD-v0); v1: the lifelong benchmark (LCD-v1); v2: its revision (LCD-v2)"


class _TrainParser(argparse.ArgumentParser):
    """``lcd train``'s parser: one flag per field of the trainers' ``Args``, added when it first parses.

    Building them needs torch and stable-baselines3 (about 2 s to import),
    which no other command should pay for.
    """

    def parse_known_args(self, args=None, namespace=None):
        if not any(a.dest == "agent" for a in self._actions):
            from agents.trainers import add_train_arguments

            add_train_arguments(self)
        return super().parse_known_args(args, namespace)


def _version() -> str:
    """The installed distribution's version (``pyproject.toml``), or "unknown" when run from an uninstalled tree."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lcd")
    except PackageNotFoundError:
        return "unknown"


def _global_args(parser: argparse.ArgumentParser) -> None:
    """The options before the command: version, threads, device."""
    parser.add_argument("--version", action="version", version=f"lcd {_version()}")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch CPU threads (default: torch's choice; results are bit-identical only for "
                        "the same count)")  # fmt: skip
    parser.add_argument("--gen1-threads", type=int, default=None,
                        help="torch threads of every generation-1 training (default: $LCD_GEN1_THREADS or 2, "
                        "whatever --threads says; part of the cache key)")  # fmt: skip
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), default=None,
                        help="torch device of the detector (default auto: CUDA when available; sets "
                        "$LCD_DEVICE for workers)")  # fmt: skip


def _experiment_args(p: argparse.ArgumentParser, seeds: str, out: str, out_help: str) -> None:
    """The options every experiment command shares."""
    p.add_argument("--preset", default="quick", choices=PRESETS, help=PRESET_HELP)
    p.add_argument("--datasets", default="all", help="'all' or a list like LR-1,COR-2")
    p.add_argument(
        "--seeds", default=seeds, help="comma-separated seeds (each decides the rooms and the training)"
    )
    p.add_argument("--cache", default="runs/cache", help="generation-1 detector cache directory")
    p.add_argument("--out", default=out, help=out_help)
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def _add_sim(sub: argparse._SubParsersAction) -> None:
    sim = sub.add_parser("sim", help="render a simulated workspace as a folder dataset with a contact sheet")
    sim.add_argument("--workspace", default="living_room",
                     help=f"one of {', '.join(WORKSPACE_KINDS)} (or CS, CR, LR, COR), or 'all'")  # fmt: skip
    sim.add_argument(
        "--seed", type=int, default=0, help="decides the room, placements, lighting and pose errors"
    )
    sim.add_argument("--preset", default="quick", choices=PRESETS, help=PRESET_HELP)
    sim.add_argument("--out", required=True, help="output folder (one sub-folder per workspace with 'all')")
    sim.add_argument("--extra-rounds", type=int, default=0, help="further live rounds for long lifelong runs")
    sim.add_argument("--extra-groups", default="mixed", choices=("1", "2", "mixed", "alternate"),
                     help="object groups of the extra rounds")  # fmt: skip
    sim.add_argument("--sheet-frames", type=int, default=6, help="frames on the contact sheet")
    sim.add_argument("--overwrite", action="store_true", help="replace an existing dataset folder")
    sim.add_argument("--quiet", action="store_true", help="no progress bars")
    sim.set_defaults(func=commands.cmd_sim)


def _add_kb(sub: argparse._SubParsersAction) -> None:
    kb = sub.add_parser("kb", help="inspect a knowledge base: 'info' summarises it, 'verify' checks it")
    kb_sub = kb.add_subparsers(dest="kb_command", required=True)
    kb_info = kb_sub.add_parser("info", help="generations, entries per kind / source, sizes on disk")
    kb_info.add_argument("dir", help="the knowledge base's folder")
    kb_verify = kb_sub.add_parser("verify", help="check hashes, rows, integrity (exit 0 ok, 1 not)")
    kb_verify.add_argument("dir", help="the knowledge base's folder")
    kb_verify.add_argument("--decode", action="store_true", help="also decode every PNG (slower)")
    kb.set_defaults(func=commands.cmd_kb)


def _add_machine(sub: argparse._SubParsersAction) -> None:
    mac = sub.add_parser(
        "machine", help="what results' bits depend on here: CPU, torch's kernels, library releases"
    )
    mac.set_defaults(func=commands.cmd_machine)


def _add_experiments(sub: argparse._SubParsersAction) -> None:
    gen = sub.add_parser(
        "generic", help="generic detector (generation 1) vs the classical baseline on the 8 datasets"
    )
    _experiment_args(
        gen, seeds="0", out="runs/generic", out_help="where results.json, results.csv, table.md go"
    )
    gen.set_defaults(func=commands.cmd_generic)
    pap = sub.add_parser(
        "paper", help="the paper's experiments: supervised, generic, the paper's policy with / without filter"
    )
    _experiment_args(
        pap, seeds="0,1,2", out="runs/paper", out_help="run directories, results, table1.md, figures"
    )
    pap.add_argument("--methods", default="all",
                     help="'all' or a list of supervised,generic,paper,paper-no-filter (the last two were "
                     "called proposed, proposed_no_filter: still accepted)")  # fmt: skip
    pap.add_argument("--generations", type=int, default=1, help="adaptation generations (the paper: 1)")
    pap.add_argument("--extra-groups", default="retrain", choices=("retrain", "mixed", "alternate"),
                     help="object groups of the extra drives (with --generations > 1); 'retrain' keeps the "
                     "test group unseen")  # fmt: skip
    pap.add_argument(
        "--supervised", default="decoder", choices=("decoder", "scratch"), help="supervised recipe"
    )
    pap.add_argument("--figure-frames", type=int, default=4, help="test frames in figure4.png (0: none)")
    pap.set_defaults(func=commands.cmd_paper)


def _add_run(sub: argparse._SubParsersAction) -> None:
    run = sub.add_parser("run", help="one episode of the LCD env with one agent, as a per-drive table")
    run.add_argument("--agent", default="paper", help="paper, paper-no-filter, generic-only, random[:p], "
                     "confidence[:portion], oracle, or the path of a model saved by `lcd train`")  # fmt: skip
    run.add_argument(
        "--workspace", default="living_room", help=f"one of {', '.join(WORKSPACE_KINDS)}, or 'random'"
    )
    run.add_argument(
        "--test-group", default="random", choices=("1", "2", "random"), help="held-out object group"
    )
    run.add_argument(
        "--seed", type=int, default=0, help="episode seed (the room, the placements, the training)"
    )
    run.add_argument("--preset", default="quick", choices=PRESETS, help=PRESET_HELP)
    run.add_argument("--rounds", type=int, default=None, help="drives learnt from (default: the env's)")
    run.add_argument("--protocol", default="v0", choices=PROTOCOL_CHOICES, help=PROTOCOL_HELP)
    run.add_argument("--cache", default="runs/cache", help="generation-1 detector cache directory")
    run.add_argument("--run-dir", default=None, help="keep the episode's run directory here")
    run.add_argument("--json", default=None, help="also write the episode as JSON")
    run.set_defaults(func=commands.cmd_run)


def _add_train(sub: argparse._SubParsersAction) -> None:
    train = sub.add_parser(
        "train", help="train a learned agent (PPO, MaskablePPO, REINFORCE): OUT/model.zip or .pt + model.json"
    )
    train.__class__ = _TrainParser  # its flags come with the trainers, imported only when `lcd train` runs
    train.set_defaults(func=commands.cmd_train)


def _add_compare(sub: argparse._SubParsersAction) -> None:
    cmp_ = sub.add_parser(
        "compare", help="agents x datasets x seeds on the LCD env: test F table, paired test, plot"
    )
    _experiment_args(
        cmp_, seeds="0,1,2", out="runs/compare", out_help="episodes/, episodes.csv, table.md, bars.png"
    )
    cmp_.add_argument("--agents", default="paper,paper-no-filter,generic-only,random,confidence,oracle",
                      help="comma-separated agent names")  # fmt: skip
    cmp_.add_argument("--rounds", type=int, default=None,
                      help="drives learnt from per episode (default: 1 at v0, the paper's; 5 at v1 and v2)")  # fmt: skip
    cmp_.add_argument("--protocol", default="v0", choices=PROTOCOL_CHOICES, help=PROTOCOL_HELP)
    cmp_.add_argument("--lifelong", default=None, metavar="JSON",
                      help='LifelongConfig overrides for every episode, e.g. \'{"retrain_iterations": 60}\'')  # fmt: skip
    cmp_.add_argument("--backend", default="inprocess", choices=("inprocess", "pool", "ray"),
                      help="where episodes run: this process, a local process pool, or Ray")  # fmt: skip
    cmp_.add_argument("--workers", type=int, default=1, help="pool processes / concurrent Ray tasks")
    cmp_.add_argument("--episode-threads", type=int, default=1,
                      help="torch threads of each episode (the numbers depend on it, not on the backend)")  # fmt: skip
    cmp_.add_argument("--address", default=None, help="Ray cluster to join (default: start one locally)")
    cmp_.add_argument("--score", default=None, choices=("f_score", "average_precision"),
                      help="the test score of the table and the paired tests (default: f_score at v0, the "
                      "paper's; average_precision at v1 and v2, the benchmark's primary); the other is reported beside")  # fmt: skip
    cmp_.add_argument("--control", default=None, metavar="NAME",
                      help="an agent of --agents (e.g. oracle-touch): add the share of its gap over paper "
                      "that each learned agent closes, with a paired bootstrap 95 %% interval")  # fmt: skip
    cmp_.add_argument("--warm-only", action="store_true",
                      help="train (or find) the generation-1 detector of every room of the grid in --cache, "
                      "one room at a time, and stop: run no episode (e.g. two processes on other rooms)")  # fmt: skip
    cmp_.set_defaults(func=commands.cmd_compare)


def build_parser() -> argparse.ArgumentParser:
    """``lcd``'s parser: the global options, then one sub-parser per command."""
    parser = argparse.ArgumentParser(prog="lcd", description="Lifelong change detection.")
    _global_args(parser)
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_add_sim, _add_kb, _add_experiments, _add_run, _add_train, _add_compare, _add_machine):
        add(sub)
    return parser


def _saved(args: argparse.Namespace) -> str:
    """What an interrupted command leaves, for its last line."""
    out = getattr(args, "out", None)
    cache = getattr(args, "cache", None)
    if args.command == "compare":
        where = Path(cast(str, out)) / "episodes"  # compare's --out has a default
        return f"the episodes finished so far are saved in {where}; the same command resumes from them"
    if args.command == "paper":
        return f"the runs finished so far are kept in {out}; the same command resumes from them"
    if args.command == "train":
        where = Path(out or f"runs/agents/{args.agent}") / "checkpoints"
        return f"the checkpoints written so far are in {where}; no model was saved"
    if args.command == "sim":
        return f"{out} is incomplete: rerun with --overwrite"
    if args.command in ("kb", "machine"):
        return "nothing was changed"
    return f"generation-1 detectors trained so far are cached in {cache}"


def _usage(text: str) -> int:
    print(f"lcd: error: {text}", file=sys.stderr)
    return EXIT_USAGE


def _global_flags(args: argparse.Namespace) -> int:
    """Apply --threads, --gen1-threads, --device, --quiet; 0, or the usage error's exit status."""
    if args.threads is not None:
        if args.threads < 1:
            return _usage(f"--threads must be >= 1, got {args.threads}")
        import torch

        torch.set_num_threads(args.threads)
    if args.gen1_threads is not None:
        if args.gen1_threads < 1:
            return _usage(f"--gen1-threads must be >= 1, got {args.gen1_threads}")
        # read by lcd.detect.generic, inherited by workers
        os.environ["LCD_GEN1_THREADS"] = str(args.gen1_threads)
    if args.device is not None:
        from lcd.device import DEVICE_ENV, get_device

        os.environ[DEVICE_ENV] = args.device
        try:
            get_device()
        except ValueError as exc:
            return _usage(f"--device: {exc}")
    if getattr(args, "quiet", False):
        os.environ["LCD_PROGRESS"] = "0"  # generation-1 progress lines, here and in workers
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run ``lcd`` with ``argv``; the exit status (module docstring). Argparse's own usage errors exit 2."""
    args = build_parser().parse_args(argv)
    rc = _global_flags(args)
    if rc:
        return rc
    try:
        return int(args.func(args))
    except UsageError as exc:
        print(f"lcd {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except EXPECTED_FAILURES as exc:  # bad files, full disks, divergence, a missing extra
        print(f"lcd {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print(f"lcd {args.command}: interrupted; {_saved(args)}", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
