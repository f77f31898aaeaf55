"""The ``lcd`` command line.

Exit status: 0 done; 1 a runtime failure (a missing, unreadable or damaged
file, a full disk, a refused model, a training that diverged); 2 a usage
error (an unknown option, a bad flag value); 130 interrupted (Ctrl-C), after
one line saying what was saved. An expected failure prints one line,
``lcd COMMAND: error: ...`` naming the file or value and the problem, and no
traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from lcd.sim.config import PRESETS, WORKSPACE_KINDS, check_workspace_kind

EXIT_FAILURE, EXIT_USAGE, EXIT_INTERRUPTED = 1, 2, 130


class UsageError(Exception):
    """A bad flag value: exit status 2."""


def _flag(flag: str | None, parse: Any, *args: Any) -> Any:
    """``parse(*args)``, its ``ValueError`` turned into a :class:`UsageError` naming ``flag`` (None: it names it)."""
    try:
        return parse(*args)
    except ValueError as exc:
        raise UsageError(f"{flag}: {exc}" if flag else str(exc)) from None


def _check_agent(flag: str, spec: str) -> None:
    """:class:`UsageError` unless ``spec`` names a saved model (an existing path) or a baseline with a valid parameter."""
    if Path(spec).exists():
        return
    import gymnasium as gym

    from agents.baselines import make_baseline

    _flag(flag, make_baseline, spec, gym.Env())  # a stand-in env: the oracles only keep it


def _cmd_sim(args: argparse.Namespace) -> int:
    from lcd.sim.export import export_workspace
    from lcd.sim.simulator import Workspace

    kinds = (
        list(WORKSPACE_KINDS)
        if args.workspace == "all"
        else [_flag("--workspace", check_workspace_kind, args.workspace)]
    )
    out = Path(args.out)
    for kind in kinds:
        t0 = time.perf_counter()
        root = out / kind if len(kinds) > 1 else out
        with Workspace(kind, seed=args.seed, preset=args.preset) as ws:
            export_workspace(
                ws,
                root,
                extra_rounds=args.extra_rounds,
                extra_groups=args.extra_groups,
                sheet_frames=args.sheet_frames,
                overwrite=args.overwrite,
                progress=not args.quiet,
            )
            n = len(ws.route)
        print(
            f"{ws.code}: wrote {root} ({n} frames per round, {time.perf_counter() - t0:.1f} s); "
            f"contact sheet: {root / 'contact_sheet.png'}"
        )
    return 0


def _cmd_generic(args: argparse.Namespace) -> int:
    from lcd.experiments.datasets import parse_datasets
    from lcd.experiments.generic_vs_classical import run, table
    from lcd.experiments.paper import parse_seeds

    datasets = _flag("--datasets", parse_datasets, args.datasets)
    seeds = _flag("--seeds", parse_seeds, args.seeds)
    rows = run(args.preset, seeds, datasets, cache_dir=args.cache, out_dir=args.out, progress=not args.quiet)
    print(table(rows))
    print(f"results: {Path(args.out) / 'results.csv'}")
    return 0


def _cmd_paper(args: argparse.Namespace) -> int:
    from lcd.experiments.datasets import parse_datasets
    from lcd.experiments.paper import parse_methods, parse_seeds, run_paper
    from lcd.experiments.supervised import SupervisedConfig
    from lcd.lifelong import lifelong_config

    cfg = lifelong_config(args.preset)
    datasets = _flag("--datasets", parse_datasets, args.datasets)
    seeds = _flag("--seeds", parse_seeds, args.seeds)
    methods = _flag("--methods", parse_methods, args.methods)
    out = run_paper(
        args.preset,
        datasets,
        seeds,
        args.out,
        cache_dir=args.cache,
        methods=methods,
        generations=args.generations,
        extra_groups=args.extra_groups,
        supervised=SupervisedConfig(mode=args.supervised, synthetic_pairs=cfg.synthetic_pairs),
        figure_frames=args.figure_frames,
        progress=not args.quiet,
    )
    print(out.table1)
    print("\n".join(f"{name}: {path}" for name, path in out.files.items()))
    return 0


def _cmd_kb(args: argparse.Namespace) -> int:
    from lcd.kb import info, verify

    if args.kb_command == "info":
        print(info(args.dir))
        return 0
    report = verify(args.dir, decode=args.decode)
    print(report)
    return 0 if report.ok else 1


def _cmd_run(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import lcd_env  # noqa: F401  (registers the ids)
    from agents.evaluation.backends import quiet_v0_notice
    from agents.baselines import make_baseline
    from agents.evaluation.episode import episode_table, run_episode

    env_id = _env_id(args.preset, args.protocol)
    quiet_v0_notice()
    if args.workspace != "random":
        _flag("--workspace", check_workspace_kind, args.workspace)
    _check_agent("--agent", args.agent)
    kwargs = {"workspace": args.workspace, "preset": args.preset, "cache_dir": args.cache}
    if args.test_group != "random":
        kwargs["test_group"] = int(args.test_group)
    else:
        kwargs["test_group"] = "random"
    if args.rounds is not None:
        kwargs["rounds"] = args.rounds
    if args.run_dir is not None:
        kwargs["run_dir"] = args.run_dir
    env = gym.make(env_id, **kwargs)
    try:
        if Path(args.agent).exists():  # a model saved by `lcd train`
            from agents.learned import check_held_out, fold_models, load_agent, load_learned

            if fold_models(args.agent) is not None:  # a cross-fitted set: the fold that held the seed out
                agent = load_agent(args.agent, env, seed=args.seed)
            else:
                agent = load_learned(args.agent, env)
                try:
                    check_held_out(agent.meta, args.seed)
                except ValueError as exc:
                    print(f"lcd run: warning: {exc}", file=sys.stderr)
        else:
            agent = make_baseline(args.agent, env)
        ep = run_episode(env, agent, args.seed)
    finally:
        env.close()
    print(episode_table(ep))
    if args.json is not None:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(ep.to_json(), indent=1))
        print(f"episode: {args.json}")
    return 0


def _json_object(text: str, flag: str) -> dict[str, Any]:
    """``text`` parsed as a JSON object, or a :class:`UsageError` naming ``flag``."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{flag} must be a JSON object, got {text!r} ({exc})") from None
    if not isinstance(value, dict):
        raise UsageError(f"{flag} must be a JSON object, got {text!r}")
    return value


def _env_id(preset: str, protocol: str) -> str:
    """The registered id of ``protocol`` ("v0": the paper's, "v1": the lifelong benchmark) at ``preset``."""
    version = protocol[1:]
    return f"LCD-Tiny-v{version}" if preset == "tiny" else f"LCD-v{version}"


def _cmd_compare(args: argparse.Namespace) -> int:
    from agents.evaluation.backends import Backend
    from agents.evaluation.compare import EpisodeSpec, run_specs, summarise, write_outputs
    from lcd.experiments.datasets import parse_datasets
    from lcd.experiments.paper import parse_seeds
    from lcd.sim.config import WORKSPACE_CODES

    agents = [a.strip() for a in args.agents.split(",") if a.strip()]
    if not agents:
        raise UsageError("--agents needs at least one agent")
    for name in agents:
        _check_agent("--agents", name)
    datasets = [f"{WORKSPACE_CODES[k]}-{g}" for k, g in _flag("--datasets", parse_datasets, args.datasets)]
    seeds = _flag("--seeds", parse_seeds, args.seeds)
    specs = [EpisodeSpec(a, d, s) for d in datasets for s in seeds for a in agents]
    env_kwargs: dict[str, Any] = {"id": _env_id(args.preset, args.protocol), "cache_dir": args.cache}
    rounds = args.rounds if args.rounds is not None else (1 if args.protocol == "v0" else None)
    if rounds is not None:  # v0: the paper's one drive; v1: the id's own (5) unless given
        env_kwargs["rounds"] = rounds
    if args.preset == "paper":
        env_kwargs["preset"] = "paper"
    if args.lifelong is not None:
        from lcd.lifelong import lifelong_config

        overrides = _json_object(args.lifelong, "--lifelong")
        _flag("--lifelong", lambda: lifelong_config(args.preset, **overrides))  # unknown settings: usage
        env_kwargs["lifelong"] = overrides
    out = Path(args.out)
    backend = _flag("--backend", Backend, args.backend, args.workers, args.episode_threads, args.address)
    records = run_specs(specs, out, env_kwargs, progress=not args.quiet, backend=backend)
    summary = summarise(records, reference="paper")
    files = write_outputs(records, summary, out)
    print(Path(files["table"]).read_text())
    print(f"episodes: {files['episodes_csv']}; plot: {files['bars']}")
    return 0


class _TrainParser(argparse.ArgumentParser):
    """``lcd train``'s parser: one flag per field of the trainers' ``Args``, added when it first parses.

    Building them needs torch and stable-baselines3 (about 2 s to import),
    which no other command should pay for.
    """

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[no-untyped-def,override]
        if not any(a.dest == "agent" for a in self._actions):
            from agents.training import add_train_arguments

            add_train_arguments(self)
        return super().parse_known_args(args, namespace)


def _cmd_train(args: argparse.Namespace) -> int:
    from agents.training import args_from_namespace, train

    result = train(_flag(None, args_from_namespace, args))
    episodes = f"; {len(result.episode_returns)} training episodes" if result.episode_returns else ""
    print(f"model: {result.model}; sidecar: {result.sidecar}{episodes}")
    return 0


def _experiment_args(p: argparse.ArgumentParser, seeds: str, out: str, out_help: str) -> None:
    """The options every experiment command shares."""
    p.add_argument("--preset", default="quick", choices=PRESETS)
    p.add_argument("--datasets", default="all", help="'all' or a list like LR-1,COR-2")
    p.add_argument(
        "--seeds", default=seeds, help="comma-separated seeds (each decides the rooms and the training)"
    )
    p.add_argument("--cache", default="runs/cache", help="generation-1 detector cache directory")
    p.add_argument("--out", default=out, help=out_help)
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def _version() -> str:
    """The installed distribution's version (``pyproject.toml``), or "unknown" when run from an uninstalled tree."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("lcd")
    except PackageNotFoundError:
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lcd", description="Lifelong change detection.")
    parser.add_argument("--version", action="version", version=f"lcd {_version()}")
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch CPU threads (default: torch's choice; results are bit-identical only for the same count)",
    )
    parser.add_argument(
        "--gen1-threads",
        type=int,
        default=None,
        help="torch threads of every generation-1 training (default: $LCD_GEN1_THREADS or 2, whatever "
        "--threads says; part of the cache key)",
    )
    parser.add_argument(
        "--device",
        choices=("auto", "cpu", "cuda"),
        default=None,
        help="torch device of the detector (default auto: CUDA when available; sets $LCD_DEVICE for workers)",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("sim", help="render a simulated workspace as a folder dataset with a contact sheet")
    sim.add_argument(
        "--workspace",
        default="living_room",
        help=f"one of {', '.join(WORKSPACE_KINDS)} (or CS, CR, LR, COR), or 'all'",
    )
    sim.add_argument(
        "--seed", type=int, default=0, help="decides the room, placements, lighting and pose errors"
    )
    sim.add_argument("--preset", default="quick", choices=PRESETS)
    sim.add_argument("--out", required=True, help="output folder (one sub-folder per workspace with 'all')")
    sim.add_argument("--extra-rounds", type=int, default=0, help="further live rounds for long lifelong runs")
    sim.add_argument("--extra-groups", default="mixed", choices=("1", "2", "mixed", "alternate"))
    sim.add_argument("--sheet-frames", type=int, default=6, help="frames on the contact sheet")
    sim.add_argument("--overwrite", action="store_true", help="replace an existing dataset folder")
    sim.add_argument("--quiet", action="store_true", help="no progress bars")
    sim.set_defaults(func=_cmd_sim)
    kb = sub.add_parser("kb", help="inspect a knowledge base: 'info' summarises it, 'verify' checks it")
    kb_sub = kb.add_subparsers(dest="kb_command", required=True)
    kb_info = kb_sub.add_parser("info", help="generations, entries per kind / source, sizes on disk")
    kb_info.add_argument("dir")
    kb_verify = kb_sub.add_parser("verify", help="check hashes, rows, integrity (exit 0 ok, 1 not)")
    kb_verify.add_argument("dir")
    kb_verify.add_argument("--decode", action="store_true", help="also decode every PNG (slower)")
    kb.set_defaults(func=_cmd_kb)

    gen = sub.add_parser(
        "generic", help="generic detector (generation 1) vs the classical baseline on the 8 datasets"
    )
    _experiment_args(
        gen, seeds="0", out="runs/generic", out_help="where results.json, results.csv, table.md go"
    )
    gen.set_defaults(func=_cmd_generic)

    pap = sub.add_parser(
        "paper", help="the paper's experiments: supervised, generic, proposed with / without filter"
    )
    _experiment_args(
        pap, seeds="0,1,2", out="runs/paper", out_help="run directories, results, table1.md, figures"
    )
    pap.add_argument(
        "--methods", default="all", help="'all' or a list of supervised,generic,proposed,proposed_no_filter"
    )
    pap.add_argument("--generations", type=int, default=1, help="adaptation generations (the paper: 1)")
    pap.add_argument(
        "--extra-groups", default="retrain", choices=("retrain", "mixed", "alternate"),
        help="object groups of the extra drives (with --generations > 1); 'retrain' keeps the test group unseen",
    )  # fmt: skip
    pap.add_argument(
        "--supervised", default="decoder", choices=("decoder", "scratch"), help="supervised recipe"
    )
    pap.add_argument("--figure-frames", type=int, default=4, help="test frames in figure4.png (0: none)")
    pap.set_defaults(func=_cmd_paper)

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
    run.add_argument("--preset", default="quick", choices=PRESETS)
    run.add_argument("--rounds", type=int, default=None, help="drives learnt from (default: the env's)")
    run.add_argument("--protocol", default="v0", choices=("v0", "v1"),
                     help="v0: the paper's (LCD-v0); v1: the lifelong benchmark (LCD-v1)")  # fmt: skip
    run.add_argument("--cache", default="runs/cache", help="generation-1 detector cache directory")
    run.add_argument("--run-dir", default=None, help="keep the episode's run directory here")
    run.add_argument("--json", default=None, help="also write the episode as JSON")
    run.set_defaults(func=_cmd_run)

    train = sub.add_parser(
        "train", help="train a learned agent (PPO, MaskablePPO, REINFORCE): OUT/model.zip or .pt + model.json"
    )
    train.__class__ = _TrainParser  # its flags come with the trainers, imported only when `lcd train` runs
    train.set_defaults(func=_cmd_train)

    cmp_ = sub.add_parser(
        "compare", help="agents x datasets x seeds on the LCD env: test F table, paired test, plot"
    )
    _experiment_args(
        cmp_, seeds="0,1,2", out="runs/compare", out_help="episodes/, episodes.csv, table.md, bars.png"
    )
    cmp_.add_argument("--agents", default="paper,paper-no-filter,generic-only,random,confidence,oracle",
                      help="comma-separated agent names")  # fmt: skip
    cmp_.add_argument("--rounds", type=int, default=None,
                      help="drives learnt from per episode (default: 1 at v0, the paper's; 5 at v1)")  # fmt: skip
    cmp_.add_argument("--protocol", default="v0", choices=("v0", "v1"),
                      help="v0: the paper's (LCD-v0); v1: the lifelong benchmark (LCD-v1)")  # fmt: skip
    cmp_.add_argument("--lifelong", default=None, metavar="JSON",
                      help='LifelongConfig overrides for every episode, e.g. \'{"retrain_iterations": 60}\'')  # fmt: skip
    cmp_.add_argument("--backend", default="inprocess", choices=("inprocess", "pool", "ray"),
                      help="where episodes run: this process, a local process pool, or Ray")  # fmt: skip
    cmp_.add_argument("--workers", type=int, default=1, help="pool processes / concurrent Ray tasks")
    cmp_.add_argument("--episode-threads", type=int, default=1,
                      help="torch threads of each episode (the numbers depend on it, not on the backend)")  # fmt: skip
    cmp_.add_argument("--address", default=None, help="Ray cluster to join (default: start one locally)")
    cmp_.set_defaults(func=_cmd_compare)
    return parser


def _saved(args: argparse.Namespace) -> str:
    """What an interrupted command leaves, for its last line."""
    out = getattr(args, "out", None)
    cache = getattr(args, "cache", None)
    if args.command == "compare":
        return f"the episodes finished so far are saved in {Path(out) / 'episodes'}; the same command resumes from them"
    if args.command == "paper":
        return f"the runs finished so far are kept in {out}; the same command resumes from them"
    if args.command == "train":
        where = Path(out or f"runs/agents/{args.agent}") / "checkpoints"
        return f"the checkpoints written so far are in {where}; no model was saved"
    if args.command == "sim":
        return f"{out} is incomplete: rerun with --overwrite"
    if args.command == "kb":
        return "nothing was changed"
    return f"generation-1 detectors trained so far are cached in {cache}"


def _one_line(exc: BaseException) -> str:
    """``exc`` as one line: an ``OSError`` as 'FILE: problem', any other error's message with its whitespace folded."""
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename is not None else ""
        text = f"{where}{exc.strerror}" + (f" (to {exc.filename2})" if exc.filename2 is not None else "")
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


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
        os.environ["LCD_GEN1_THREADS"] = str(args.gen1_threads)  # read by lcd.generic, inherited by workers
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
        print(f"lcd {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, RuntimeError, OSError, ArithmeticError) as exc:  # bad files, full disks, divergence
        print(f"lcd {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print(f"lcd {args.command}: interrupted; {_saved(args)}", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
