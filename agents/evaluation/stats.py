"""Paired statistics of a comparison over clusters: sign-flip test, Holm's correction, bootstrap intervals.

A cluster is a room and a seed: the datasets ``XX-1`` and ``XX-2`` of one
workspace code and seed share the room and its generation-1 detector, so
their episodes are not independent. Differences between an agent and the
reference are taken per (dataset, seed), averaged within each cluster, and
the clusters are the units of every test here.

- :func:`sign_flip_p`: the paired sign-flip permutation test of the mean
  difference, two-sided (``P(|mean*| >= |mean|)`` under random signs); exact
  over all ``2^n`` sign patterns for ``n <= 16``, otherwise Monte Carlo with
  the +1 correction, ``(b + 1) / (m + 1)``.
- :func:`holm`: Holm's step-down adjustment of a family of p-values.
- :func:`bootstrap_ci`: the paired bootstrap interval of the mean difference
  over clusters, BCa by default (bias-corrected and accelerated, Efron and
  Tibshirani 1993, 14.3), percentile on request.
- :func:`t_interval`: Student's t interval of a mean, for a handful of
  clusters (2 or 3, where the bootstrap's intervals are far too narrow).
- :func:`compare_to_reference`: all of them for every agent against one reference.
- :func:`gap_share`: the share of a control's gain over the reference that
  an agent's gain is, with its paired bootstrap interval over clusters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "EXACT_MAX",
    "GapShare",
    "PairedResult",
    "bootstrap_ci",
    "cluster_differences",
    "cluster_of",
    "compare_to_reference",
    "gap_share",
    "holm",
    "sign_flip_p",
    "t_interval",
]

EXACT_MAX = 16  # clusters up to which the sign-flip test enumerates every pattern (2^16 = 65,536)

Cluster = tuple[str, int]  # (workspace code, seed)
EpisodeKey = tuple[str, int]  # (dataset, seed)


def cluster_of(dataset: str, seed: int) -> Cluster:
    """The cluster of a (dataset, seed) episode: ``("LR", 0)`` for ``("LR-1", 0)`` and ``("LR-2", 0)``."""
    code, sep, group = dataset.rpartition("-")
    if not sep or not code or not group.isdigit():
        raise ValueError(f"dataset name must be '<workspace code>-<group>' (e.g. 'LR-1'), got {dataset!r}")
    return code, int(seed)


def cluster_differences(
    scores: Mapping[EpisodeKey, float], reference: Mapping[EpisodeKey, float]
) -> dict[Cluster, float]:
    """``scores - reference`` per (dataset, seed) both hold, averaged within each cluster; sorted by cluster."""
    by_cluster: dict[Cluster, list[float]] = {}
    for (dataset, seed), value in scores.items():
        if (dataset, seed) in reference:
            diff = float(value) - float(reference[(dataset, seed)])
            by_cluster.setdefault(cluster_of(dataset, seed), []).append(diff)
    return {c: float(np.mean(v)) for c, v in sorted(by_cluster.items())}


def _as_1d(diff: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    d = np.asarray(diff, np.float64)
    if d.ndim != 1:
        raise ValueError(f"{what} needs a 1-d array of differences, got shape {d.shape}")
    if not np.isfinite(d).all():
        raise ValueError(f"{what} needs finite differences, got {d[~np.isfinite(d)][:3].tolist()}")
    return d


def sign_flip_p(
    diff: Sequence[float] | np.ndarray, n_draws: int = 20000, seed: int = 0, exact_max: int = EXACT_MAX
) -> float:
    """Two-sided p of the paired sign-flip test of ``mean(diff) = 0``; NaN for no differences.

    Exact for ``len(diff) <= exact_max``; otherwise ``n_draws`` random sign
    patterns (seeded by ``seed``) and ``(b + 1) / (n_draws + 1)``, where ``b``
    counts the patterns whose ``|mean|`` reaches the observed one.
    """
    d = _as_1d(diff, "sign_flip_p")
    n = len(d)
    if n == 0:
        return math.nan
    if n_draws < 1:
        raise ValueError(f"n_draws must be >= 1, got {n_draws}")
    observed = abs(d.mean())
    tol = 1e-10 * float(np.abs(d).mean())  # ties up to rounding count as reaching the observed mean
    if n <= exact_max:
        signs = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1) * 2.0 - 1.0
        return float(np.mean(np.abs(signs @ d) / n >= observed - tol))
    rng = np.random.default_rng(seed)
    b = 0
    for start in range(0, n_draws, 4096):  # chunks bound the memory at 4096 x n signs
        signs = rng.integers(0, 2, size=(min(4096, n_draws - start), n)) * 2.0 - 1.0
        b += int(np.count_nonzero(np.abs(signs @ d) / n >= observed - tol))
    return (b + 1) / (n_draws + 1)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the input order; NaN entries stay NaN and are not counted.

    With the k finite p-values sorted, ``p_(1) <= ... <= p_(k)``, the adjusted
    ``p_(i)`` is ``max_{j <= i} min(1, (k - j + 1) p_(j))``.
    """
    p = np.asarray(p_values, np.float64)
    if p.ndim != 1:
        raise ValueError(f"holm needs a 1-d sequence of p-values, got shape {p.shape}")
    finite = ~np.isnan(p)
    bad = p[finite][(p[finite] < 0) | (p[finite] > 1)]
    if len(bad):
        raise ValueError(f"p-values must be in [0, 1], got {bad.tolist()}")
    out = np.full(len(p), math.nan)
    idx = np.flatnonzero(finite)
    order = idx[np.argsort(p[idx], kind="stable")]
    k = len(order)
    scaled = np.minimum(1.0, (k - np.arange(k)) * p[order])
    out[order] = np.maximum.accumulate(scaled)
    return out.tolist()


def _bca_levels(theta: float, boot: np.ndarray, jack: np.ndarray, alpha: float) -> np.ndarray | None:
    """BCa's percentile levels of the two ends; None where they are undefined (a degenerate bootstrap).

    ``theta`` is the estimate, ``boot`` its bootstrap replicates and ``jack``
    its leave-one-cluster-out values (which give the acceleration).
    """
    from scipy.special import ndtr, ndtri

    z0 = ndtri((np.count_nonzero(boot < theta) + np.count_nonzero(boot <= theta)) / (2 * len(boot)))
    u = jack.mean() - jack
    den = 6.0 * float((u**2).sum()) ** 1.5
    if den == 0.0 or not np.isfinite(z0):
        return None
    accel = float((u**3).sum()) / den
    z = ndtri(np.array([alpha / 2, 1 - alpha / 2]))
    levels = ndtr(z0 + (z0 + z) / (1 - accel * (z0 + z)))
    return levels if np.isfinite(levels).all() else None


def _check_bootstrap(level: float, n_resamples: int, method: str) -> None:
    if method not in ("bca", "percentile"):
        raise ValueError(f"bootstrap method must be 'bca' or 'percentile', got {method!r}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"confidence level must be in (0, 1), got {level}")
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be >= 1, got {n_resamples}")


def _interval(
    theta: float, boot: np.ndarray, jack: np.ndarray, level: float, method: str
) -> tuple[float, float]:
    """The ``level`` interval from the bootstrap replicates: BCa (percentile where it is undefined) or percentile."""
    alpha = 1.0 - level
    levels = _bca_levels(theta, boot, jack, alpha) if method == "bca" else None
    if levels is None:
        levels = np.array([alpha / 2, 1 - alpha / 2])
    lo, hi = np.percentile(boot, 100 * levels)
    return float(lo), float(hi)


def bootstrap_ci(
    diff: Sequence[float] | np.ndarray,
    level: float = 0.95,
    n_resamples: int = 10000,
    seed: int = 0,
    method: str = "bca",
) -> tuple[float, float]:
    """The bootstrap ``level`` interval of ``mean(diff)``, resampling the clusters with replacement.

    ``method`` is ``"bca"`` (the default; where BCa is undefined, as for
    differences that are all equal, it falls back to the percentile interval)
    or ``"percentile"``. NaN for fewer than two differences.
    """
    _check_bootstrap(level, n_resamples, method)
    d = _as_1d(diff, "bootstrap_ci")
    if len(d) < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    boot = d[rng.integers(0, len(d), size=(n_resamples, len(d)))].mean(axis=1)
    jack = (d.sum() - d) / (len(d) - 1)  # leave-one-out means
    return _interval(float(d.mean()), boot, jack, level, method)


def t_interval(values: Sequence[float] | np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Student's t ``level`` interval of ``mean(values)``: ``mean -+ t_{n-1, (1 + level) / 2} sd / sqrt(n)``.

    ``sd`` is the sample standard deviation (``n - 1``); NaN for fewer than
    two values. Exact for normal values of unknown variance, whatever ``n``;
    the bootstrap's intervals over 2 or 3 clusters cover far less than they
    claim (a resample of 2 clusters has 3 distinct means).
    """
    from scipy.stats import t

    if not 0.0 < level < 1.0:
        raise ValueError(f"confidence level must be in (0, 1), got {level}")
    d = _as_1d(values, "t_interval")
    n = len(d)
    if n < 2:
        return math.nan, math.nan
    half = float(t.ppf((1.0 + level) / 2, n - 1)) * float(d.std(ddof=1)) / math.sqrt(n)
    mean = float(d.mean())
    return mean - half, mean + half


def _ratio_of_means(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` elementwise, NaN where ``den`` is 0 (a ratio of mean gaps that does not exist)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den != 0.0, num / np.where(den != 0.0, den, 1.0), math.nan)


@dataclass(frozen=True)
class GapShare:
    """How much of the control's gain over the reference an agent's gain is, over paired clusters."""

    clusters: int  # clusters in which the agent, the control and the reference all have episodes
    agent_gain: float  # mean over those clusters of (agent - reference)
    control_gain: float  # mean over those clusters of (control - reference)
    share: float  # agent_gain / control_gain (NaN where control_gain is not above 0 or there are no clusters)
    ci_low: float  # paired bootstrap interval of ``share`` (NaN for fewer than two clusters)
    ci_high: float


def gap_share(
    agent_diff: Sequence[float] | np.ndarray,
    control_diff: Sequence[float] | np.ndarray,
    level: float = 0.95,
    n_resamples: int = 10000,
    seed: int = 0,
    method: str = "bca",
) -> GapShare:
    """The share of the control's gap that the agent closes: ``mean(agent_diff) / mean(control_diff)``.

    ``agent_diff[i]`` and ``control_diff[i]`` are cluster ``i``'s differences
    from the reference (agent minus reference, control minus reference). The
    interval is the paired bootstrap over clusters: each resample draws
    clusters with replacement and takes both means over the *same* draw, so
    what the two have in common (the reference's luck in a cluster) cancels;
    BCa by default (jackknife over clusters), percentile on request or where
    BCa is undefined. Resamples whose control mean is 0 are left out. Where the control's mean gain is not
    above 0 there is no gap to close: share and interval are NaN.
    """
    _check_bootstrap(level, n_resamples, method)
    a, c = _as_1d(agent_diff, "gap_share"), _as_1d(control_diff, "gap_share")
    if a.shape != c.shape:
        raise ValueError(f"gap_share needs paired differences, got {len(a)} and {len(c)} clusters")
    n = len(a)
    if n == 0:
        return GapShare(0, math.nan, math.nan, math.nan, math.nan, math.nan)
    if not c.mean() > 0.0:  # no gap to close: the control is not above the reference
        return GapShare(n, float(a.mean()), float(c.mean()), math.nan, math.nan, math.nan)
    share = float(_ratio_of_means(np.array(a.mean()), np.array(c.mean())))
    ci = (math.nan, math.nan)
    if n >= 2 and not math.isnan(share):
        idx = np.random.default_rng(seed).integers(0, n, size=(n_resamples, n))
        boot = _ratio_of_means(a[idx].mean(axis=1), c[idx].mean(axis=1))
        jack = _ratio_of_means((a.sum() - a) / (n - 1), (c.sum() - c) / (n - 1))
        ci = _interval(share, boot[np.isfinite(boot)], jack, level, method)
    return GapShare(n, float(a.mean()), float(c.mean()), share, *ci)


@dataclass(frozen=True)
class PairedResult:
    """One agent against the reference over clusters."""

    clusters: int  # clusters in which both have at least one episode
    mean: float  # mean over clusters of the within-cluster mean difference (agent - reference)
    ci_low: float  # bootstrap interval of ``mean`` (NaN for fewer than two clusters)
    ci_high: float
    p: float  # two-sided sign-flip p over the clusters (NaN for none)
    p_holm: float  # ``p`` after Holm's correction over the agents of its family (by default every agent)


def compare_to_reference(
    scores: Mapping[str, Mapping[EpisodeKey, float]],
    reference: str,
    level: float = 0.95,
    seed: int = 0,
    method: str = "bca",
    families: Mapping[str, str] | None = None,
) -> dict[str, PairedResult]:
    """Every agent of ``scores`` but ``reference`` against it: ``{agent: PairedResult}``, in ``scores``' order.

    ``scores[agent][(dataset, seed)]`` is an episode's score. Holm's
    correction runs within each family of ``families`` (``{agent: family}``,
    e.g. learned agents apart from controls; default: one family of every
    agent), over the agents that share at least one cluster with the reference.
    """
    if reference not in scores:
        raise ValueError(f"reference agent {reference!r} has no episodes; agents: {', '.join(scores)}")
    rows: dict[str, tuple[int, float, tuple[float, float], float]] = {}
    for agent, values in scores.items():
        if agent == reference:
            continue
        d = np.array(list(cluster_differences(values, scores[reference]).values()))
        mean = float(d.mean()) if len(d) else math.nan
        ci = bootstrap_ci(d, level, seed=seed, method=method)
        rows[agent] = (len(d), mean, ci, sign_flip_p(d, seed=seed))
    family = {a: (families or {}).get(a, "") for a in rows}
    adjusted: dict[str, float] = {}
    for name in dict.fromkeys(family.values()):
        members = [a for a in rows if family[a] == name]
        adjusted.update(zip(members, holm([rows[a][3] for a in members]), strict=True))
    return {
        agent: PairedResult(n, mean, ci[0], ci[1], p, adjusted[agent])
        for agent, (n, mean, ci, p) in rows.items()
    }
