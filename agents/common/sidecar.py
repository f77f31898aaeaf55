"""The learned agents' names and the JSON sidecar written next to every saved model.

A training run writes ``OUT/model.zip`` (stable-baselines3) or ``OUT/model.pt``
(a scorer's ``state_dict``) and ``OUT/model.json``, the sidecar: the agent
name, the exact command, the env id and kwargs, the episode seeds it trained
on (``train_seeds``: the env's ``seed_pool``) and evaluated on, the git commit
the run started from (``commit``, :func:`code_commit`; ``commit_at_save`` too when HEAD
moved while it trained), the identity of
every training room's generation-1 detector (``gen1_sha256``, by
``"<seed>/<workspace kind>"``; null on the toy), timesteps and library
versions. A sidecar names no Python module: a model is loaded by its
agent name (:mod:`agents.common.loading`). A folder of such runs is a
cross-fitted set of folds (:func:`fold_models`, :func:`model_for_seed`);
:func:`check_held_out` is how a comparison refuses a model's training seeds.

The held-out rule: on an LCD env a model is evaluated only when its sidecar
names the LCD id and the episode seeds it trained on, and never on those
seeds (a model trained on the toy env is refused there, since it names none).
"""

from __future__ import annotations

import json
import platform
import subprocess
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from lcd.atomic import write_text_atomic
from lcd.machine import machine

SIDECAR_FORMAT = "lcd.agent/1"
TOY_ID = "toy"  # agents.common.toy.ToyAdmissionEnv, not a registered id
LEARNED = {  # agent name -> (algorithm, policy)
    "ppo-set": ("PPO", "set"),
    "ppo-attn": ("PPO", "attention"),
    "ppo-mlp": ("PPO", "mlp"),
    "maskable-ppo-set": ("MaskablePPO", "set"),
    "maskable-ppo-mlp": ("MaskablePPO", "mlp"),
    "reinforce": ("REINFORCE", "scorer"),
    "dvrl": ("DVRL", "scorer"),  # a value estimator over candidates, each drive a bandit (agents.dvrl)
    "imitation": ("BC", "scorer"),  # behaviour cloning of the oracle on the training rooms
}
VERSIONED = ("lcd", "numpy", "torch", "gymnasium", "stable-baselines3", "sb3-contrib")


def versions() -> dict[str, str]:
    """Python and the versions of the libraries a model depends on."""
    out = {"python": platform.python_version()}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def code_commit() -> str:
    """HEAD of the checkout this package runs from, with "+dirty" when lcd/, lcd_env/ or agents/ differ from it;
    "unknown" outside a git checkout (as the protocol's records, :mod:`lcd.experiments.protocol`)."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        )
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "lcd", "lcd_env", "agents"], cwd=root,
                               capture_output=True, text=True, check=True)  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


_CLOCK: list[float] = []  # (wall, CPU) seconds when the current training run started
_COMMIT: list[str] = []  # code_commit() when it started: the code the run loaded


def start_clock() -> None:
    """Mark the start of a training run: the sidecars it writes record the wall and CPU time since, and the
    commit the run started from (HEAD may move while it trains)."""
    _CLOCK[:] = [time.perf_counter(), time.process_time()]
    _COMMIT[:] = [code_commit()]


def credit_clock(wall: float, cpu: float) -> None:
    """Count ``wall`` and ``cpu`` seconds of earlier parts of this run (a resumed one) as spent before the start."""
    if _CLOCK:
        _CLOCK[0] -= wall
        _CLOCK[1] -= cpu


def _elapsed() -> dict[str, float]:
    if not _CLOCK:
        return {}
    # to the millisecond: a toy run's CPU time rounds to 0.0 at a tenth of a second
    return {"wall_seconds": round(time.perf_counter() - _CLOCK[0], 3),
            "cpu_seconds": round(time.process_time() - _CLOCK[1], 3)}  # fmt: skip


def write_sidecar(out: Path, record: dict[str, Any]) -> Path:
    """Write ``out/model.json``: ``record`` (:meth:`agents.common.args.CommonArgs.record`) plus format, the wall
    and CPU seconds since :func:`start_clock` (the process's CPU time, every thread), versions, the machine
    (:func:`lcd.machine.machine`: CPU, torch's kernels, numeric libraries; the weights' bits depend on it), the commit the
    run started from (``commit``; ``commit_at_save`` beside it when HEAD moved while it trained), time.

    Atomically (:func:`lcd.atomic.write_text_atomic`): a failed write leaves the sidecar that was there, or none,
    never a torn one, which the Makefile's learned-agents rules would take for a trained model."""
    now = code_commit()
    started = _COMMIT[0] if _COMMIT else now
    meta = {"format": SIDECAR_FORMAT, **record, **_elapsed(), "versions": versions(),
            "machine": machine(), "commit": started,
            **({"commit_at_save": now} if now != started else {}),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}  # fmt: skip
    path = out / "model.json"
    try:
        write_text_atomic(path, json.dumps(meta, indent=1))
    except OSError as exc:  # name model.json, not the temporary file beside it
        raise OSError(exc.errno, exc.strerror, str(path)) from exc
    return path


def read_sidecar(path: str | Path) -> tuple[dict[str, Any], Path]:
    """(sidecar, model file) from a run folder, its model file or its ``model.json``."""
    p = Path(path)
    side = p / "model.json" if p.is_dir() else p.with_suffix(".json")
    if not side.is_file():
        raise ValueError(f"{path}: no sidecar {side} (a learned agent is saved by `lcd train`)")
    try:
        meta = json.loads(side.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{side}: unreadable sidecar ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{side}: not an lcd agent sidecar (a JSON {type(meta).__name__}, not an object)")
    if meta.get("format") != SIDECAR_FORMAT or meta.get("agent") not in LEARNED:
        raise ValueError(
            f"{side}: not an lcd agent sidecar (format {meta.get('format')!r}, agent {meta.get('agent')!r})"
        )
    if not isinstance(meta.get("model_file"), str):
        raise ValueError(f"{side}: model_file must name the model file, got {meta.get('model_file')!r}")
    model = side.parent / meta["model_file"]
    if not model.is_file():
        raise ValueError(f"{side}: its model file {model} is missing")
    return meta, model


def fold_models(path: str | Path) -> list[Path] | None:
    """The model folders of a cross-fitted set, or None when ``path`` is not one.

    A cross-fitted set is a folder without ``model.json`` whose sub-folders
    each hold a model saved by ``lcd train`` (one per fold: trained on some
    episode seeds, held out on the others).
    """
    p = Path(path)
    if not p.is_dir() or (p / "model.json").exists():
        return None
    folds = sorted(d for d in p.iterdir() if (d / "model.json").is_file())
    if not folds:
        raise ValueError(
            f"{p}: neither a saved model (no model.json) nor a set of folds (no */model.json); "
            "a learned agent is saved by `lcd train`"
        )
    return folds


def model_for_seed(
    path: str | Path, seed: int, env_id: str | None = None, workspace: str | None = None
) -> Path:
    """The model to evaluate at episode seed ``seed`` (in workspace kind ``workspace``): ``path`` itself, or the
    one fold of a set that held the episode out.

    A fold holds an episode out when ``seed`` is not one of its training seeds
    (the seed decides the room). When several do (a set of leave-one-kind-out
    folds on fresh seeds), the one whose ``train_workspaces`` lack
    ``workspace`` is taken. ``ValueError`` when ``path`` is a single model that
    may not be evaluated there (:func:`check_held_out`, with ``env_id`` the
    env's id, None for an LCD env of unknown id), or a set in which no fold, or
    more than one, holds the episode out.
    """
    folds = fold_models(path)
    if folds is None:
        check_held_out(read_sidecar(path)[0], seed, env_id, path)
        return Path(path)
    metas = {f: read_sidecar(f)[0] for f in folds}
    for f, meta in metas.items():
        check_trained_for(meta, env_id, f / "model.json")
    free = [f for f in folds if seed not in (metas[f].get("train_seeds") or [])]
    if len(free) > 1 and workspace is not None:
        free = [f for f in free if workspace not in (metas[f].get("train_workspaces") or [])]
    if len(free) != 1:
        trained = {f.name: (metas[f].get("train_seeds"), metas[f].get("train_workspaces")) for f in folds}
        what = "no fold" if not free else f"{len(free)} folds ({', '.join(f.name for f in free)})"
        raise ValueError(
            f"{path}: {what} held out episode seed {seed}{f' in {workspace}' if workspace else ''}; a set needs "
            f"exactly one (train seeds, train workspaces: {trained})"
        )
    return free[0]


def check_trained_for(meta: dict[str, Any], env_id: str | None, where: str | Path | None = None) -> None:
    """``ValueError`` unless the sidecar ``meta`` can show what it trained on, for evaluation on ``env_id``.

    On the toy (``env_id`` :data:`TOY_ID`) anything goes. On an LCD env (any
    other id; None: an LCD env of unknown id) the sidecar must name the LCD id
    it trained on and its training episode seeds: without them no episode can
    be shown held out. A toy-trained model names neither.
    """
    if env_id == TOY_ID:
        return
    from lcd_env.registration import ENV_IDS

    on = env_id or "an LCD env"
    name = f"{where}: agent {meta.get('agent')}" if where else f"agent {meta.get('agent')}"
    trained_on, seeds = meta.get("env_id"), meta.get("train_seeds")
    if trained_on == TOY_ID:
        raise ValueError(
            f"{name} was trained on the toy env (`lcd train --env toy`), whose episodes are not LCD rooms: "
            f"it cannot be evaluated on {on}, where no episode can be shown held out from its training; "
            "train it with `lcd train --env lcd`"
        )
    if trained_on not in ENV_IDS:
        raise ValueError(
            f"{name}: its sidecar names env id {trained_on!r}, not one of {', '.join(ENV_IDS)}; "
            f"a model is evaluated on {on} only when it names the LCD id it trained on"
        )
    if not isinstance(seeds, list) or not seeds or not all(type(s) is int for s in seeds):
        raise ValueError(
            f"{name}: its sidecar names no training episode seeds (train_seeds {seeds!r}, want a list of ints); "
            f"without them it cannot be evaluated on {on} (no episode can be shown held out)"
        )


def check_held_out(
    meta: dict[str, Any], seed: int, env_id: str | None = None, where: str | Path | None = None
) -> None:
    """``ValueError`` unless the model may be evaluated at episode seed ``seed`` of ``env_id``.

    It must name what it trained on (:func:`check_trained_for`) and ``seed``
    must not be one of its training seeds (any workspace: the seed decides the room).
    """
    check_trained_for(meta, env_id, where)
    seeds = meta.get("train_seeds")
    if seeds is not None and seed in seeds:
        raise ValueError(
            f"agent {meta['agent']} trained on episode seeds {seeds}; evaluate it on other seeds, not {seed}"
        )
