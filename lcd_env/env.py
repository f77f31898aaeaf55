"""``LifelongChangeDetectionEnv``: the paper's lifelong loop as an episodic Gymnasium environment."""

from __future__ import annotations

import logging
import math
import shutil
import tempfile
import weakref
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from lcd.data.types import Dataset
from lcd.lifelong import Admission, LifelongRun, Observation
from lcd.metrics import Scores
from lcd.sim.simulator import Workspace
from lcd_env.encoding import (
    decode_action,
    env_spaces,
    select_slots,
)
from lcd_env.settings import (  # noqa: F401  (the constants are part of this module's API)
    BUDGETS,
    DEFAULT_MAX_CANDIDATES,
    FAST_BUDGET,
    LIFELONG_V1,
    LIFELONG_V2,
    MAX_ROUNDS,
    PROTOCOLS,
    REWARD_MODES,
    REWARD_SCORES,
    SCHEDULES,
    check_dataset_name,
    check_group,
    check_settings,
    check_workspace,
    default_cache_dir,
    workspace_pool,
)
from lcd_env.views import base_info, observation, render_panel, scores_info, slot_truth, test_info

log = logging.getLogger(__name__)

ENV_POLICY = "env"  # the policy name recorded with every entry the env admits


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
    ``workspace``, ``seed``. At reset only, ``gen1_sha256``: the identity of
    the episode's generation-1 detector (``lcd.detect.checkpoint.state_digest``
    of its weights, what the lifelong protocol's records call ``gen1_sha256``;
    one room, one digest, whether trained or read from the cache). No timings
    (they would break determinism checks).

    ## Arguments

    - ``workspace``: ``"living_room"`` ... (or the codes CS, CR, LR, COR), ``"random"``, or a
      comma-separated pool of kinds (``"CS,LR,CR"``: each episode draws one; a leave-one-kind-out fold).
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
    - ``protocol``: ``"v0"`` (the paper's retraining), ``"v1"`` (the
      lifelong protocol's: ``LIFELONG_V1``; ``LCD-v1`` sets it) or ``"v2"``
      (its revision: ``LIFELONG_V2``; ``LCD-v2`` sets it).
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
    - v2: the lifelong protocol revised (``LCD-v2``, ``LCD-Tiny-v2``): as v1,
      but each retraining's decoder rate falls from the preset's to 0 over its
      steps (half a cosine), which halves the noise of one retraining; its own
      evaluation seeds (``lcd_env.benchmark``). v1 stays as it was measured.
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
        st = check_settings(
            workspace=workspace, test_group=test_group, preset=preset, rounds=rounds, max_candidates=max_candidates,
            reward_mode=reward_mode, dataset=dataset, dataset_name=dataset_name, cache_dir=cache_dir,
            lifelong=lifelong, seed_pool=seed_pool, render_mode=render_mode, budget=budget, reward_score=reward_score,
            schedule=schedule, seen_test=seen_test, protocol=protocol, validation_drives=validation_drives,
        )  # fmt: skip
        self.settings = st
        self.protocol, self.budget, self.cfg = st.protocol, st.budget, st.cfg
        self.reward_score, self.schedule, self.seen_test = st.reward_score, st.schedule, st.seen_test
        self.validation_drives, self.workspace, self.test_group = (
            st.validation_drives,
            st.workspace,
            st.test_group,
        )
        self.seed_pool, self.preset, self.rounds = st.seed_pool, st.preset, st.rounds
        self.max_candidates, self.reward_mode, self.render_mode = (
            st.max_candidates,
            st.reward_mode,
            st.render_mode,
        )
        self.folder, self.dataset_name, self.cache_dir = st.folder, st.dataset_name, st.cache_dir
        self._user_run_dir = run_dir
        self._tmp = None if run_dir is not None else tempfile.mkdtemp(prefix="lcd-env-")
        self._cleanup = weakref.finalize(self, shutil.rmtree, self._tmp, True) if self._tmp else None

        self.observation_space, self.action_space = env_spaces(self.max_candidates)

        self._episodes = 0
        self._run: LifelongRun | None = None
        self._dataset: Dataset | None = None
        self._dataset_key: tuple[Any, ...] | None = None
        self._rounds: list[str] = []
        self._obs: Observation | None = None
        self._slots = np.zeros(0, np.int64)
        self._step, self._done, self._last_f, self._first_f = 0, True, 0.0, 0.0
        self.episode_seed: int | None = None
        self.episode_options: dict[str, Any] = {}  # reset options that replay this episode with its seed
        self.gen1_cached: bool | None = None  # whether this episode's generation 1 came from the cache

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
        kind = check_workspace(options.get("workspace", self.workspace))
        if kind == "random" or "," in kind:  # one kind of the pool, drawn
            pool = workspace_pool(kind)
            kind = pool[int(self.np_random.integers(len(pool)))]
        group = check_group(options.get("test_group", self.test_group))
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
        info.update(scores_info(first.validation))
        info.update(generation=first.generation, round=None, gen1_sha256=self._run.gen1_sha256)
        info.update(candidates=info["next_candidates"], truncated=info["next_truncated"])
        return self._observation(), info

    def _episode_dataset(self, kind: str, group: int, seed: int, name: str | None) -> Dataset:
        if self.folder is not None:
            check_dataset_name(self.folder, name)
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

        info: dict[str, Any] = scores_info(result.validation)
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
            info.update(test_info(self._run))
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
        name = self._rounds[min(self._step, len(self._rounds) - 1)]
        return observation(self._run, self._obs, self._slots, self.max_candidates, self._step / len(self._rounds),
                           name, self._last_f, MAX_ROUNDS + 1)  # fmt: skip

    def _base_info(self) -> dict[str, Any]:
        assert self._run is not None
        next_round = None if self._done else self._rounds[self._step]
        return base_info(self._run, self._obs, self._slots, self.episode_seed, next_round)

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
        return slot_truth(self._run, self._obs, self._slots, self.max_candidates, "is_real", bool)

    def candidate_overlap(self) -> np.ndarray:
        """(max_candidates,) float32: per slot, the share of the candidate's pixels on real change.

        Ground truth, for evaluation only (controls such as ``oracle-touch``);
        zero on padded slots. Raises as :meth:`candidate_truth` does.
        """
        return slot_truth(self._run, self._obs, self._slots, self.max_candidates, "precision", np.float32)

    @property
    def run(self) -> LifelongRun | None:
        """The episode's lifelong run (knowledge base, detector, results), None before reset."""
        return self._run

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "LCD env: render() without render_mode; make the env with render_mode='rgb_array'"
            )
            return None
        if self._run is None:
            raise RuntimeError("LCD env: call reset() before render()")
        name = self._rounds[self._step] if not self._done else self._run.dataset.validation.name
        return render_panel(self._run, self._obs, name, self.episode_seed)

    def close(self) -> None:
        self._close_run()
        if self._cleanup is not None:
            self._cleanup()
        super().close()
