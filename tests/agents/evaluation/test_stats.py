"""agents.evaluation.stats against scipy.stats (permutation_test, bootstrap) and against Holm's procedure by hand."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from scipy import stats as sps

from agents.evaluation.stats import (
    bootstrap_ci,
    cluster_differences,
    cluster_of,
    compare_to_reference,
    gap_share,
    holm,
    sign_flip_p,
    t_interval,
)

ARRAYS = [
    np.array([1.0, -1.0, 1.0, -1.0]),
    np.array([2.5, 0.5, -0.25, 1.75, 3.0, 0.0, 1.25]),
    np.array([1.0, 1.0, 1.0, 2.0, -2.0, 3.0, -1.0, 0.5, 0.5, 4.0]),  # ties among |differences|
    np.random.default_rng(3).normal(0.8, 2.0, 16),
]

T1 = math.tan(0.475 * math.pi)  # t(1, 0.975) = tan(pi (p - 1/2)), Cauchy's quantile: 12.7062
T2 = 0.95 / math.sqrt(2 * 0.975 * 0.025)  # t(2, 0.975) = (2p - 1) / sqrt(2 p (1 - p)): 4.3027


def _rng_kw(fn, seed: int) -> dict:
    """scipy >= 1.15 calls the generator ``rng``; older versions ``random_state``."""
    name = "rng" if "rng" in inspect.signature(fn).parameters else "random_state"
    return {name: np.random.default_rng(seed)}


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


@pytest.mark.parametrize("d", ARRAYS, ids=lambda d: f"n{len(d)}")
def test_exact_sign_flip_matches_scipy_permutation_test(d):
    one = sps.permutation_test((d,), _mean, permutation_type="samples", n_resamples=np.inf)
    assert sign_flip_p(d) == pytest.approx(one.pvalue, rel=1e-12)
    x = np.linspace(
        40.0, 50.0, len(d)
    )  # the paired form: permuting within pairs flips each difference's sign
    two = sps.permutation_test(
        (x + d, x),
        lambda a, b, axis=-1: np.mean(a - b, axis=axis),
        permutation_type="samples",
        n_resamples=np.inf,
    )
    assert sign_flip_p(d) == pytest.approx(two.pvalue, rel=1e-12)


def test_exact_sign_flip_by_hand():
    assert sign_flip_p(np.ones(8)) == pytest.approx(
        2 / 256
    )  # only the all-plus and all-minus patterns reach 1
    assert sign_flip_p(np.zeros(5)) == 1.0
    assert sign_flip_p([0.3]) == 1.0  # one cluster: +0.3 and -0.3 are as far from 0
    assert sign_flip_p([1.0, 2.0, 3.0]) == pytest.approx(2 / 8)
    assert sign_flip_p(-np.arange(1.0, 5.0)) == sign_flip_p(np.arange(1.0, 5.0))  # two-sided
    assert math.isnan(sign_flip_p([]))


def test_monte_carlo_sign_flip_agrees_with_exact_and_scipy():
    d = np.random.default_rng(5).normal(0.5, 1.5, 18)
    exact = sign_flip_p(d, exact_max=18)
    mc = sign_flip_p(d, n_draws=40000, seed=1)  # 18 > 16 clusters: Monte Carlo
    ref = sps.permutation_test(
        (d,), _mean, permutation_type="samples", n_resamples=40000, **_rng_kw(sps.permutation_test, 2)
    )
    assert 0.02 < exact < 0.5
    se = math.sqrt(exact * (1 - exact) / 40000)
    assert abs(mc - exact) < 4 * se and abs(mc - ref.pvalue) < 6 * se
    assert sign_flip_p(d, n_draws=40000, seed=1) == mc  # seeded
    assert sign_flip_p(d, n_draws=40000, seed=2) != mc


def test_monte_carlo_sign_flip_has_the_plus_one_correction():
    d = np.arange(1.0, 41.0)  # 40 positive differences: no random pattern of 2^40 reaches their mean
    assert sign_flip_p(d, n_draws=999) == pytest.approx(1 / 1000)
    assert sign_flip_p(np.zeros(30), n_draws=99) == 1.0  # every pattern ties: (99 + 1) / (99 + 1)


@pytest.mark.parametrize(
    ("bad", "message"),
    [(np.ones((2, 2)), "1-d array"), ([1.0, np.nan], "finite differences, got \\[nan\\]")],
)
def test_sign_flip_refuses_bad_input(bad, message):
    with pytest.raises(ValueError, match=message):
        sign_flip_p(bad)
    with pytest.raises(ValueError, match="n_draws must be >= 1, got 0"):
        sign_flip_p(np.ones(20), n_draws=0)


def test_holm_by_hand():
    # sorted: 0.005 x 4 = 0.02, 0.01 x 3 = 0.03, 0.03 x 2 = 0.06, 0.04 x 1 = 0.04 -> max(0.06, 0.04)
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm([0.5, 0.6]) == pytest.approx([1.0, 1.0])  # capped at 1
    assert holm([0.2]) == [0.2]
    out = holm([0.01, math.nan, 0.02])  # NaN is not part of the family: k = 2
    assert out[0] == pytest.approx(0.02) and math.isnan(out[1]) and out[2] == pytest.approx(0.02)
    assert holm([]) == []
    with pytest.raises(ValueError, match="p-values must be in \\[0, 1\\], got \\[1.5\\]"):
        holm([0.1, 1.5])


SKEWED = [np.random.default_rng(s).normal(0.5, 1.5, 12) ** 3 for s in range(4)]


@pytest.mark.parametrize(("method", "scipy_method"), [("bca", "BCa"), ("percentile", "percentile")])
@pytest.mark.parametrize("d", SKEWED, ids=lambda d: f"{d[0]:.2f}")
def test_bootstrap_interval_matches_scipy(d, method, scipy_method):
    ref = sps.bootstrap(
        (d,), _mean, n_resamples=20000, method=scipy_method, **_rng_kw(sps.bootstrap, 100)
    ).confidence_interval
    lo, hi = bootstrap_ci(
        d, n_resamples=20000, method=method, seed=1
    )  # other draws: agreement up to MC error
    width = ref.high - ref.low
    assert abs(lo - ref.low) < 0.1 * width and abs(hi - ref.high) < 0.1 * width
    assert bootstrap_ci(d, n_resamples=20000, method=method, seed=1) == (lo, hi)  # seeded


def test_bca_is_not_the_percentile_interval_on_skewed_differences():
    d = SKEWED[0]
    bca, pct = bootstrap_ci(d, n_resamples=20000), bootstrap_ci(d, n_resamples=20000, method="percentile")
    assert abs(bca[0] - pct[0]) > 0.05 * (pct[1] - pct[0])
    assert bca[0] < d.mean() < bca[1]


def test_bootstrap_degenerate_and_bad_input():
    assert bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0)  # BCa undefined: the percentile interval, a point
    assert all(math.isnan(v) for v in bootstrap_ci([1.0]))
    with pytest.raises(ValueError, match="method must be 'bca' or 'percentile', got 'basic'"):
        bootstrap_ci([1.0, 2.0], method="basic")
    with pytest.raises(ValueError, match="level must be in \\(0, 1\\), got 95"):
        bootstrap_ci([1.0, 2.0], level=95)


def test_clusters_average_the_two_datasets_of_a_room_and_seed():
    assert cluster_of("LR-1", 0) == cluster_of("LR-2", 0) == ("LR", 0)
    assert cluster_of("CR-2", 3) == ("CR", 3)
    with pytest.raises(ValueError, match="'<workspace code>-<group>'.*got 'living_room'"):
        cluster_of("living_room", 0)
    ref = {("LR-1", 0): 40.0, ("LR-2", 0): 50.0, ("LR-1", 1): 30.0, ("CR-1", 0): 20.0}
    agent = {("LR-1", 0): 42.0, ("LR-2", 0): 46.0, ("LR-1", 1): 31.0, ("OF-1", 0): 99.0}
    assert cluster_differences(agent, ref) == {
        ("LR", 0): -1.0,
        ("LR", 1): 1.0,
    }  # (2 - 4) / 2; OF, CR unpaired


def test_compare_to_reference_tests_clusters_and_corrects_for_the_agents():
    rng = np.random.default_rng(0)
    keys = [(f"{c}-{g}", s) for c in ("LR", "KT", "OF", "CR") for g in (1, 2) for s in range(3)]
    ref = {k: float(rng.normal(40, 3)) for k in keys}
    better = {k: v + 2.0 + float(rng.normal(0, 0.5)) for k, v in ref.items()}
    same = {k: v + float(rng.normal(0, 0.5)) for k, v in ref.items()}
    res = compare_to_reference({"paper": ref, "better": better, "same": same}, "paper")
    assert list(res) == ["better", "same"]
    b, s = res["better"], res["same"]
    assert b.clusters == s.clusters == 12
    d = np.array(list(cluster_differences(better, ref).values()))
    assert b.mean == pytest.approx(d.mean()) and b.ci_low < b.mean < b.ci_high and b.ci_low > 0
    assert b.p == pytest.approx(2 / 2**12)  # every cluster better: exact over 4096 patterns
    assert b.p == sign_flip_p(d) and (b.ci_low, b.ci_high) == bootstrap_ci(d)
    assert [b.p_holm, s.p_holm] == pytest.approx(holm([b.p, s.p]))
    assert s.p > 0.05
    with pytest.raises(ValueError, match="reference agent 'oracle' has no episodes; agents: paper, better"):
        compare_to_reference({"paper": ref, "better": better}, "oracle")


def test_holm_runs_within_each_family():
    rng = np.random.default_rng(1)
    keys = [(f"{c}-1", s) for c in ("LR", "KT", "OF") for s in range(2)]
    ref = {k: float(rng.normal(40, 3)) for k in keys}
    agents = {name: {k: v + shift + float(rng.normal(0, 0.3)) for k, v in ref.items()}
              for name, shift in (("a", 1.0), ("b", 0.2), ("c", 2.0))}  # fmt: skip
    one = compare_to_reference({"paper": ref, **agents}, "paper")
    two = compare_to_reference({"paper": ref, **agents}, "paper", families={"a": "learned", "b": "learned"})
    p = {a: one[a].p for a in agents}
    assert [two["a"].p_holm, two["b"].p_holm] == pytest.approx(holm([p["a"], p["b"]]))
    assert two["c"].p_holm == pytest.approx(p["c"])  # unnamed: a family of its own, here of one
    assert [one[a].p_holm for a in agents] == pytest.approx(holm(list(p.values())))
    assert two["a"].p_holm < one["a"].p_holm  # a smaller family, a smaller correction


def test_gap_share_by_hand():
    # clusters' gains: agent 1 and 3, control 4 and 4 -> share 2 / 4; the four equally likely resamples of
    # two clusters give 1/4, 2/4, 2/4, 3/4, so the percentile interval's 2.5 % and 97.5 % ends are 1/4 and 3/4
    res = gap_share([1.0, 3.0], [4.0, 4.0], n_resamples=20000, method="percentile")
    assert (res.clusters, res.agent_gain, res.control_gain, res.share) == (2, 2.0, 4.0, 0.5)
    assert (res.ci_low, res.ci_high) == (0.25, 0.75)
    d = np.random.default_rng(4).normal(1.0, 2.0, 9)
    same = gap_share(d, d)  # the agent is the control: one resample for both means gives exactly 1
    assert same.share == pytest.approx(1.0) and same.ci_low == pytest.approx(1.0) == same.ci_high
    half = gap_share(d / 2, d)
    assert half.share == pytest.approx(0.5) and half.ci_low == pytest.approx(0.5) == half.ci_high
    assert math.isnan(gap_share([1.0], [2.0]).ci_low) and gap_share([1.0], [2.0]).share == 0.5
    assert math.isnan(gap_share([1.0, 2.0], [1.0, -1.0]).share)  # no gap to close
    below = gap_share([1.0, 2.0], [-1.0, -2.0])  # the control below the reference: no gap either, not +1
    assert math.isnan(below.share) and math.isnan(below.ci_low) and below.control_gain == -1.5
    assert gap_share([], []).clusters == 0
    with pytest.raises(ValueError, match="paired differences, got 2 and 3 clusters"):
        gap_share([1.0, 2.0], [1.0, 2.0, 3.0])


@pytest.mark.parametrize(("method", "scipy_method"), [("bca", "BCa"), ("percentile", "percentile")])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gap_share_interval_matches_scipy_paired_bootstrap(seed, method, scipy_method):
    rng = np.random.default_rng(seed)
    control = rng.normal(3.0, 1.0, 12)
    agent = 0.4 * control + rng.normal(0.0, 0.8, 12) ** 3  # skewed, correlated with the control's gain

    def ratio(a, c, axis=-1):
        return np.mean(a, axis=axis) / np.mean(c, axis=axis)

    ref = sps.bootstrap((agent, control), ratio, paired=True, n_resamples=20000, method=scipy_method,
                        **_rng_kw(sps.bootstrap, 100)).confidence_interval  # fmt: skip
    res = gap_share(agent, control, n_resamples=20000, method=method, seed=1)
    width = ref.high - ref.low
    assert res.share == pytest.approx(agent.mean() / control.mean())
    assert abs(res.ci_low - ref.low) < 0.1 * width and abs(res.ci_high - ref.high) < 0.1 * width
    assert gap_share(agent, control, n_resamples=20000, method=method, seed=1) == res  # seeded


def test_t_interval_by_hand_and_against_scipy():
    # [1, 2, 4]: mean 7/3, sd sqrt(7/3) -> half width T2 * 1.5275 / sqrt(3) = 3.7946
    lo, hi = t_interval([1.0, 2.0, 4.0])
    half = T2 * math.sqrt(7 / 3) / math.sqrt(3)
    assert (lo, hi) == pytest.approx((7 / 3 - half, 7 / 3 + half), abs=1e-12)
    assert (lo, hi) == pytest.approx((-1.4613, 6.1280), abs=1e-4)
    # [0.5, 1.5]: mean 1, sd sqrt(1/2) -> 1 -+ T1 sqrt(1/2) / sqrt(2) = 1 -+ T1 / 2
    assert t_interval([0.5, 1.5]) == pytest.approx((1 - T1 / 2, 1 + T1 / 2), abs=1e-12)
    for d in (np.array([0.5, 1.5]), np.array([1.0, 2.0, 4.0]), *ARRAYS):
        ref = sps.t.interval(0.95, len(d) - 1, loc=d.mean(), scale=sps.sem(d))
        assert t_interval(d) == pytest.approx(ref, abs=1e-12)
        assert t_interval(d, 0.9) == pytest.approx(
            sps.t.interval(0.9, len(d) - 1, loc=d.mean(), scale=sps.sem(d)), abs=1e-12
        )
    assert all(math.isnan(v) for v in (*t_interval([3.0]), *t_interval([])))  # none for fewer than two
    assert t_interval([2.0, 2.0, 2.0]) == (2.0, 2.0)
    with pytest.raises(ValueError, match="confidence level"):
        t_interval([1.0, 2.0], level=1.0)
