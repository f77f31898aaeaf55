"""``LifelongChangeDetectionEnv``: the paper's lifelong loop as an episodic Gymnasium environment."""

from __future__ import annotations

import logging
import math
import os
import shutil
import tempfile
import weakref
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from lcd.data.folder import read_folder
from lcd.data.types import Dataset
from lcd.detect.train import predict
from lcd.lifelong import Admission, LifelongConfig, LifelongRun, Observation, lifelong_config
from lcd.lifelong.config import PROTOCOL_OVERRIDES
from lcd.metrics import Scores
from lcd.sim.config import PRESETS, WORKSPACE_KINDS, check_workspace_kind
from lcd.sim.simulator import Workspace
from lcd_env.encoding import (
    candidate_block,
    decode_action,
    make_spaces,
    select_slots,
    state_vector,
)
from lcd_env.render import panel, pick_frame

log = logging.getLogger(__name__)

MAX_ROUNDS = 100  # the most drives one episode may learn from (max_episode_steps of the registered ids)
REWARD_MODES = ("delta", "final")
REWARD_SCORES = ("f", "ap")  # validation F at the fixed threshold, or pixel average precision
SCHEDULES = ("retrain", "1", "2", "mixed", "alternate")  # object groups of the drives after the first
FAST_BUDGET: dict[str, Any] = {"retrain_iterations": 50, "filter_epochs": 2, "synthetic_pairs": 64}
"""A retraining budget for agents that need many steps (its test F: docs/results/agents.md)."""
BUDGETS: dict[str, dict[str, Any]] = {"preset": {}, "fast": FAST_BUDGET}
LIFELONG_V1: dict[str, Any] = PROTOCOL_OVERRIDES["v1"]
"""The lifelong protocol's retraining (``protocol="v1"``, ``LCD-v1``): see the env's Version History."""
PROTOCOLS: dict[str, dict[str, Any]] = PROTOCOL_OVERRIDES
ENV_POLICY = "env"  # the policy name recorded with every entry the env admits
DEFAULT_MAX_CANDIDATES = {"tiny": 64, "quick": 256, "paper": 512}


def default_cache_dir() -> str:
    """``$LCD_CACHE_DIR``, else ``~/.cache/lcd``: where generation-1 detectors are cached."""
    return os.environ.get("LCD_CACHE_DIR") or str(Path.home() / ".cache" / "lcd")


class LifelongChangeDetectionEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """Lifelong change detection: one step is one drive of the robot; the agent picks the priors it learns from.

    ## Description

    A robot drives the same route through an indoor room again and again and
    must find the small objects that appeared since. Its change detector
    (CSCD-Net style) starts as generation 1, trained on synthetic pairs of
    generic objects pasted onto its reference frames. After every drive, the
    detector's own candidate detections (connected components of its change
    map) may join a knowledge base; the decoder is retrained (encoder frozen)
    from the knowledge base, and the result scored on a held-out validation
    drive. This environment hands the choice of what joins the knowledge base
    to the agent: the paper's fixed policy (Takeda, Tanaka and Nakamura,
    "Lifelong Change Detection") admits every detection and filters the
    generic bank, which is the action of all ones here.

    ## Action Space

    ``MultiBinary(max_candidates + 1)``: bit ``i < max_candidates`` admits the
    candidate in slot ``i`` (bits of padded slots are ignored); the last bit
    filters the generic bank with the object prior filter (a CNN on Sobel edge
    images fitted on the admitted detections). Integer, bool or float arrays
    of 0 and 1 are accepted. :meth:`action_masks` gives sb3-contrib's
    MaskablePPO the valid choices (padded slots: 0 only).

    ## Observation Space

    ``Dict`` of float32 Boxes:

    - ``candidates`` ``(max_candidates, F)`` in [-1, 1]: the features of each
      candidate (``lcd.candidates.FEATURE_NAMES``, encoded as in
      ``lcd_env.encoding``), zero on padded slots. When a drive has more
      candidates than slots, the most confident ones get slots, in frame order.
    - ``valid`` ``(max_candidates,)`` in {0, 1}: which slots hold a candidate.
    - ``state`` ``(len(STATE_NAMES),)`` in [0, 1]: episode progress, generation,
      last validation F-score, knowledge-base sizes, candidate counts, mean
      confidence and statistics of the generic bank's filter scores
      (``lcd_env.encoding.STATE_NAMES``).

    ## Rewards

    ``reward_mode="delta"`` (default): the change of validation F-score, in
    points, caused by the step, so an episode's return is the final minus the
    initial validation F-score. ``reward_mode="final"``: 0 until the last step,
    then the final validation F-score in points. The test drive (the other
    object group) never enters a reward.

    ## Starting State

    ``reset(seed=s)`` builds the workspace of seed ``s`` (the seed picks the
    room, the object placements, lighting and pose errors, and the training
    seeds), drives all rounds of the episode, builds the generic bank, gets
    the generation-1 detector (from ``cache_dir`` when its key matches,
    otherwise it trains and caches it: minutes at the quick preset), and
    observes the candidates of the first live drive. Without a seed, the
    episode seed is drawn from the env's generator: from ``seed_pool`` when
    given (rooms whose generation-1 detectors are cached, say), else any
    seed, a new room that trains its own generation 1. ``options`` may override
    ``workspace``, ``test_group`` and ``dataset_name`` for one episode.

    ## Episode End

    ``terminated`` after the ``rounds``-th drive; its ``info`` then holds the
    test-drive scores (``test_precision``, ``test_recall``, ``test_f_score``).
    The registered ids carry ``max_episode_steps=MAX_ROUNDS``, a cap that
    ``rounds`` never reaches. Stepping a finished episode raises ``RuntimeError``.

    ## Info

    ``precision``, ``recall``, ``f_score`` (validation, points), ``generation``,
    ``round`` (the drive learnt from), ``candidates`` and ``truncated``
    (its candidates, and those of them without a slot), ``next_round``,
    ``next_candidates``, ``next_truncated`` (the drive now observed; at reset
    ``candidates`` = ``next_candidates``), ``admitted``, ``admitted_real``
    (share of admitted candidates overlapping real change: analysis only,
    None when nothing was admitted), ``filtered``, ``generic_kept``,
    ``kb_reference``, ``kb_prior``, ``kb_detected``, ``dataset``,
    ``workspace``, ``seed``. No timings (they would break determinism checks).

    ## Arguments

    - ``workspace``: ``"living_room"`` ... (or the codes CS, CR, LR, COR), or ``"random"``.
    - ``test_group``: 1, 2 or ``"random"``: the held-out object group; the
      agent learns from drives of the other group.
    - ``preset``: ``"tiny"``, ``"quick"`` or ``"paper"``.
    - ``rounds``: drives learnt from per episode (the paper: 1).
    - ``max_candidates``: candidate slots (default per preset: 64, 256, 512).
    - ``reward_mode``: ``"delta"`` or ``"final"``.
    - ``dataset``: a folder dataset path instead of the simulator;
      ``dataset_name`` picks one of its datasets (the only one by default).
    - ``cache_dir``: generation-1 detector cache (default :func:`default_cache_dir`).
    - ``run_dir``: keep every episode's run directory (knowledge base,
      checkpoints, metrics) under it; default: a temporary directory removed
      on :meth:`close`.
    - ``seed_pool``: episode seeds a seedless ``reset()`` draws from (default: any).
    - ``budget``: ``"preset"`` (default: the preset's retraining budget, as
      ``lcd paper`` runs it) or ``"fast"`` (``FAST_BUDGET``: 50 decoder steps,
      2 filter epochs, 64 synthetic pairs per retraining; about 40 % of a
      quick step, with the paper policy's test F unchanged over the 8
      datasets x 3 seeds: docs/results/agents.md and timings.md). ``LCD-Fast-v0`` is
      LCD-v0 with ``budget="fast"``.
    - ``lifelong``: overrides of ``lcd.lifelong.LifelongConfig`` fields (a dict
      of primitives), applied over the budget's and the protocol's.
    - ``protocol``: ``"v0"`` (the paper's retraining) or ``"v1"`` (the
      lifelong protocol's: ``LIFELONG_V1``; ``LCD-v1`` sets it).
    - ``render_mode``: ``"rgb_array"`` or None.
    - ``reward_score``: ``"f"`` (default: validation F at the fixed threshold)
      or ``"ap"`` (validation pixel average precision, threshold-free); the
      ``state``'s last-validation entry holds the same score.
    - ``schedule``: object groups of the drives after the first: ``"retrain"``
      (default: the retraining group again, so the test group stays unseen),
      ``"1"``, ``"2"``, ``"mixed"`` or ``"alternate"``.
    - ``seen_test``: also test on a held-out placement of the learnt group at
      the episode's end (``info["test_seen_f_score"]`` ...): forgetting shows there.
    - ``validation_drives``: validation drives pooled into the rewards' score
      (default 1; simulator only), fresh placements of the learnt group.

    ## Version History

    - v0: initial version (the paper's protocol: one drive per episode by
      default in ``lcd paper``; a rejected candidate is ignored).
    - v1: the lifelong protocol (``LCD-v1``, ``LCD-Tiny-v1``): five drives
      per episode, a rejected candidate learnt as not-change in its frame,
      retraining batches balanced between the knowledge base's own frames and
      synthetic pairs with common random numbers across policies, a generic
      bank with COCO-like cut-out defects, a seen-group test drive; every
      score also as pixel average precision (``lcd_env.registration.ENV_IDS``
      holds the settings; docs/benchmark.md the measurements behind them).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        workspace: str = "random",
        test_group: int | str = "random",
        preset: str = "quick",
        rounds: int = 3,
        max_candidates: int | None = None,
        reward_mode: str = "delta",
        dataset: str | None = None,
        dataset_name: str | None = None,
        cache_dir: str | None = None,
        run_dir: str | None = None,
        lifelong: dict[str, Any] | None = None,
        seed_pool: list[int] | None = None,
        render_mode: str | None = None,
        budget: str = "preset",
        reward_score: str = "f",
        schedule: str = "retrain",
        seen_test: bool = False,
        protocol: str = "v0",
        validation_drives: int = 1,
    ) -> None:
        if budget not in BUDGETS:
            raise ValueError(f"unknown budget {budget!r}; valid: {', '.join(BUDGETS)}")
        if protocol not in PROTOCOLS:
            raise ValueError(f"unknown protocol {protocol!r}; valid: {', '.join(PROTOCOLS)}")
        self.protocol = protocol
        if reward_score not in REWARD_SCORES:
            raise ValueError(f"unknown reward_score {reward_score!r}; valid: {', '.join(REWARD_SCORES)}")
        if schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {schedule!r}; valid: {', '.join(SCHEDULES)}")
        if not isinstance(seen_test, bool):
            raise ValueError(f"seen_test must be a bool, got {seen_test!r}")
        if (
            not isinstance(validation_drives, int)
            or isinstance(validation_drives, bool)
            or validation_drives < 1
        ):
            raise ValueError(f"validation_drives must be an int >= 1, got {validation_drives!r}")
        if dataset is not None and validation_drives > 1:
            raise ValueError(
                f"validation_drives={validation_drives} needs the simulator: a folder dataset has one validation drive"
            )
        self.reward_score, self.schedule, self.seen_test = reward_score, schedule, seen_test
        self.validation_drives = validation_drives
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; valid presets: {', '.join(PRESETS)}")
        self.workspace = self._check_workspace(workspace)
        self.test_group = self._check_group(test_group)
        if not isinstance(rounds, int) or not 1 <= rounds <= MAX_ROUNDS:
            raise ValueError(f"rounds must be an int in [1, {MAX_ROUNDS}], got {rounds!r}")
        max_candidates = DEFAULT_MAX_CANDIDATES[preset] if max_candidates is None else max_candidates
        if not isinstance(max_candidates, int) or max_candidates < 1:
            raise ValueError(f"max_candidates must be an int >= 1, got {max_candidates!r}")
        if reward_mode not in REWARD_MODES:
            raise ValueError(f"unknown reward_mode {reward_mode!r}; valid: {', '.join(REWARD_MODES)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: rgb_array or None")
        if seed_pool is not None:
            pool = list(seed_pool)
            if not pool or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in pool):
                raise ValueError(f"seed_pool must be a non-empty list of ints >= 0, got {seed_pool!r}")
            seed_pool = pool
        self.seed_pool = seed_pool
        self.preset, self.rounds, self.max_candidates = preset, rounds, max_candidates
        self.reward_mode, self.render_mode = reward_mode, render_mode
        if lifelong is not None and (not isinstance(lifelong, dict) or "preset" in lifelong):
            raise ValueError(
                f"lifelong must be a dict of LifelongConfig overrides without 'preset' (pass preset=...), "
                f"got {lifelong!r}"
            )
        self.budget = budget
        overrides = {**BUDGETS[budget], **PROTOCOLS[protocol], **(lifelong or {})}
        self.cfg: LifelongConfig = lifelong_config(preset, **overrides)
        self.folder = None if dataset is None else read_folder(dataset)
        self.dataset_name = dataset_name
        if self.folder is not None:
            self._check_dataset_name(dataset_name)
        self.cache_dir = default_cache_dir() if cache_dir is None else cache_dir
        self._user_run_dir = run_dir
        self._tmp = None if run_dir is not None else tempfile.mkdtemp(prefix="lcd-env-")
        self._cleanup = weakref.finalize(self, shutil.rmtree, self._tmp, True) if self._tmp else None

        self.observation_space, self.action_space = make_spaces(max_candidates)

        self._episodes = 0
        self._run: LifelongRun | None = None
        self._dataset: Dataset | None = None
        self._dataset_key: tuple[Any, ...] | None = None
        self._rounds: list[str] = []
        self._step = 0
        self._obs: Observation | None = None
        self._slots = np.zeros(0, np.int64)
        self._last_f = 0.0
        self._first_f = 0.0
        self._done = True
        self.episode_seed: int | None = None
        self.episode_options: dict[str, Any] = {}  # reset options that replay this episode with its seed
        self.gen1_cached: bool | None = None  # whether this episode's generation 1 came from the cache

    # -- arguments ---------------------------------------------------------------------------
    @staticmethod
    def _check_workspace(name: str) -> str:
        if name == "random":
            return name
        try:
            return check_workspace_kind(name)
        except ValueError:
            raise ValueError(
                f"unknown workspace {name!r}; valid: random, {', '.join(WORKSPACE_KINDS)} (or CS, CR, LR, COR)"
            ) from None

    @staticmethod
    def _check_group(group: int | str) -> int | str:
        if group == "random" or (isinstance(group, int) and not isinstance(group, bool) and group in (1, 2)):
            return group
        raise ValueError(f"test_group must be 1, 2 or 'random', got {group!r}")

    def _check_dataset_name(self, name: str | None) -> None:
        assert self.folder is not None
        names = self.folder.dataset_names
        if (name is None and len(names) != 1) or (name is not None and name not in names):
            raise ValueError(f"{self.folder.root} holds datasets {names}; pass dataset_name= one of them")

    # -- episode -------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"workspace", "test_group", "dataset_name"})
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; valid: workspace, test_group, dataset_name")
        if seed is not None:
            episode_seed = int(seed)
        elif self.seed_pool is not None:
            episode_seed = self.seed_pool[int(self.np_random.integers(len(self.seed_pool)))]
        else:
            episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        kind = self._check_workspace(options.get("workspace", self.workspace))
        if kind == "random":
            kind = WORKSPACE_KINDS[int(self.np_random.integers(len(WORKSPACE_KINDS)))]
        group = self._check_group(options.get("test_group", self.test_group))
        if group == "random":
            group = int(self.np_random.integers(1, 3))
        dataset = self._episode_dataset(
            kind, int(group), episode_seed, options.get("dataset_name", self.dataset_name)
        )

        self._close_run()
        self._episodes += 1
        self.episode_seed = episode_seed
        self.episode_options = {"workspace": kind, "test_group": int(group)}
        if "dataset_name" in options:
            self.episode_options["dataset_name"] = options["dataset_name"]
        self._run = LifelongRun(
            self._episode_dir(), dataset, self.cfg, seed=episode_seed, cache_dir=self.cache_dir,
            evaluate_test=False,
        )  # fmt: skip
        self.gen1_cached = self._run.gen1_cached
        self._rounds = [dataset.retrain.name, *(r.name for r in dataset.extra)][: self.rounds]
        self._step = 0
        self._done = False
        first = self._run.results[-1]
        self._first_f = self._last_f = self._reward_score(first.validation)
        self._observe()
        info = self._base_info()
        info.update(_scores_info(first.validation))
        info.update(generation=first.generation, round=None)
        info.update(candidates=info["next_candidates"], truncated=info["next_truncated"])
        return self._observation(), info

    def _episode_dataset(self, kind: str, group: int, seed: int, name: str | None) -> Dataset:
        if self.folder is not None:
            self._check_dataset_name(name)
            key: tuple[Any, ...] = ("folder", name)
        else:
            key = ("sim", kind, group, seed)
        if key != self._dataset_key:
            self._dataset = None
            if self.folder is not None:
                ds = self.folder.dataset(name)
                have = 1 + len(ds.extra)
                if have < self.rounds:
                    raise ValueError(
                        f"dataset {ds.name} of {self.folder.root} has {have} live drives to learn from "
                        f"(retrain + {len(ds.extra)} extra), fewer than rounds={self.rounds}"
                    )
            else:
                with Workspace(kind, seed=seed, preset=self.preset) as ws:
                    ds = ws.dataset(group, extra_rounds=self.rounds - 1, extra_groups=self.schedule,
                                    seen_test=self.seen_test, validation_drives=self.validation_drives)  # fmt: skip
            self._dataset, self._dataset_key = ds, key
        assert self._dataset is not None
        return self._dataset

    def _episode_dir(self) -> Path:
        root = Path(self._user_run_dir) if self._user_run_dir is not None else Path(self._tmp or ".")
        path = root / f"episode_{self._episodes:05d}"
        if path.exists():
            shutil.rmtree(path)
        return path

    def _close_run(self) -> None:
        if self._run is not None:
            self._run.close()
            if self._user_run_dir is None:
                shutil.rmtree(self._run.root, ignore_errors=True)
        self._run, self._obs = None, None

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        if self._run is None:
            raise RuntimeError("LCD env: call reset() before step()")
        if self._done:
            raise RuntimeError(
                f"LCD env: the episode ended after {self.rounds} drive(s); call reset() to start a new one"
            )
        bits = decode_action(action, self.max_candidates + 1, repr(self.action_space))
        assert self._obs is not None
        acted = {"candidates": len(self._obs), "truncated": len(self._obs) - len(self._slots)}
        admit = np.zeros(len(self._obs), bool)
        admit[self._slots] = bits[: len(self._slots)]
        result = self._run.apply(self._obs, Admission(admit, bool(bits[-1]), ENV_POLICY))
        f = self._reward_score(result.validation)
        self._step += 1
        terminated = self._step >= len(self._rounds)
        if self.reward_mode == "delta":
            reward = 100.0 * (f - self._last_f)
        else:
            reward = 100.0 * f if terminated else 0.0
        self._last_f = f

        info = _scores_info(result.validation)
        info.update(
            generation=result.generation,
            round=result.round_name,
            admitted=result.admitted,
            admitted_real=result.admitted_real,
            filtered=result.filtered,
            generic_kept=result.generic_kept,
        )
        if terminated:
            self._done = True
            self._obs, self._slots = None, np.zeros(0, np.int64)
            test = self._run.evaluate(self._run.dataset.test.name)
            info.update({f"test_{k}": v for k, v in _scores_info(test).items()})
            seen = self._run.dataset.test_seen
            if seen is not None:
                info.update(
                    {f"test_seen_{k}": v for k, v in _scores_info(self._run.evaluate(seen.name)).items()}
                )
        else:
            self._observe()
        info.update(self._base_info())
        info.update(acted)
        return self._observation(), float(reward), terminated, False, info

    def _reward_score(self, s: Scores) -> float:
        """The validation score rewards are made of (a fraction): F at the threshold, or pixel AP."""
        if self.reward_score == "ap":
            return float(s.average_precision or 0.0)
        return s.f_score if not math.isnan(s.f_score) else 0.0

    # -- observation ----------------------------------------------------------------------------
    def _observe(self) -> None:
        assert self._run is not None
        self._obs = self._run.observe(self._rounds[self._step])
        self._slots = select_slots(self._obs.candidates, self.max_candidates)

    def _observation(self) -> dict[str, np.ndarray]:
        assert self._run is not None
        h, w = self._run.frame_shape
        cands = self._obs.candidates if self._obs is not None else ()
        feats, valid = candidate_block(cands, self._slots, self.max_candidates, h, w)
        ctx = self._run.context(self._rounds[min(self._step, len(self._rounds) - 1)])
        state = state_vector(
            progress=self._step / len(self._rounds),
            generation=self._run.generation,
            max_generation=MAX_ROUNDS + 1,
            last_val_f=self._last_f,
            kb_counts=ctx.kb_counts,
            n_valid=len(self._slots),
            n_truncated=len(cands) - len(self._slots),
            n_candidates=len(cands),
            max_candidates=self.max_candidates,
            confidences=np.array([cands[i].confidence for i in self._slots]),
            filter_scores=ctx.generic_filter_scores,
            filter_threshold=self.cfg.filter_threshold,
        )
        return {"candidates": feats, "valid": valid, "state": state}

    def _base_info(self) -> dict[str, Any]:
        assert self._run is not None
        n = len(self._obs) if self._obs is not None else 0
        counts = self._run.results[-1].kb_counts
        return {
            "dataset": self._run.dataset.name,
            "workspace": self._run.dataset.workspace,
            "seed": self.episode_seed,
            "next_round": None if self._done else self._rounds[self._step],
            "next_candidates": n,
            "next_truncated": n - len(self._slots),
            **{f"kb_{k}": v for k, v in counts.items()},
        }

    # -- helpers for agents and analysis ----------------------------------------------------------
    def action_masks(self) -> np.ndarray:
        """(2 * (max_candidates + 1),) bool for MaskablePPO: per bit, [0 allowed, 1 allowed].

        Padded slots may only be 0; the filter bit and valid slots may be either.
        """
        allowed_one = np.zeros(self.max_candidates + 1, bool)
        allowed_one[: len(self._slots)] = True
        allowed_one[-1] = True
        return np.stack([np.ones_like(allowed_one), allowed_one], axis=1).reshape(-1)

    def candidate_truth(self) -> np.ndarray:
        """(max_candidates,) bool: which slots overlap real change. Ground truth, for evaluation only.

        Oracles and analyses call this through ``env.unwrapped``; it is never in
        the observation. Raises ``RuntimeError`` between episodes and ``ValueError``
        on an unlabelled drive.
        """
        if self._run is None or self._obs is None:
            raise RuntimeError("LCD env: no drive is observed (call reset(), or the episode has ended)")
        truths = self._run.truth(self._obs)
        out = np.zeros(self.max_candidates, bool)
        out[: len(self._slots)] = [truths[i].is_real for i in self._slots]
        return out

    def candidate_overlap(self) -> np.ndarray:
        """(max_candidates,) float32: per slot, the share of the candidate's pixels on real change.

        Ground truth, for evaluation only (controls such as ``oracle-touch``);
        zero on padded slots. Raises as :meth:`candidate_truth` does.
        """
        if self._run is None or self._obs is None:
            raise RuntimeError("LCD env: no drive is observed (call reset(), or the episode has ended)")
        truths = self._run.truth(self._obs)
        out = np.zeros(self.max_candidates, np.float32)
        out[: len(self._slots)] = [truths[i].precision for i in self._slots]
        return out

    @property
    def run(self) -> LifelongRun | None:
        """The episode's lifelong run (knowledge base, detector, results), None before reset."""
        return self._run

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode is None:
            gym.logger.warn(
                "LCD env: render() without render_mode; make the env with render_mode='rgb_array'"
            )
            return None
        if self._run is None:
            raise RuntimeError("LCD env: call reset() before render()")
        run = self._run
        name = self._rounds[self._step] if not self._done else run.dataset.validation.name
        aligned = run.aligned(name)
        if self._obs is not None:
            prob = self._obs.prob
        else:
            prob = predict(run.model, aligned.pairs.ref, aligned.pairs.live)
        change = aligned.pairs.change if aligned.labelled else None
        i = pick_frame(change, prob, self.cfg.threshold)
        title = f"{run.dataset.name} seed {self.episode_seed}  generation {run.generation}  drive {name} frame {i}"
        return panel(aligned.pairs.ref[i], aligned.pairs.live[i], None if change is None else change[i],
                     prob[i], self.cfg.threshold, title)  # fmt: skip

    def close(self) -> None:
        self._close_run()
        if self._cleanup is not None:
            self._cleanup()
        super().close()


def _scores_info(s: Scores) -> dict[str, float]:
    out = {
        "precision": 100.0 * s.precision,
        "recall": 100.0 * s.recall,
        "f_score": 100.0 * s.f_score if not math.isnan(s.f_score) else 0.0,
    }
    if s.average_precision is not None:
        out["average_precision"] = 100.0 * s.average_precision
    return out
