"""What each ``lcd`` command does, given its parsed flags: one function per command, its exit status.

The parser and the error contract are :mod:`agents.cli`'s. A bad flag value
found here raises :class:`UsageError` (exit status 2); any other expected
failure raises what it raises (a ``ValueError``, ``OSError`` ...: exit status 1).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from lcd.sim.config import WORKSPACE_KINDS, check_workspace_kind


class UsageError(Exception):
    """A bad flag value: exit status 2."""


def flag_value(flag: str | None, parse: Any, *args: Any) -> Any:
    """``parse(*args)``, its ``ValueError`` turned into a :class:`UsageError` naming ``flag`` (None: it names it)."""
    try:
        return parse(*args)
    except ValueError as exc:
        raise UsageError(f"{flag}: {exc}" if flag else str(exc)) from None


def check_agent(flag: str, spec: str) -> None:
    """:class:`UsageError` unless ``spec`` names a saved model (an existing path) or a baseline with a valid parameter."""
    if Path(spec).exists():
        return
    import gymnasium as gym

    from agents.baselines import make_baseline

    flag_value(flag, make_baseline, spec, gym.Env())  # a stand-in env: the oracles only keep it


def cmd_sim(args: argparse.Namespace) -> int:
    from lcd.sim.export import export_workspace
    from lcd.sim.simulator import Workspace

    kinds = (
        list(WORKSPACE_KINDS)
        if args.workspace == "all"
        else [flag_value("--workspace", check_workspace_kind, args.workspace)]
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


def cmd_generic(args: argparse.Namespace) -> int:
    from lcd.experiments.datasets import parse_datasets
    from lcd.experiments.generic_vs_classical import run, table
    from lcd.experiments.paper import parse_seeds

    datasets = flag_value("--datasets", parse_datasets, args.datasets)
    seeds = flag_value("--seeds", parse_seeds, args.seeds)
    rows = run(args.preset, seeds, datasets, cache_dir=args.cache, out_dir=args.out, progress=not args.quiet)
    print(table(rows))
    print(f"results: {Path(args.out) / 'results.csv'}")
    return 0


def cmd_paper(args: argparse.Namespace) -> int:
    from lcd.experiments.datasets import parse_datasets
    from lcd.experiments.paper import parse_methods, parse_seeds, run_paper
    from lcd.experiments.supervised import SupervisedConfig
    from lcd.lifelong import lifelong_config, renamed_note

    cfg = lifelong_config(args.preset)
    datasets = flag_value("--datasets", parse_datasets, args.datasets)
    seeds = flag_value("--seeds", parse_seeds, args.seeds)
    methods = flag_value("--methods", parse_methods, args.methods)
    if note := renamed_note(m.strip() for m in args.methods.split(",")):
        print(f"lcd paper: --methods: {note}", file=sys.stderr)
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


def cmd_machine(args: argparse.Namespace) -> int:
    """``lcd machine``: this machine as records name it (:func:`lcd.machine.machine`), with its short id."""
    from lcd.machine import AVX2_KERNELS, machine, machine_id

    print(json.dumps({"id": machine_id(), **machine()}, indent=1))
    if machine()["kernels"] != "AVX2" and machine()["cpu"].endswith("avx512f)"):
        pins = " ".join(f"{k}={v}" for k, v in AVX2_KERNELS.items())
        print(f"torch runs its AVX-512 kernels here; the AVX2 kernels of the benchmark's records (the Makefile "
              f"sets them): export {pins}", file=sys.stderr)  # fmt: skip
    return 0


def cmd_kb(args: argparse.Namespace) -> int:
    from lcd.kb import info, verify

    if args.kb_command == "info":
        print(info(args.dir))
        return 0
    report = verify(args.dir, decode=args.decode)
    print(report)
    return 0 if report.ok else 1


def agent_for_run(spec: str, env: Any, seed: int) -> Any:
    """``lcd run``'s agent: a baseline by name, the fold of a set that held ``seed`` out, or a saved model.

    A single saved model on one of its own training seeds runs, with a warning.
    """
    if not Path(spec).exists():
        from agents.baselines import make_baseline

        return make_baseline(spec, env)
    from agents.common.loading import load_learned
    from agents.common.sidecar import check_held_out, fold_models
    from agents.evaluation.load import load_agent

    if fold_models(spec) is not None:  # a cross-fitted set: the fold that held the seed out
        return load_agent(spec, env, seed=seed)
    agent = load_learned(spec, env)
    try:
        check_held_out(agent.meta, seed)
    except ValueError as exc:
        print(f"lcd run: warning: {exc}", file=sys.stderr)
    return agent


def cmd_run(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import lcd_env  # noqa: F401  (registers the ids)
    from agents.evaluation.backends import quiet_v0_notice
    from agents.evaluation.episode import episode_table, run_episode

    env_id = registered_id(args.preset, args.protocol)
    quiet_v0_notice()
    if args.workspace != "random":
        flag_value("--workspace", check_workspace_kind, args.workspace)
    check_agent("--agent", args.agent)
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
        ep = run_episode(env, agent_for_run(args.agent, env, args.seed), args.seed)
    finally:
        env.close()
    print(episode_table(ep))
    if args.json is not None:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(ep.to_json(), indent=1))
        print(f"episode: {args.json}")
    return 0


def json_object(text: str, flag: str) -> dict[str, Any]:
    """``text`` parsed as a JSON object, or a :class:`UsageError` naming ``flag``."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{flag} must be a JSON object, got {text!r} ({exc})") from None
    if not isinstance(value, dict):
        raise UsageError(f"{flag} must be a JSON object, got {text!r}")
    return value


def registered_id(preset: str, protocol: str) -> str:
    """The registered id of ``protocol`` ("v0": the paper's, "v1"/"v2": the lifelong benchmark's) at ``preset``."""
    version = protocol[1:]
    return f"LCD-Tiny-v{version}" if preset == "tiny" else f"LCD-v{version}"


def cmd_compare(args: argparse.Namespace) -> int:
    from agents.evaluation.backends import Backend
    from agents.evaluation.compare import EpisodeSpec, run_specs, summarise, write_outputs
    from lcd.experiments.datasets import parse_datasets
    from lcd.experiments.paper import parse_seeds
    from lcd.sim.config import WORKSPACE_CODES

    # a saved model's path in one spelling ("./m/", "m"): one agent, one records folder
    names = [x.strip() for x in args.agents.split(",") if x.strip()]
    agents = [os.path.normpath(a) if Path(a).exists() else a for a in names]
    if not agents:
        raise UsageError("--agents needs at least one agent")
    if len(set(agents)) < len(agents):
        twice = sorted({a for a in agents if agents.count(a) > 1})
        raise UsageError(f"--agents names {', '.join(twice)} more than once")
    for name in agents:
        check_agent("--agents", name)
    if args.control is not None and (args.control not in agents or args.control == "paper"):
        raise UsageError(
            f"--control {args.control!r} must be one of --agents other than paper: {', '.join(agents)}"
        )
    if args.control is not None and "paper" not in agents:
        raise UsageError("--control needs paper in --agents: the gap is the control's over paper")
    datasets = [
        f"{WORKSPACE_CODES[k]}-{g}" for k, g in flag_value("--datasets", parse_datasets, args.datasets)
    ]
    seeds = flag_value("--seeds", parse_seeds, args.seeds)
    specs = [EpisodeSpec(a, d, s) for d in datasets for s in seeds for a in agents]
    env_kwargs: dict[str, Any] = {"id": registered_id(args.preset, args.protocol), "cache_dir": args.cache}
    rounds = args.rounds if args.rounds is not None else (1 if args.protocol == "v0" else None)
    if rounds is not None:  # v0: the paper's one drive; v1, v2: the id's own (5) unless given
        env_kwargs["rounds"] = rounds
    if args.preset == "paper":
        env_kwargs["preset"] = "paper"
    if args.lifelong is not None:
        from lcd.lifelong import lifelong_config

        overrides = json_object(args.lifelong, "--lifelong")
        flag_value("--lifelong", lambda: lifelong_config(args.preset, **overrides))  # unknown settings: usage
        env_kwargs["lifelong"] = overrides
    if args.warm_only:
        from agents.evaluation.backends import warm_generation1

        n = warm_generation1(
            [(s.agent, s.dataset, s.seed) for s in specs], env_kwargs, progress=not args.quiet
        )
        print(f"generation 1 of {n} room(s) in {args.cache}; no episode run (--warm-only)")
        return 0
    out = Path(args.out)
    backend = flag_value("--backend", Backend, args.backend, args.workers, args.episode_threads, args.address)
    records = run_specs(specs, out, env_kwargs, progress=not args.quiet, backend=backend)
    summary = summarise(records, reference="paper", score=args.score, control=args.control)
    files = write_outputs(records, summary, out)
    print(Path(files["table"]).read_text())
    print(f"episodes: {files['episodes_csv']}; plot: {files['bars']}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from agents.trainers import args_from_namespace, train

    result = train(flag_value(None, args_from_namespace, args))
    episodes = f"; {len(result.episode_returns)} training episodes" if result.episode_returns else ""
    print(f"model: {result.model}; sidecar: {result.sidecar}{episodes}")
    return 0
