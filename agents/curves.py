"""Learning curves of trained agents: validation return and test scores against environment steps.

``python -m agents.curves RUN_DIR [RUN_DIR ...] --out PNG`` reads each run's sidecar (``model.json``) and
training log, the newest TensorBoard event file under ``RUN_DIR/tb/<agent>_<n>/`` (the highest ``n``), or
``progress.csv`` there when the run wrote no event file (REINFORCE, DVRL and imitation write one beside it;
its rows without ``time/timesteps``, a REINFORCE evaluation's, are left out). A ``RUN_DIR`` without
``model.json`` whose sub-folders hold models is a set of folds (leave-one-kind-out, cross-fitted): one agent,
each fold a thin line, their mean the thick one. It writes ``PNG`` and ``curves.md`` beside it:

- **validation return**: ``charts/episode_return``, the episode's return, the sum of its rewards, which are
  the validation drives' F changes (points);
- **test score**: ``charts/test_f_score`` (solid) and ``charts/test_average_precision`` (dashed, LCD-v1) of
  the test drive at episode end (the toy env has no test drive: nothing there);

against environment steps, one colour per agent: the logged points faint, and their rolling mean over the
last ``--window`` (a tenth) of the run's steps. A logged point is the mean over the episodes that ended
between two of the logger's dumps: one episode for DVRL; for REINFORCE an update's ``--episodes-per-update``
rollouts (replays included, whole groups of ``--samples-per-seed``); for PPO a rollout's (``--n-steps``); and
those ended before an evaluation, which dumps the logger at its step.

Imitation has no curve against environment steps: it never acts while it trains. It resets each training
room and reads its first drive (with ``--rounds`` R, steps R - 1 drives with its target's action and never
ends the episode), so no episode return or test score exists, then fits. Its learning curve is the fit's, in
a third panel: the training loss per epoch (``train/loss``) and the held-out loss per epoch (the sidecar's
``held_out_loss``: the mean over fits that each leave one training seed out), the selected epoch marked. Its
row of the table counts the drives it observed as env steps. The PNG's corner holds the date, the commit
and the command (:func:`lcd.experiments.protocol_plots.caption_below`).
"""

from __future__ import annotations

import argparse
import csv
import datetime
import math
import shlex
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.common.sidecar import fold_models, read_sidecar

RETURN = "charts/episode_return"
TEST_F = "charts/test_f_score"
TEST_AP = "charts/test_average_precision"
STEP_COLUMNS = ("time/timesteps", "time/epochs")  # progress.csv: the column that is a row's step
Series = tuple[np.ndarray, np.ndarray]  # (steps, values)


@dataclass
class Run:
    """One trained model: its folder, sidecar and logged scalars (tag -> steps, values)."""

    folder: Path
    meta: dict[str, Any]
    scalars: dict[str, Series]

    @property
    def is_fit(self) -> bool:
        """Imitation: no env-step training loop (its log's steps are epochs)."""
        return self.meta.get("algorithm") == "BC"

    def env_steps(self) -> int:
        """Steps trained for: the last logged step (imitation: the drives it observed)."""
        if self.is_fit:
            return int(self.meta.get("drives", 0))
        return max((int(s[-1]) for s, _ in self.scalars.values() if len(s)), default=0)

    def episodes(self) -> int | None:
        """Training episodes (the sidecar's; imitation: its resets, drives / rounds)."""
        if self.is_fit:
            return math.ceil(
                int(self.meta.get("drives", 0)) / ((self.meta.get("args") or {}).get("rounds") or 1)
            )
        n = self.meta.get("episodes")
        return None if n is None else int(n)

    def final(self, tag: str, window: float) -> float | None:
        """The rolling mean of ``tag`` at its last point, None when not logged."""
        if tag not in self.scalars or self.is_fit:
            return None
        steps, values = self.scalars[tag]
        return float(rolling(steps, values, window * max(self.env_steps(), 1))[-1])


@dataclass
class Curve:
    """One agent as drawn: a run, or a set of folds."""

    label: str
    folder: Path
    runs: list[Run]


def rolling(steps: np.ndarray, values: np.ndarray, width: float) -> np.ndarray:
    """At each point, the mean of the values whose step lies in ``(step - width, step]``."""
    return np.array([values[(steps > s - width) & (steps <= s)].mean() for s in steps])


def log_dir(folder: Path, agent: str) -> Path | None:
    """``folder/tb/<agent>_<n>`` with the highest ``n`` (the latest training run's), None without one."""
    runs = [
        d for d in (folder / "tb").glob(f"{agent}_*") if d.is_dir() and d.name.rsplit("_", 1)[1].isdigit()
    ]
    return max(runs, key=lambda d: int(d.name.rsplit("_", 1)[1])) if runs else None


def read_events(path: Path) -> dict[str, Series]:
    """Every scalar of one TensorBoard event file (all points: no reservoir sampling)."""
    try:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    except ImportError:
        raise ValueError(
            f"{path}: reading TensorBoard logs needs tensorboard: pip install -e '.[rl]'"
        ) from None
    acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
    acc.Reload()
    out = {}
    for tag in acc.Tags()["scalars"]:
        events = sorted(acc.Scalars(tag), key=lambda e: e.step)
        out[tag] = (np.array([e.step for e in events]), np.array([e.value for e in events], float))
    return out


def _written_at(path: Path) -> tuple[float, str]:
    """An event file's creation time from its name (``events.out.tfevents.<time>.<host>...``), then the name.

    The name, not the file's mtime, which a copy or a checkout resets."""
    field = path.name[len("events.out.tfevents.") :].split(".", 1)[0]
    try:
        return float(field), path.name
    except ValueError:
        raise ValueError(
            f"{path}: not a TensorBoard event file name (no time after events.out.tfevents.)"
        ) from None


def merge_series(parts: Sequence[dict[str, Series]]) -> dict[str, Series]:
    """The scalars of several event files of one run, oldest first: a step two files hold takes the later's value."""
    merged: dict[str, dict[float, float]] = {}
    for part in parts:
        for tag, (steps, values) in part.items():
            merged.setdefault(tag, {}).update(zip(steps.tolist(), values.tolist()))
    out = {}
    for tag, points in merged.items():
        order = sorted(points)
        out[tag] = (np.array(order), np.array([points[s] for s in order], float))
    return out


def read_csv(path: Path) -> dict[str, Series]:
    """The scalars of SB3's ``progress.csv``: each row's step is its ``time/timesteps`` (``time/epochs``)."""
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    column = next((c for c in STEP_COLUMNS if rows and c in rows[0]), None)
    out: dict[str, tuple[list[float], list[float]]] = {}
    for row in rows:
        if column is None or not row.get(column):
            continue
        for tag, value in row.items():
            if tag and value not in (None, ""):
                out.setdefault(tag, ([], []))[0].append(float(row[column]))
                out[tag][1].append(float(value))
    return {tag: (np.array(s), np.array(v)) for tag, (s, v) in out.items()}


def read_run(folder: Path) -> Run:
    """A run folder's sidecar and training log; ``ValueError`` naming the folder when it has no log."""
    meta, _ = read_sidecar(folder)
    where = log_dir(folder, meta["agent"])
    events = sorted(where.glob("events.out.tfevents.*"), key=_written_at) if where else []
    if events:
        return Run(folder, meta, merge_series([read_events(e) for e in events]))
    if where is not None and (where / "progress.csv").is_file():
        return Run(folder, meta, read_csv(where / "progress.csv"))
    raise ValueError(
        f"{folder}: no training log (no TensorBoard event file or progress.csv under {folder / 'tb'}/"
        f"{meta['agent']}_<n>/); was it trained with --no-tensorboard?"
    )


def read_curve(path: str | Path) -> Curve:
    """A run folder, or a set of folds (one agent), read."""
    folder = Path(path)
    folds = fold_models(folder)
    runs = [read_run(f) for f in (folds or [folder])]
    agents = sorted({r.meta["agent"] for r in runs})
    if len(agents) > 1:
        raise ValueError(f"{folder}: a set of folds of several agents ({', '.join(agents)})")
    return Curve(agents[0] + (f" ({len(runs)} folds)" if folds else ""), folder, runs)


def read_curves(paths: Sequence[str | Path]) -> list[Curve]:
    """Every path's curve, labels made unique by the folder's name."""
    curves = [read_curve(p) for p in paths]
    labels = [c.label for c in curves]
    for c in curves:
        if labels.count(c.label) > 1:
            c.label = f"{c.label} [{c.folder.name}]"
    return curves


def clock(runs: Sequence[Run]) -> tuple[float, float]:
    """Wall and CPU seconds of the runs' training, from their sidecars.

    Folds fitted in one process (imitation's ``--leave-one-kind-out``) share a clock, so each of their
    sidecars holds the time since that run's start: sidecars whose clocks started within 2 s of each other
    count once, at their largest; the others add up.
    """
    starts: list[tuple[float, float, float]] = []  # start, wall, cpu
    for r in runs:
        wall, cpu = float(r.meta.get("wall_seconds", 0.0)), float(r.meta.get("cpu_seconds", 0.0))
        created = r.meta.get("created")
        at = datetime.datetime.strptime(created, "%Y-%m-%dT%H:%M:%S%z").timestamp() if created else math.nan
        starts.append((at - wall, wall, cpu))
    groups: list[list[tuple[float, float, float]]] = []
    for item in sorted(starts):
        if groups and abs(item[0] - groups[-1][0][0]) <= 2.0:
            groups[-1].append(item)
        else:
            groups.append([item])
    return sum(max(w for _, w, _ in g) for g in groups), sum(max(c for _, _, c in g) for g in groups)


def _mean(xs: Sequence[float | None]) -> float | None:
    kept = [x for x in xs if x is not None]
    return float(np.mean(kept)) if kept else None


def _fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


COLUMNS = ("agent", "folds", "env id", "env steps", "episodes", "wall (s)", "CPU (s)",
           "validation return", "test F", "test AP", "folder")  # fmt: skip


def table_row(curve: Curve, window: float) -> list[str]:
    """One agent's row: a set's env steps and episodes per fold (mean), wall and CPU time its total."""
    runs = curve.runs
    wall, cpu = clock(runs)
    episodes = [r.episodes() for r in runs]
    finals = [_mean([r.final(tag, window) for r in runs]) for tag in (RETURN, TEST_F, TEST_AP)]
    return [curve.label, str(len(runs)), ", ".join(sorted({str(r.meta.get("env_id")) for r in runs})),
            _fmt(float(np.mean([r.env_steps() for r in runs])), 0),
            _fmt(None if None in episodes else float(np.mean([e or 0 for e in episodes])), 0),
            _fmt(wall), _fmt(cpu), *map(_fmt, finals), f"`{curve.folder}`"]  # fmt: skip


def table(curves: Sequence[Curve], window: float, command: str) -> str:
    """``curves.md``: one row per agent, what it cost and where its rolling curves end."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(table_row(c, window)) + " |" for c in curves]
    notes = [
        f"Validation return, test F and test AP (points): the rolling mean over the last {100 * window:g} % of "
        "each run's environment steps of the episode-end values it logged (`charts/`), at its last point; '-' "
        "where not logged (the toy env has no test drive). Wall and CPU seconds: the sidecars' (`model.json`)."
    ]
    if any(len(c.runs) > 1 for c in curves):
        notes.append("A set of folds: env steps and episodes per fold (mean), wall and CPU time the set's total "
                     "(folds fitted in one run counted once), final values the mean over its folds.")  # fmt: skip
    if any(r.is_fit for c in curves for r in c.runs):
        notes.append("Imitation never acts while it trains: its env steps are the drives it observed (resets; "
                     "with --rounds R, R - 1 steps per room with its target's action), its curve the fit's.")  # fmt: skip
    return "\n".join([*lines, "", "\n\n".join(notes), "", f"`{command}`", ""])


def _draw_run(
    ax: Any, run: Run, tag: str, color: Any, window: float, style: str, thin: bool
) -> Series | None:
    """One run's faint points of ``tag`` and its rolling mean (thin in a set of folds); the rolling series."""
    if tag not in run.scalars or run.is_fit:
        return None
    steps, values = run.scalars[tag]
    smooth = rolling(steps, values, window * max(run.env_steps(), 1))
    ax.plot(steps, values, ".", color=color, alpha=0.25, ms=3)
    ax.plot(steps, smooth, style, color=color, lw=0.8 if thin else 2.0, alpha=0.6 if thin else 1.0)
    return steps, smooth


def _draw(ax: Any, curve: Curve, tag: str, color: Any, window: float, style: str, label: str) -> bool:
    """A curve's ``tag``: each run, and for a set of folds their mean on the steps all of them reach."""
    thin = len(curve.runs) > 1
    drawn = [s for r in curve.runs if (s := _draw_run(ax, r, tag, color, window, style, thin)) is not None]
    if thin and drawn:
        grid = np.unique(np.concatenate([s for s, _ in drawn]))
        grid = grid[grid <= min(s[-1] for s, _ in drawn)]
        mean = np.mean([np.interp(grid, s, v) for s, v in drawn], axis=0)
        ax.plot(grid, mean, style, color=color, lw=2.0)
    if drawn:
        ax.plot([], [], style, color=color, lw=2.0, label=label)  # one legend entry per curve
    return bool(drawn)


def _draw_fit(ax: Any, curve: Curve, color: Any) -> bool:
    """Imitation's fit: training loss per epoch, the held-out loss per epoch (dotted), the selected epoch."""
    drawn = False
    for run in (r for r in curve.runs if r.is_fit):
        thin = len(curve.runs) > 1
        if "train/loss" in run.scalars:
            ax.plot(*run.scalars["train/loss"], "-", color=color, lw=0.8 if thin else 1.5)
            drawn = True
        held = run.meta.get("held_out_loss") or []
        if held:
            ax.plot(np.arange(1, len(held) + 1), held, ":", color=color, lw=0.8 if thin else 1.5)
        if run.meta.get("epochs_selected"):
            ax.axvline(run.meta["epochs_selected"], color=color, lw=0.6, alpha=0.6)
    if drawn:
        ax.plot([], [], "-", color=color, label=f"{curve.label}: training loss")
        ax.plot([], [], ":", color=color, label="held-out loss (one training seed out)")
    return drawn


def _empty(ax: Any, drawn: bool, what: str) -> None:
    if drawn:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, what, ha="center", va="center", fontsize=8, color="0.4", transform=ax.transAxes)


def figure(curves: Sequence[Curve], path: Path, window: float, command: str) -> Path:
    """The PNG: validation return and test scores against env steps (and imitation's fit), captioned."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fits = [c for c in curves if any(r.is_fit for r in c.runs)]
    fig, axes = plt.subplots(1, 2 + bool(fits), figsize=(6.0 * (2 + bool(fits)), 4.6), squeeze=False)
    ret, test = axes[0][0], axes[0][1]
    drawn = {"ret": False, "test": False, "fit": False}
    for i, c in enumerate(curves):
        color = plt.get_cmap("tab10")(i % 10)
        drawn["ret"] |= _draw(ret, c, RETURN, color, window, "-", c.label)
        drawn["test"] |= _draw(test, c, TEST_F, color, window, "-", f"{c.label}: F")
        drawn["test"] |= _draw(test, c, TEST_AP, color, window, "--", f"{c.label}: AP")
        if c in fits:
            drawn["fit"] |= _draw_fit(axes[0][2], c, color)
    ret.set_title("validation return at episode end (the validation F changes, summed)", fontsize=9)
    test.set_title("test drive at episode end: F (solid), pixel AP (dashed)", fontsize=9)
    for ax in (ret, test):
        ax.set_xlabel("environment steps (drives)")
        ax.set_ylabel("points")
        ax.grid(alpha=0.3)
    _empty(ret, drawn["ret"], "no episode returns logged" + (" (imitation never acts)" if fits else ""))
    _empty(test, drawn["test"], "no test scores logged (the toy env has no test drive)")
    if fits:
        fit = axes[0][2]
        fit.set_title("imitation's fit (no env-step curve): loss per epoch, selected epoch", fontsize=9)
        fit.set_xlabel("epoch (full-batch Adam step)")
        fit.set_ylabel("class-weighted BCE")
        fit.grid(alpha=0.3)
        _empty(fit, drawn["fit"], "no fit logged")
    from lcd.experiments.protocol_plots import caption_below

    caption_below(fig, command)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(paths: Sequence[str | Path], out: str | Path, window: float = 0.1, command: str = "") -> list[Path]:
    """Read every run, write the PNG ``out`` and ``curves.md`` beside it; the two paths."""
    if not 0.0 < window <= 1.0:
        raise ValueError(f"window must be in (0, 1], got {window}")
    curves = read_curves(paths)
    png = Path(out)
    png.parent.mkdir(parents=True, exist_ok=True)
    md = png.parent / "curves.md"
    figure(curves, png, window, command)
    md.write_text(table(curves, window, command))
    return [png, md]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.curves``: the exit status (1 on a runtime failure, 2 on a usage error)."""
    p = argparse.ArgumentParser(prog="python -m agents.curves", description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", help="run folders (OUT of lcd train) or sets of folds (OUT/<kind>/)")
    p.add_argument("--out", required=True, type=Path, help="the PNG; curves.md is written beside it")
    p.add_argument("--window", type=float, default=0.1, help="rolling mean over this share of a run's steps")
    args = p.parse_args(argv)
    command = "python -m agents.curves " + shlex.join(sys.argv[1:] if argv is None else list(argv))
    try:
        png, md = write(args.runs, args.out, args.window, command)
    except (OSError, ValueError) as exc:  # a runtime failure (1); argparse's usage errors are 2
        print(f"agents.curves: error: {exc}", file=sys.stderr)
        return 1
    print(md.read_text(), end="")
    print(f"written: {png}, {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
