"""Campaign statistics against published tables and scipy.stats (independent definitions)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from auvsim.errors import ConfigError
from auvsim.experiments.campaign import summarise
from auvsim.experiments.statistics import (
    describe,
    mean_interval,
    spearman_sensitivity,
    wilson_interval,
)

# Two-sided 95 % Student t quantiles t_0.975(df), as printed in any t table (e.g. NIST/SEMATECH
# e-Handbook of Statistical Methods, §1.3.6.7.2, "Critical values of the Student's t
# distribution", column 0.975), 3 decimals.
T_TABLE_975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 7: 2.365, 9: 2.262,
               19: 2.093, 29: 2.045, 100: 1.984}  # fmt: skip


@pytest.mark.parametrize(("df", "t975"), sorted(T_TABLE_975.items()))
def test_the_mean_interval_uses_the_published_t_quantile(df, t975):
    x = np.random.default_rng(df).normal(3.0, 2.0, df + 1)
    lo, hi = mean_interval(x)
    half = t975 * x.std(ddof=1) / math.sqrt(x.size)  # textbook formula, table quantile
    assert (hi - lo) / 2 == pytest.approx(half, rel=5e-4)  # the table's 3 decimals
    assert (lo + hi) / 2 == pytest.approx(x.mean(), rel=1e-12)


def test_the_mean_interval_is_scipys_t_interval():
    x = np.random.default_rng(1).gamma(2.0, 1.5, 25)
    want = stats.t.interval(0.9, x.size - 1, loc=x.mean(), scale=stats.sem(x))
    assert mean_interval(x, 0.9) == pytest.approx(want, rel=1e-12)


def test_describe_of_two_values_and_of_one():
    d = describe([1.0, 3.0, math.nan, math.inf])
    assert d["n"] == 2 and d["n_infinite"] == 1  # NaN (diverged) left out, inf counted apart
    assert d["mean"] == 2.0 and d["min"] == 1.0 and d["max"] == 3.0 and d["median"] == 2.0
    assert d["std"] == pytest.approx(math.sqrt(2.0))  # sample std of (1, 3)
    # t_0.975(1) = 12.7062 (any t table), not the normal 1.96; the interval is (lo, hi)
    lo, hi = d["mean_ci95"]
    assert (lo, hi) == pytest.approx((2.0 - 12.7062, 2.0 + 12.7062), rel=1e-5)
    one = describe([5.0])
    assert one["mean"] == 5.0 and math.isnan(one["std"])  # the documented convention
    assert all(math.isnan(v) for v in one["mean_ci95"])
    assert describe([]) == {"n": 0, "n_infinite": 0}


def test_percentiles_are_numpys_linear_interpolation():
    x = np.arange(1.0, 21.0)
    d = describe(x)
    assert d["p05"] == pytest.approx(1.95) and d["p95"] == pytest.approx(19.05)


# Newcombe, R. G. (1998) Two-sided confidence intervals for the single proportion: comparison
# of seven methods. Statistics in Medicine 17, 857-872, Table II, method 3 (Wilson score,
# no continuity correction).
NEWCOMBE_WILSON = [((81, 263), (0.2553, 0.3662)), ((15, 148), (0.0624, 0.1605)),
                   ((0, 20), (0.0, 0.1611)), ((1, 29), (0.0061, 0.1718))]  # fmt: skip


@pytest.mark.parametrize(("counts", "interval"), NEWCOMBE_WILSON)
def test_wilson_interval_matches_newcombe(counts, interval):
    assert wilson_interval(*counts) == pytest.approx(interval, abs=1e-4)


def test_wilson_interval_bad_counts():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ConfigError, match="failures = 5 of n = 3"):
        wilson_interval(5, 3)
    with pytest.raises(ConfigError, match="confidence"):
        mean_interval([1.0, 2.0], 1.5)


def test_spearman_is_scipys_on_the_finite_pairs():
    rng = np.random.default_rng(3)
    rows = [{"p": float(v), "m": float(v) ** 3 + rng.normal()} for v in rng.uniform(0, 2, 30)]
    rows[4]["m"] = math.inf  # left out, as a step that never settled
    rho = spearman_sensitivity(rows, ["p"], ["m"])["p"]["m"]
    keep = [r for r in rows if math.isfinite(r["m"])]
    want = stats.spearmanr([r["p"] for r in keep], [r["m"] for r in keep]).statistic
    assert rho == pytest.approx(want, rel=1e-12)
    constant = [{"p": 1.0, "m": float(i)} for i in range(5)]
    assert math.isnan(spearman_sensitivity(constant, ["p"], ["m"])["p"]["m"])


def test_the_summary_counts_diverged_runs_as_failures():
    from auvsim.runs.metrics import VALUE_METRICS

    rows = [{"diverged": False, **dict.fromkeys(VALUE_METRICS, float(i))} for i in range(4)]
    rows.append({"diverged": True, **dict.fromkeys(VALUE_METRICS, math.nan)})
    s = summarise(rows)
    assert (s["runs"], s["completed"], s["diverged"]) == (5, 4, 1)
    assert s["failure_rate"] == 0.2
    assert s["failure_rate_ci95"] == wilson_interval(1, 5)
    assert s["metrics"]["yaw_mse_rad2"]["mean"] == 1.5


# A right-skewed non-negative sample whose Student-t interval reaches below 0:
# mean 2, s = sqrt(20) = 4.472, t_0.975(4) = 2.776 (any t table), half-width 5.552.
SKEWED = [0.0, 0.0, 0.0, 0.0, 10.0]


def test_the_t_interval_of_a_skewed_sample_goes_negative():
    lo, hi = mean_interval(SKEWED)
    assert lo == pytest.approx(2.0 - 2.776 * math.sqrt(20.0) / math.sqrt(5.0), rel=5e-4)
    assert lo < 0  # the defect: an MSE or a time cannot be negative


def test_the_log_scale_interval_by_hand():
    """mean · exp(± t s / (sqrt(n) mean)) with the table's t_0.975(4) = 2.776."""
    from auvsim.experiments.statistics import log_mean_interval

    factor = math.exp(2.776 * math.sqrt(20.0) / (math.sqrt(5.0) * 2.0))
    lo, hi = log_mean_interval(SKEWED)
    assert (lo, hi) == pytest.approx((2.0 / factor, 2.0 * factor), rel=2e-3)
    assert 0 < lo < 2.0 < hi
    # independent: the t interval of log(mean), standard error s / (sqrt(n) mean), by scipy
    x = np.random.default_rng(7).lognormal(0.0, 1.0, 12)
    se_log = x.std(ddof=1) / (math.sqrt(x.size) * x.mean())
    want = stats.t.interval(0.9, x.size - 1, loc=math.log(x.mean()), scale=se_log)
    assert log_mean_interval(x, 0.9) == pytest.approx(tuple(np.exp(want)), rel=1e-12)
    assert log_mean_interval([0.0, 0.0, 0.0]) == (0.0, 0.0)
    assert all(math.isnan(v) for v in log_mean_interval([3.0]))
    with pytest.raises(ConfigError, match="cannot be negative"):
        log_mean_interval([1.0, -0.5])


def test_describe_says_which_interval_and_a_non_negative_one_stays_non_negative():
    signed, positive = describe(SKEWED), describe(SKEWED, non_negative=True)
    assert signed["mean_ci95_method"] == "Student t" and signed["mean_ci95"][0] < 0
    assert positive["mean_ci95_method"] == "log-scale t (delta method)"
    assert positive["mean_ci95"][0] > 0 and positive["mean"] == 2.0


def test_the_log_scale_interval_covers_a_skewed_mean_at_its_level():
    """Coverage by simulation of exponential samples of n = 10 (true mean 1): the log-scale
    interval's lower end is never negative and it covers at least as often as the t one
    (a few hundred draws; the measured rates are on docs/campaigns.md)."""
    from auvsim.experiments.statistics import log_mean_interval

    rng = np.random.default_rng(11)
    hits_log = hits_t = 0
    draws = 400
    for _ in range(draws):
        x = rng.exponential(1.0, 10)
        lo, hi = log_mean_interval(x)
        assert lo >= 0
        hits_log += lo <= 1.0 <= hi
        a, b = mean_interval(x)
        hits_t += a <= 1.0 <= b
    assert hits_log >= hits_t and 0.88 <= hits_log / draws <= 0.99


def test_every_campaign_summary_metric_is_non_negative_and_gets_the_log_interval():
    from auvsim.experiments.campaign import NON_NEGATIVE_METRICS, SUMMARY_METRICS

    assert set(SUMMARY_METRICS) == NON_NEGATIVE_METRICS  # each metric classified
    rows = [{"diverged": False, **dict.fromkeys(SUMMARY_METRICS, v)} for v in SKEWED]
    for s in summarise(rows)["metrics"].values():
        assert s["mean_ci95_method"] == "log-scale t (delta method)"
        assert s["mean_ci95"][0] > 0


def test_the_log_scale_interval_leaves_out_what_is_not_finite():
    """[1, nan, 2, inf, 3] is [1, 2, 3]: mean 2, s = 1, t_0.975(2) = 4.303 (table)."""
    from auvsim.experiments.statistics import log_mean_interval

    factor = math.exp(4.303 * 1.0 / (math.sqrt(3.0) * 2.0))
    lo, hi = log_mean_interval([1.0, math.nan, 2.0, math.inf, 3.0])
    assert (lo, hi) == pytest.approx((2.0 / factor, 2.0 * factor), rel=1e-3)
    assert all(math.isnan(v) for v in log_mean_interval([math.nan, 4.0, -math.inf]))
