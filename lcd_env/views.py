"""What the env shows of its lifelong run: the observation arrays, the info's numbers, ground truth by slot, a panel.

Functions of the run and the episode's slot bookkeeping (the env keeps the
state; these only read it), so the env class holds the episode's control
flow alone.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lcd.detect.train import predict
from lcd.lifelong import LifelongRun, Observation
from lcd.metrics import Scores
from lcd_env.encoding import candidate_block, state_vector
from lcd_env.render import panel, pick_frame

__all__ = ["base_info", "observation", "render_panel", "scores_info", "slot_truth", "test_info"]


def observation(run: LifelongRun, obs: Observation | None, slots: np.ndarray, max_candidates: int,
                progress: float, round_name: str, last_f: float, max_generation: int) -> dict[str, np.ndarray]:  # fmt: skip
    """The observation: candidate features of the slots, their validity, the state vector."""
    h, w = run.frame_shape
    cands = obs.candidates if obs is not None else ()
    feats, valid = candidate_block(cands, slots, max_candidates, h, w)
    ctx = run.context(round_name)
    state = state_vector(
        progress=progress,
        generation=run.generation,
        max_generation=max_generation,
        last_val_f=last_f,
        kb_counts=ctx.kb_counts,
        n_valid=len(slots),
        n_truncated=len(cands) - len(slots),
        n_candidates=len(cands),
        max_candidates=max_candidates,
        confidences=np.array([cands[i].confidence for i in slots]),
        filter_scores=ctx.generic_filter_scores,
        filter_threshold=run.cfg.filter_threshold,
    )
    return {"candidates": feats, "valid": valid, "state": state}


def base_info(run: LifelongRun, obs: Observation | None, slots: np.ndarray, seed: int | None,
              next_round: str | None) -> dict[str, Any]:  # fmt: skip
    """The info's episode entries: dataset, seed, the next drive's candidate counts, the knowledge base's counts."""
    n = len(obs) if obs is not None else 0
    return {
        "dataset": run.dataset.name,
        "workspace": run.dataset.workspace,
        "seed": seed,
        "next_round": next_round,
        "next_candidates": n,
        "next_truncated": n - len(slots),
        **{f"kb_{k}": v for k, v in run.results[-1].kb_counts.items()},
    }


def scores_info(s: Scores) -> dict[str, float]:
    """Scores in points (an undefined F as 0; AP only when scored)."""
    out = {
        "precision": 100.0 * s.precision,
        "recall": 100.0 * s.recall,
        "f_score": 100.0 * s.f_score if not math.isnan(s.f_score) else 0.0,
    }
    if s.average_precision is not None:
        out["average_precision"] = 100.0 * s.average_precision
    return out


def test_info(run: LifelongRun) -> dict[str, float]:
    """The test drive's scores (``test_*``) and, when the dataset has one, the seen group's (``test_seen_*``)."""
    info = {f"test_{k}": v for k, v in scores_info(run.evaluate(run.dataset.test.name)).items()}
    seen = run.dataset.test_seen
    if seen is not None:
        info.update({f"test_seen_{k}": v for k, v in scores_info(run.evaluate(seen.name)).items()})
    return info


def slot_truth(run: LifelongRun | None, obs: Observation | None, slots: np.ndarray, max_candidates: int,
               field: str, dtype: type) -> np.ndarray:  # fmt: skip
    """(max_candidates,) per slot, one field of the candidate's ground truth (``is_real``, ``precision``)."""
    if run is None or obs is None:
        raise RuntimeError("LCD env: no drive is observed (call reset(), or the episode has ended)")
    truths = run.truth(obs)
    out: np.ndarray = np.zeros(max_candidates, dtype)
    out[: len(slots)] = [getattr(truths[i], field) for i in slots]
    return out


def render_panel(run: LifelongRun, obs: Observation | None, name: str, seed: int | None) -> np.ndarray:
    """Reference, live frame, change and the detector's map of one frame of drive ``name``."""
    aligned = run.aligned(name)
    prob = obs.prob if obs is not None else predict(run.model, aligned.pairs.ref, aligned.pairs.live)
    change = aligned.pairs.change if aligned.labelled else None
    threshold = run.cfg.threshold
    i = pick_frame(change, prob, threshold)
    title = f"{run.dataset.name} seed {seed}  generation {run.generation}  drive {name} frame {i}"
    return panel(aligned.pairs.ref[i], aligned.pairs.live[i], None if change is None else change[i],
                 prob[i], threshold, title)  # fmt: skip
