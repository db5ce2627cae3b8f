"""Statistics of a campaign's runs: one convention for every campaign.

- :func:`mean_interval` -- the Student-t confidence interval of a mean;
- :func:`log_mean_interval` -- the log-scale (delta-method) t interval of a mean of values
  that cannot be negative: never below 0;
- :func:`describe` -- n, mean with its interval (and which method), std, median,
  percentiles, range of a metric;
- :func:`wilson_interval` -- the Wilson score interval of a proportion (the failure rate);
- :func:`spearman_sensitivity` -- Spearman rank correlation of each parameter with each metric.

Conventions (the same for seed and spec campaigns):

- Only finite values count; infinite ones (a step that never settled) are counted apart
  (``n_infinite``), NaN ones (a diverged run) are left out.
- ``std`` is the sample standard deviation (``ddof = 1``). With one value it is **NaN**
  (the spread of one sample is not estimated, it is unknown), and so is the interval.
- An interval is always the pair ``(lo, hi)``, never a half-width. The interval of a mean
  is ``mean ± t_{(1+c)/2}(n-1) · std / sqrt(n)`` (Student t with n - 1 degrees of freedom,
  ``scipy.stats.t``), ``c`` = 0.95 unless given.
- A metric that cannot be negative (an MSE, a |rudder| percentile, a time, R_a) gets the
  log-scale interval instead: the t interval of ``log(mean)`` with the delta-method
  standard error ``s / (sqrt(n) mean)``, i.e. ``mean · exp(± t s / (sqrt(n) mean))``. It is
  positive, asymmetric the way a right-skewed mean's sampling distribution is, and equal to
  the t interval to first order when ``s / (sqrt(n) mean)`` is small. ``describe`` says
  which was used (``mean_ci95_method``: :data:`T_METHOD` or :data:`LOG_T_METHOD`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from scipy import stats

from auvsim.errors import ConfigError

#: Confidence level of every interval unless given [-].
CONFIDENCE = 0.95
#: ``describe``'s ``mean_ci95_method`` of a metric that may take any sign.
T_METHOD = "Student t"
#: ``describe``'s ``mean_ci95_method`` of a metric that cannot be negative.
LOG_T_METHOD = "log-scale t (delta method)"


def _confidence(confidence: float) -> float:
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"confidence = {confidence!r}: expected 0 < confidence < 1")
    return float(confidence)


def mean_interval(values, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Student-t interval ``(lo, hi)`` of the mean of the finite ``values``.

    ``mean ± t_{(1+c)/2}(n-1) s / sqrt(n)`` with the sample std ``s`` (ddof = 1);
    ``(nan, nan)`` for fewer than two finite values.
    """
    c = _confidence(confidence)
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if x.size < 2:
        return (math.nan, math.nan)
    mean = float(x.mean())
    half = float(stats.t.ppf(0.5 + c / 2, x.size - 1)) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return (mean - half, mean + half)


def log_mean_interval(values, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Log-scale t interval ``(lo, hi)`` of the mean of finite ``values`` that cannot be
    negative: ``mean · exp(± t_{(1+c)/2}(n-1) s / (sqrt(n) mean))`` (the t interval of
    ``log(mean)``, standard error by the delta method), so ``0 <= lo <= mean <= hi``.

    ``(0, 0)`` when every value is 0; ``(nan, nan)`` for fewer than two finite values.
    A negative value is an error (:class:`~auvsim.errors.ConfigError`): the metric was
    declared non-negative and is not.
    """
    c = _confidence(confidence)
    x = np.asarray(values, dtype=float).ravel()
    x = x[np.isfinite(x)]
    if np.any(x < 0):
        raise ConfigError(
            f"log_mean_interval: value {float(x[x < 0][0])!r} < 0: expected a metric that "
            "cannot be negative (use mean_interval for a signed one)"
        )
    if x.size < 2:
        return (math.nan, math.nan)
    mean = float(x.mean())
    if mean == 0.0:
        return (0.0, 0.0)
    spread = float(stats.t.ppf(0.5 + c / 2, x.size - 1)) * float(x.std(ddof=1))
    factor = math.exp(spread / (math.sqrt(x.size) * mean))
    return (mean / factor, mean * factor)


def describe(values, confidence: float = CONFIDENCE, *, non_negative: bool = False) -> dict:
    """Summary of one metric over runs (the module's conventions).

    Parameters
    ----------
    values : iterable of float
    confidence : float
        Level of the mean's interval.
    non_negative : bool
        The metric cannot be negative: its mean's interval is :func:`log_mean_interval`
        (never below 0), else :func:`mean_interval` (Student t).

    Returns
    -------
    dict
        ``n`` (finite values), ``n_infinite``, and, when ``n >= 1``: ``mean``,
        ``mean_ci95`` (``(lo, hi)`` at ``confidence``), ``mean_ci95_method``
        (:data:`T_METHOD` or :data:`LOG_T_METHOD`), ``std`` (ddof = 1; NaN at n = 1),
        ``median``, ``p05``, ``p95`` (linear interpolation, numpy's default), ``min``,
        ``max``. With ``n = 0`` only the two counts.
    """
    x = np.asarray(list(values) if not isinstance(values, np.ndarray) else values, dtype=float)
    x = x.ravel()
    infinite = int(np.isinf(x).sum())
    x = x[np.isfinite(x)]
    out: dict = {"n": int(x.size), "n_infinite": infinite}
    if x.size == 0:
        return out
    interval = log_mean_interval if non_negative else mean_interval
    out.update(
        mean=float(x.mean()),
        mean_ci95=interval(x, confidence),
        mean_ci95_method=LOG_T_METHOD if non_negative else T_METHOD,
        std=float(x.std(ddof=1)) if x.size > 1 else math.nan,
        median=float(np.median(x)),
        p05=float(np.percentile(x, 5)),
        p95=float(np.percentile(x, 95)),
        min=float(x.min()),
        max=float(x.max()),
    )
    return out


def wilson_interval(failures: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval ``(lo, hi)`` of a proportion ``failures / n`` (valid also for 0
    or n failures; Wilson 1927, Newcombe 1998 method 3); ``(nan, nan)`` for n = 0."""
    c = _confidence(confidence)
    if n == 0:
        return (math.nan, math.nan)
    if not 0 <= failures <= n:
        raise ConfigError(f"wilson_interval: failures = {failures} of n = {n}: expected 0..n")
    z = float(stats.norm.ppf(0.5 + c / 2))
    p = failures / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def spearman_sensitivity(
    rows: Sequence[dict], parameters: Iterable[str], metrics: Iterable[str]
) -> dict[str, dict[str, float]]:
    """Spearman rank correlation of each parameter with each metric over ``rows`` (pairs
    where both are finite; NaN with fewer than 3 pairs or a constant column)."""
    metrics = tuple(metrics)
    out: dict[str, dict[str, float]] = {}
    for name in parameters:
        x = np.array([r[name] for r in rows], dtype=float)
        out[name] = {}
        for metric in metrics:
            y = np.array([r[metric] for r in rows], dtype=float)
            ok = np.isfinite(x) & np.isfinite(y)
            if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
                out[name][metric] = math.nan
                continue
            out[name][metric] = float(stats.spearmanr(x[ok], y[ok]).statistic)
    return out
