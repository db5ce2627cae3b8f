"""Seeded noise sources for the steering experiments (paper §5.1, docs/design.md §6).

Three sample distributions and one time-domain process:

- :class:`Gaussian` -- normal samples of a given mean and variance;
- :class:`MomentMatched` -- non-Gaussian samples with a given mean, variance, skewness and
  (non-excess, normal = 3) kurtosis, from the Johnson system fitted by moment matching
  (S_U above the lognormal line of the (skewness², kurtosis) plane, S_B below it,
  lognormal on it, normal at (0, 3)); every pair with ``kurtosis > skewness² + 1`` is
  reachable, the others do not exist;
- :func:`band_limited_white_noise` -- Simulink's *Band-Limited White Noise* block: normal
  samples of variance ``PSD / T_s``, each held for ``T_s``;
- :class:`HeldNoise` -- any of the above, sampled every ``sample_time_s`` and held
  (zero-order hold) in between; ``noise(t_s)`` gives the held value at any time.

Randomness comes only from a :class:`numpy.random.Generator` (or a seed that makes one):
the same seed gives the same samples, bit for bit, whatever the order or grouping of the
queries.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from auvsim.errors import ConfigError

__all__ = [
    "Gaussian",
    "HeldNoise",
    "MomentMatched",
    "band_limited_white_noise",
    "band_limited_samples",
    "lognormal_kurtosis",
    "make_rng",
    "spawn_rngs",
]

# ---------------------------------------------------------------------------------------
# random generators

#: Guard of hold-interval and schedule lookups, in intervals. MuJoCo's time is a sum of
#: physics steps, so the instant t = k T arrives early by rounding (2.5e-9 s at t = 400 s
#: with 1 ms steps, 2.5e-8 of a 0.1 s interval; it grows with the number of steps) and
#: must still land in interval k; 1e-9, the guard before, let 1 ms runs fall one noise
#: sample and 10 ms runs one yaw step (at 400 s) behind (``auvsim bench --convergence``).
INTERVAL_GUARD = 1e-6


def make_rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    """A :class:`numpy.random.Generator` from a seed (int >= 0) or an existing generator.

    ``None`` is refused: every random quantity in auvsim takes an explicit seed
    (docs/design.md §2), so that a run can be repeated bit for bit.
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed = {seed!r}: expected an integer >= 0 or a numpy Generator")
    return np.random.default_rng(int(seed))


def spawn_rngs(seed: int, n: int) -> list[np.random.Generator]:
    """``n`` independent generators derived from one seed (``SeedSequence.spawn``).

    Use one per noise channel (e.g. w1 and w2), so adding a channel never changes the
    samples of the others.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed = {seed!r}: expected an integer >= 0")
    if n < 1:
        raise ConfigError(f"n = {n}: expected >= 1 generators")
    return [
        np.random.Generator(np.random.PCG64(s)) for s in np.random.SeedSequence(int(seed)).spawn(n)
    ]


def _check_finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name} = {value!r}: expected a finite number")
    return value


def _check_variance(variance: float) -> float:
    variance = _check_finite("variance", variance)
    if variance <= 0:
        raise ConfigError(f"variance = {variance!r}: expected > 0")
    return variance


# ---------------------------------------------------------------------------------------
# distributions


@dataclass(frozen=True)
class Gaussian:
    """Normal samples: ``mean + sqrt(variance) * N(0, 1)``.

    Parameters
    ----------
    mean : float
        Mean, in the unit of the noise signal.
    variance : float
        Variance (> 0), in that unit squared.
    """

    mean: float = 0.0
    variance: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "mean", _check_finite("mean", self.mean))
        object.__setattr__(self, "variance", _check_variance(self.variance))

    skewness = 0.0
    kurtosis = 3.0

    def transform(self, z: np.ndarray) -> np.ndarray:
        """Map standard normal draws ``z`` to samples of this distribution."""
        return self.mean + math.sqrt(self.variance) * z

    def sample(self, rng: np.random.Generator, size=None) -> np.ndarray:
        """Draw ``size`` samples (``rng.standard_normal`` then :meth:`transform`)."""
        return self.transform(rng.standard_normal(size))


def _lognormal_w(skewness: float) -> float:
    """``w = exp(sigma²)`` of the lognormal with this skewness: (w-1)(w+2)² = skewness²."""
    b1 = skewness * skewness
    if b1 == 0.0:
        return 1.0
    # (w-1)(w+2)^2 is increasing for w >= 1 and exceeds b1 at w = 1 + b1**(1/3) + b1
    return brentq(lambda w: (w - 1.0) * (w + 2.0) ** 2 - b1, 1.0, 2.0 + b1, xtol=1e-15, rtol=1e-15)


def _lognormal_kurtosis_of_w(w: float) -> float:
    return w**4 + 2.0 * w**3 + 3.0 * w**2 - 3.0


def lognormal_kurtosis(skewness: float) -> float:
    """Kurtosis of the lognormal distribution with this skewness (the S_U / S_B border)."""
    return _lognormal_kurtosis_of_w(_lognormal_w(skewness))


def _su_moments(w: float, omega: float) -> tuple[float, float, float, float]:
    """Mean, variance, skewness, kurtosis of ``sinh((Z - gamma) / delta)``.

    ``w = exp(1/delta²)``, ``omega = gamma / delta`` (Johnson 1949; matches
    ``scipy.stats.johnsonsu(gamma, delta)``).
    """
    sw = math.sqrt(w)
    mean = -sw * math.sinh(omega)
    var = 0.5 * (w - 1.0) * (w * math.cosh(2.0 * omega) + 1.0)
    mu3 = (
        -0.25
        * sw
        * (w - 1.0) ** 2
        * (w * (w + 2.0) * math.sinh(3.0 * omega) + 3.0 * math.sinh(omega))
    )
    mu4 = (
        0.125
        * (w - 1.0) ** 2
        * (
            w**2 * _lognormal_kurtosis_of_w(w) * math.cosh(4.0 * omega)
            + 4.0 * w**2 * (w + 2.0) * math.cosh(2.0 * omega)
            + 3.0 * (2.0 * w + 1.0)
        )
    )
    return mean, var, mu3 / var**1.5, mu4 / var**2


_OMEGA_MAX = 50.0  # beyond this the S_U curve equals its lognormal limit to machine precision


@functools.lru_cache(maxsize=64)
def _fit_su(skewness: float, kurtosis: float) -> tuple[float, float]:
    """(gamma, delta) of the S_U curve with these standardised moments."""

    def kurt(w, om):
        return _su_moments(w, om)[3]

    w_lo = brentq(lambda w: _lognormal_kurtosis_of_w(w) - kurtosis, 1.0, kurtosis, xtol=1e-15)
    # Omega = 0: kurtosis (w^4 + 2 w^2 + 3) / 2 = kurtosis
    w_hi = math.sqrt(math.sqrt(2.0 * kurtosis - 2.0) - 1.0)

    def omega_of_w(w):
        if kurt(w, 0.0) >= kurtosis:
            return 0.0
        if kurt(w, _OMEGA_MAX) <= kurtosis:
            return _OMEGA_MAX
        return brentq(lambda om: kurt(w, om) - kurtosis, 0.0, _OMEGA_MAX, xtol=1e-14)

    if skewness == 0.0:
        w = w_hi
        omega = 0.0
    else:
        b1 = skewness * skewness

        def skew_gap(w):
            return _su_moments(w, omega_of_w(w))[2] ** 2 - b1

        w = brentq(skew_gap, w_lo * (1 + 1e-15), w_hi, xtol=1e-15, rtol=1e-15)
        omega = omega_of_w(w)
    delta = 1.0 / math.sqrt(math.log(w))
    # skewness of sinh((Z - gamma)/delta) has the sign of -gamma
    gamma = -math.copysign(omega, skewness) * delta
    return gamma, delta


# S_B moments by quadrature on a fixed grid of z (trapezoid with the Gaussian weight; for
# an integrand analytic in a strip of half-width ~pi*delta the error is ~exp(-2 pi² delta/h),
# negligible for delta >= 0.02 at h = 0.005; agrees with a 5x finer, wider grid to 1e-10).
_SB_Z = np.linspace(-12.0, 12.0, 4801)
_SB_PHI = np.exp(-0.5 * _SB_Z**2) / math.sqrt(2.0 * math.pi)
_SB_WEIGHT = _SB_PHI * (_SB_Z[1] - _SB_Z[0])
_SB_WEIGHT[[0, -1]] *= 0.5


def _sb_shape(gamma: float, delta: float) -> tuple[float, float]:
    """Skewness, kurtosis of ``1 / (1 + exp(-(Z - gamma)/delta))`` (scale-free, log domain)."""
    # log of Y * exp(gamma/delta) -- a constant factor, so the standardised moments are Y's
    log_y = _SB_Z / delta - np.logaddexp(0.0, (_SB_Z - gamma) / delta)
    y = np.exp(log_y - log_y.max())
    mean = _SB_WEIGHT @ y
    d = y - mean
    d2 = d * d
    var = _SB_WEIGHT @ d2
    return (_SB_WEIGHT @ (d2 * d)) / var**1.5, (_SB_WEIGHT @ (d2 * d2)) / var**2


@functools.lru_cache(maxsize=64)
def _fit_sb(skewness: float, kurtosis: float) -> tuple[float, float]:
    """(gamma, delta) of the S_B curve with these standardised moments.

    For each delta, gamma >= 0 is found from the kurtosis; then delta from the skewness
    (which runs from sqrt(kurtosis - 1) as delta -> 0 down to 0 or to the lognormal
    value at the far end).
    """
    s_abs = abs(skewness)

    def gamma_of_delta(delta):
        k0 = _sb_shape(0.0, delta)[1]
        if k0 >= kurtosis:
            return 0.0
        hi = 1.0
        while _sb_shape(hi, delta)[1] < kurtosis:
            hi *= 2.0
            if hi > 1e3:
                return hi
        return brentq(lambda g: _sb_shape(g, delta)[1] - kurtosis, 0.0, hi, xtol=1e-13)

    def skew_gap(delta):
        return _sb_shape(gamma_of_delta(delta), delta)[0] - s_abs

    def symmetric_delta():
        return brentq(lambda d: _sb_shape(0.0, d)[1] - kurtosis, 0.02, 1e3, xtol=1e-13)

    if s_abs == 0.0:
        return 0.0, symmetric_delta()
    delta_lo = 0.02
    if skew_gap(delta_lo) <= 0.0:
        raise ConfigError(
            f"skewness = {skewness}, kurtosis = {kurtosis}: too close to the bound "
            f"kurtosis > skewness² + 1 = {skewness**2 + 1:.6g} for the Johnson S_B fit; "
            "choose a kurtosis further above that bound"
        )
    # far end of the delta range: symmetric curve reaches the kurtosis (k < 3), or the
    # lognormal limit does (k >= 3)
    if kurtosis < 3.0:
        delta_hi = symmetric_delta()
    else:
        w_end = brentq(lambda w: _lognormal_kurtosis_of_w(w) - kurtosis, 1.0, kurtosis)
        delta_hi = 1.0 / math.sqrt(math.log(w_end)) if w_end > 1.0 + 1e-9 else 1e3
        delta_hi = min(delta_hi, 1e3)
    delta = brentq(skew_gap, delta_lo, delta_hi * (1 - 1e-12), xtol=1e-14, rtol=1e-14)
    gamma = gamma_of_delta(delta)
    # positive gamma gives positive skewness (mass near 0, tail towards 1)
    return math.copysign(gamma, skewness), delta


def _sb_transform(z: np.ndarray, gamma: float, delta: float) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-(z - gamma) / delta))


def _sb_mean_var(gamma: float, delta: float) -> tuple[float, float]:
    y = _sb_transform(_SB_Z, gamma, delta)
    mean = _SB_WEIGHT @ y
    return float(mean), float(_SB_WEIGHT @ (y - mean) ** 2)


@dataclass(frozen=True)
class MomentMatched:
    """Non-Gaussian samples with given mean, variance, skewness and kurtosis.

    The Johnson translation system ``X = xi + lam * T((Z - gamma) / delta)``, Z ~ N(0, 1),
    fitted by matching the four moments exactly (up to solver tolerance ~1e-10):

    - ``family = "SU"``, ``T = sinh``, when kurtosis lies above the lognormal line
      (paper case II: mean 0.1, variance 0.2, skewness 0.5, kurtosis 5 is S_U);
    - ``family = "SB"``, ``T = logistic``, between ``skewness² + 1`` and that line;
    - ``family = "lognormal"`` on the line, ``family = "normal"`` at (0, 3).

    The paper (MATLAB ``pearsrnd``, likely Pearson IV) used another family with the same
    four moments; higher moments and the exact shape differ.

    Parameters
    ----------
    mean : float
        Mean, in the unit of the signal.
    variance : float
        Variance > 0.
    skewness : float
        Third standardised moment.
    kurtosis : float
        Fourth standardised moment, non-excess (normal = 3); must exceed
        ``skewness² + 1`` (no distribution exists otherwise).

    Raises
    ------
    auvsim.errors.ConfigError
        Impossible moments, stating the allowed range.
    """

    mean: float = 0.0
    variance: float = 1.0
    skewness: float = 0.0
    kurtosis: float = 3.0
    family: str = field(init=False)
    gamma: float = field(init=False)
    delta: float = field(init=False)
    xi: float = field(init=False)
    lam: float = field(init=False)

    def __post_init__(self):
        mean = _check_finite("mean", self.mean)
        variance = _check_variance(self.variance)
        s = _check_finite("skewness", self.skewness)
        k = _check_finite("kurtosis", self.kurtosis)
        bound = s * s + 1.0
        if k <= bound:
            raise ConfigError(
                f"kurtosis = {k!r} with skewness = {s!r}: expected kurtosis > skewness² + 1 "
                f"= {bound:.6g} (non-excess kurtosis, normal = 3); no distribution has these "
                "moments"
            )
        k_ln = lognormal_kurtosis(s)
        if s == 0.0 and k == 3.0:
            family, gamma, delta = "normal", 0.0, 1.0
            y_mean, y_var = 0.0, 1.0
        elif abs(k - k_ln) <= 1e-9 * k_ln and s != 0.0:
            # lognormal: T = exp, sigma = 1/delta; sign of skewness by reflection
            w = _lognormal_w(s)
            family, gamma, delta = "lognormal", 0.0, 1.0 / math.sqrt(math.log(w))
            y_mean, y_var = math.sqrt(w), w * (w - 1.0)
        elif k > k_ln:
            family = "SU"
            gamma, delta = _fit_su(s, k)
            y_mean, y_var, _, _ = _su_moments(math.exp(delta**-2), gamma / delta)
        else:
            family = "SB"
            gamma, delta = _fit_sb(s, k)
            y_mean, y_var = _sb_mean_var(gamma, delta)
        lam = math.sqrt(variance / y_var)
        if family == "lognormal" and s < 0.0:
            lam = -lam
        for name, value in (("family", family), ("gamma", gamma), ("delta", delta)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "lam", lam)
        object.__setattr__(self, "xi", mean - lam * y_mean)
        got = self.exact_moments()
        want = (mean, variance, s, k)
        scale = (math.sqrt(variance), variance, 1.0, k)
        if any(abs(g - t) > 1e-7 * c for g, t, c in zip(got, want, scale, strict=True)):
            raise ConfigError(
                f"moment matching failed for mean = {mean}, variance = {variance}, "
                f"skewness = {s}, kurtosis = {k} ({family} fit gives {got}); the pair is "
                "allowed (kurtosis > skewness² + 1) but too close to a family border for the "
                "solver: move kurtosis by 1e-6 or more"
            )

    def _t(self, u: np.ndarray) -> np.ndarray:
        if self.family == "normal":
            return u
        if self.family == "SU":
            return np.sinh(u)
        if self.family == "SB":
            return 1.0 / (1.0 + np.exp(-u))
        return np.exp(u)  # lognormal

    def transform(self, z: np.ndarray) -> np.ndarray:
        """Map standard normal draws ``z`` to samples of this distribution."""
        return self.xi + self.lam * self._t((np.asarray(z, dtype=float) - self.gamma) / self.delta)

    def sample(self, rng: np.random.Generator, size=None) -> np.ndarray:
        """Draw ``size`` samples (``rng.standard_normal`` then :meth:`transform`)."""
        return self.transform(rng.standard_normal(size))

    def exact_moments(self) -> tuple[float, float, float, float]:
        """(mean, variance, skewness, kurtosis) of the fitted distribution, computed from
        its parameters (closed form for S_U / lognormal, quadrature for S_B)."""
        if self.family == "normal":
            return self.xi, self.lam**2, 0.0, 3.0
        if self.family == "SU":
            m, v, s, k = _su_moments(math.exp(self.delta**-2), self.gamma / self.delta)
        elif self.family == "SB":
            m, v = _sb_mean_var(self.gamma, self.delta)
            s, k = _sb_shape(self.gamma, self.delta)
        else:
            w = math.exp(self.delta**-2)
            m, v = math.sqrt(w), w * (w - 1.0)
            s, k = (w + 2.0) * math.sqrt(w - 1.0), _lognormal_kurtosis_of_w(w)
        sign = 1.0 if self.lam > 0 else -1.0
        return self.xi + self.lam * m, self.lam**2 * v, sign * s, k


# ---------------------------------------------------------------------------------------
# band-limited white noise and held processes


def _check_sample_time(sample_time_s: float) -> float:
    sample_time_s = _check_finite("sample_time_s", sample_time_s)
    if sample_time_s <= 0:
        raise ConfigError(f"sample_time_s = {sample_time_s!r}: expected > 0 s")
    return sample_time_s


def band_limited_white_noise(psd: float, sample_time_s: float, mean: float = 0.0) -> Gaussian:
    """The sample distribution of Simulink's Band-Limited White Noise block.

    Simulink draws ``sqrt(PSD / T_s) * N(0, 1)`` every ``T_s`` and holds it, so that the
    held signal's two-sided power spectral density is ``PSD`` at low frequency
    (docs/design.md §6). Wrap the result in :class:`HeldNoise` for the time signal.

    Parameters
    ----------
    psd : float
        Noise power ``PSD`` >= 0 [unit² s] (``0`` is allowed and gives the constant ``mean``).
    sample_time_s : float
        Hold time T_s > 0 [s].
    mean : float, optional
        Offset added to every sample (Simulink has none; default 0).
    """
    psd = _check_finite("psd", psd)
    if psd < 0:
        raise ConfigError(f"psd = {psd!r}: expected >= 0 (a power spectral density)")
    sample_time_s = _check_sample_time(sample_time_s)
    if psd == 0:
        return _Constant(mean)
    return Gaussian(mean=mean, variance=psd / sample_time_s)


@dataclass(frozen=True)
class _Constant:
    """A degenerate 'distribution' (PSD 0): every sample is ``mean``; still consumes draws."""

    mean: float = 0.0
    variance = 0.0

    def transform(self, z: np.ndarray) -> np.ndarray:
        return np.full(np.shape(z), float(self.mean))

    def sample(self, rng: np.random.Generator, size=None) -> np.ndarray:
        return self.transform(rng.standard_normal(size))


def band_limited_samples(
    psd: float, sample_time_s: float, n: int, seed: int | np.random.Generator, mean: float = 0.0
) -> np.ndarray:
    """``n`` consecutive samples of band-limited white noise (one per hold interval).

    Equal, bit for bit, to ``HeldNoise(band_limited_white_noise(psd, sample_time_s), ...,
    seed)`` evaluated at ``k * sample_time_s`` for ``k = 0 .. n-1``.
    """
    noise = HeldNoise(band_limited_white_noise(psd, sample_time_s, mean), sample_time_s, seed)
    return noise.samples(n)


class HeldNoise:
    """A noise signal sampled every ``sample_time_s`` and held in between (zero-order hold).

    Sample ``k`` is drawn from ``distribution`` and held over ``[k T_s, (k+1) T_s)``.
    Draws are made from the generator in fixed blocks of :attr:`BLOCK` standard normals,
    so the value at a time depends only on the seed and that time, not on how or in what
    order the signal was queried.

    Parameters
    ----------
    distribution : Gaussian | MomentMatched | object with ``transform(z)``
        Sample distribution (see :func:`band_limited_white_noise` for Simulink's block).
    sample_time_s : float
        Hold time T_s > 0 [s].
    seed : int or numpy.random.Generator
        Seed (int >= 0) or generator; an int gives a fresh ``default_rng(seed)``. A
        generator is consumed by this object; do not share it.

    Examples
    --------
    >>> w1 = HeldNoise(band_limited_white_noise(10.0, 0.1), 0.1, seed=1)
    >>> w1(0.05) == w1(0.0)   # held over the first interval
    True
    """

    BLOCK = 4096

    def __init__(self, distribution, sample_time_s: float, seed: int | np.random.Generator):
        self.distribution = distribution
        self.sample_time_s = _check_sample_time(sample_time_s)
        self._rng = make_rng(seed)
        self._values = np.empty(0)
        self._floats: list[float] = []  # the same values as Python floats (scalar path)

    def _ensure(self, n: int) -> None:
        if self._values.size >= n:
            return
        blocks = [self._values]
        have = self._values.size
        while have < n:
            z = self._rng.standard_normal(self.BLOCK)
            blocks.append(np.asarray(self.distribution.transform(z), dtype=float))
            have += self.BLOCK
        self._values = np.concatenate(blocks)
        for block in blocks[1:]:
            self._floats.extend(block.tolist())

    def index(self, t_s) -> np.ndarray:
        """Hold-interval index ``floor(t / T_s)``, with a guard of :data:`INTERVAL_GUARD`
        (plus 1e-12 relative) so that ``t = k * T_s`` computed in floating point lands in
        interval k."""
        t = np.asarray(t_s, dtype=float)
        if np.any(~np.isfinite(t)) or np.any(t < 0):
            raise ConfigError(f"t_s = {t_s!r}: expected finite times >= 0 s")
        return np.floor(t / self.sample_time_s * (1.0 + 1e-12) + INTERVAL_GUARD).astype(np.int64)

    def samples(self, n: int) -> np.ndarray:
        """The first ``n`` held values (one per interval), a copy."""
        if n < 0:
            raise ConfigError(f"n = {n}: expected >= 0")
        self._ensure(n)
        return self._values[:n].copy()

    def sample(self, t_s) -> np.ndarray:
        """Held values at times ``t_s`` [s] (array in, array out; vectorised)."""
        k = self.index(t_s)
        self._ensure(int(k.max()) + 1 if k.size else 0)
        return self._values[k]

    def __call__(self, t_s: float) -> float:
        """The held value at time ``t_s`` [s] (the scalar path of :meth:`sample`, without
        array allocation: it runs every control step)."""
        t = float(t_s)
        if not (math.isfinite(t) and t >= 0):
            raise ConfigError(f"t_s = {t_s!r}: expected finite times >= 0 s")
        k = math.floor(t / self.sample_time_s * (1.0 + 1e-12) + INTERVAL_GUARD)  # as index()
        floats = self._floats
        if k >= len(floats):
            self._ensure(k + 1)
            floats = self._floats
        return floats[k]
