"""Noise generators: moments, Simulink band-limited white noise, hold, seeding.

Sources: docs/design.md §6 (PSD convention, case II moments), paper §5.1 (cases I and II).
Sample statistics use scipy.stats (an independent implementation); 1e6 samples each.
"""

import numpy as np
import pytest
from scipy import stats

from auvsim.errors import ConfigError
from auvsim.physics.noise import (
    Gaussian,
    HeldNoise,
    MomentMatched,
    band_limited_samples,
    band_limited_white_noise,
    lognormal_kurtosis,
    make_rng,
    spawn_rngs,
)

N = 1_000_000


def sample_moments(x):
    return x.mean(), x.var(), stats.skew(x), stats.kurtosis(x, fisher=False)


def assert_moments(x, mean, variance, skewness, kurtosis, rel=0.02):
    m, v, s, k = sample_moments(x)
    assert m == pytest.approx(mean, rel=rel)
    assert v == pytest.approx(variance, rel=rel)
    # 2 % of the value; for a zero skewness, 2 % of the standard deviation scale
    assert s == pytest.approx(skewness, rel=rel, abs=rel if skewness == 0 else 0)
    assert k == pytest.approx(kurtosis, rel=rel)


def test_gaussian_case_one_moments():
    # paper §5.1 case I: mean 0.1, variance 0.2 (skewness 0, kurtosis 3)
    x = Gaussian(0.1, 0.2).sample(np.random.default_rng(11), N)
    assert_moments(x, 0.1, 0.2, 0.0, 3.0)


def test_case_two_is_johnson_su_and_reaches_its_moments():
    # paper §5.1 case II / docs/design.md §6: mean 0.1, variance 0.2, skewness 0.5, kurtosis 5
    d = MomentMatched(0.1, 0.2, 0.5, 5.0)
    assert d.family == "SU"
    # independent check of the fit: scipy's own Johnson S_U with the fitted parameters
    m, v, s, k_excess = stats.johnsonsu(d.gamma, d.delta, loc=d.xi, scale=d.lam).stats("mvsk")
    np.testing.assert_allclose([m, v, s, k_excess + 3.0], [0.1, 0.2, 0.5, 5.0], rtol=1e-9)
    assert_moments(d.sample(np.random.default_rng(12), N), 0.1, 0.2, 0.5, 5.0)


@pytest.mark.parametrize(
    ("skewness", "kurtosis", "family"),
    [
        (-1.0, 6.0, "SU"),  # negative skew, above the lognormal line
        (0.0, 4.0, "SU"),  # symmetric heavy tails
        (0.5, 3.0, "SB"),  # below the lognormal line (kurtosis 3.44 at skewness 0.5)
        (0.0, 2.0, "SB"),  # symmetric light tails
        (-0.8, 2.5, "SB"),
        (1.0, lognormal_kurtosis(1.0), "lognormal"),  # on the S_U / S_B border
        (-1.0, lognormal_kurtosis(1.0), "lognormal"),
    ],
)
def test_moment_matched_other_regions(skewness, kurtosis, family):
    d = MomentMatched(-0.3, 1.5, skewness, kurtosis)
    assert d.family == family
    np.testing.assert_allclose(
        d.exact_moments(), [-0.3, 1.5, skewness, kurtosis], rtol=1e-7, atol=1e-9
    )
    assert_moments(d.sample(np.random.default_rng(13), N), -0.3, 1.5, skewness, kurtosis)


def test_lognormal_border_value():
    # lognormal with sigma² = ln w: skewness (w+2) sqrt(w-1), kurtosis w⁴+2w³+3w²-3
    w = 1.3
    skew = (w + 2) * np.sqrt(w - 1)
    assert lognormal_kurtosis(skew) == pytest.approx(w**4 + 2 * w**3 + 3 * w**2 - 3, rel=1e-12)
    s, k = stats.lognorm(np.sqrt(np.log(w))).stats("sk")
    assert (s, k + 3) == pytest.approx((skew, lognormal_kurtosis(skew)), rel=1e-12)


def test_sb_fit_agrees_with_scipy_johnsonsb():
    d = MomentMatched(0.1, 0.2, 0.5, 3.0)
    m, v, s, k_excess = stats.johnsonsb(d.gamma, d.delta, loc=d.xi, scale=d.lam).stats("mvsk")
    # scipy integrates S_B numerically; agree to its accuracy
    np.testing.assert_allclose([m, v, s, k_excess + 3.0], [0.1, 0.2, 0.5, 3.0], rtol=1e-5)


def test_normal_point_is_gaussian():
    d = MomentMatched(0.1, 0.2, 0.0, 3.0)
    z = np.random.default_rng(1).standard_normal(10)
    np.testing.assert_allclose(d.transform(z), Gaussian(0.1, 0.2).transform(z), rtol=1e-14)


@pytest.mark.parametrize(
    ("skewness", "kurtosis"), [(0.0, 1.0), (0.5, 1.25), (1.0, 1.5), (0.0, 0.5)]
)
def test_impossible_moments_are_refused_with_the_range(skewness, kurtosis):
    with pytest.raises(ConfigError, match=r"expected kurtosis > skewness² \+ 1") as err:
        MomentMatched(0.0, 1.0, skewness, kurtosis)
    assert f"{skewness**2 + 1:.6g}" in str(err.value)


@pytest.mark.parametrize("variance", [0.0, -0.2])
def test_non_positive_variance_is_refused(variance):
    with pytest.raises(ConfigError, match=r"variance = .*: expected > 0"):
        MomentMatched(0.1, variance, 0.5, 5.0)
    with pytest.raises(ConfigError, match=r"variance = .*: expected > 0"):
        Gaussian(0.1, variance)


# --- band-limited white noise (Simulink convention, docs/design.md §6) --------------------------


@pytest.mark.parametrize(("psd", "ts"), [(10.0, 0.1), (1e-5, 0.01)])
def test_band_limited_variance_is_psd_over_sample_time(psd, ts):
    x = band_limited_samples(psd, ts, N, seed=3)
    assert abs(x.mean()) < 0.005 * np.sqrt(psd / ts)  # ~5 standard errors
    assert x.var() == pytest.approx(psd / ts, rel=0.02)
    assert stats.kurtosis(x, fisher=False) == pytest.approx(3.0, rel=0.02)
    # PSD: the held signal's low-frequency two-sided density is variance * T_s = psd
    assert x.var() * ts == pytest.approx(psd, rel=0.02)


def test_band_limited_periodogram_level_equals_psd():
    # independent of the variance formula: average periodogram of the sampled signal
    # (sampled once per hold, so flat) times T_s equals PSD
    psd, ts = 10.0, 0.1
    x = band_limited_samples(psd, ts, 2**18, seed=5).reshape(64, -1)
    periodogram = np.abs(np.fft.rfft(x, axis=1)) ** 2 / x.shape[1] * ts
    assert periodogram[:, 1:-1].mean() == pytest.approx(psd, rel=0.02)


def test_hold_behaviour():
    ts = 0.1
    w = HeldNoise(band_limited_white_noise(10.0, ts), ts, seed=7)
    first = w.samples(5)
    assert len(set(first)) == 5  # a new value every interval
    # held over [k Ts, (k+1) Ts)
    for k in range(5):
        for frac in (0.0, 0.3, 0.999):
            assert w((k + frac) * ts) == first[k]
    # t = k * Ts accumulated in floating point (0.1 + 0.1 + 0.1 < 0.3) lands in interval k
    t = 0.0
    for _ in range(3):
        t += 0.1
    assert t != 0.3 and w(t) == first[3]
    # a 0.01 s physics step sees ten equal values, then a new one
    tt = np.arange(30) * 0.01
    vals = w.sample(tt)
    np.testing.assert_array_equal(vals, np.repeat(first[:3], 10))


def test_vectorised_equals_scalar_and_query_order_does_not_matter():
    ts = 0.05
    times = np.array([123.4, 0.0, 7.31, 0.049, 0.05, 99.99])
    a = HeldNoise(Gaussian(0.1, 0.2), ts, seed=21)
    b = HeldNoise(Gaussian(0.1, 0.2), ts, seed=21)
    forward = [a(t) for t in times]
    backward = [b(t) for t in times[::-1]][::-1]
    assert forward == backward
    c = HeldNoise(Gaussian(0.1, 0.2), ts, seed=21)
    np.testing.assert_array_equal(c.sample(times), forward)
    k = np.floor(times / ts + 1e-9).astype(int)
    np.testing.assert_array_equal(c.samples(int(k.max()) + 1)[k], forward)


def test_band_limited_samples_equal_held_values():
    x = band_limited_samples(1e-5, 0.1, 100, seed=4)
    w = HeldNoise(band_limited_white_noise(1e-5, 0.1), 0.1, seed=4)
    np.testing.assert_array_equal(x, w.sample(np.arange(100) * 0.1))


def test_negative_time_and_bad_parameters():
    w = HeldNoise(Gaussian(), 0.1, seed=0)
    with pytest.raises(ConfigError, match="expected finite times >= 0"):
        w(-0.1)
    with pytest.raises(ConfigError, match=r"psd = -1.0: expected >= 0"):
        band_limited_white_noise(-1.0, 0.1)
    with pytest.raises(ConfigError, match=r"sample_time_s = 0.0: expected > 0 s"):
        band_limited_white_noise(10.0, 0.0)
    with pytest.raises(ConfigError, match="seed"):
        make_rng(None)
    with pytest.raises(ConfigError, match="seed"):
        make_rng(-1)


def test_zero_psd_gives_the_constant_mean():
    w = HeldNoise(band_limited_white_noise(0.0, 0.1, mean=0.25), 0.1, seed=0)
    np.testing.assert_array_equal(w.samples(10), 0.25)


# --- seeding ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "dist", [Gaussian(0.1, 0.2), MomentMatched(0.1, 0.2, 0.5, 5.0), MomentMatched(0, 1, 0.5, 3)]
)
def test_same_seed_identical_other_seed_different_same_statistics(dist):
    a = HeldNoise(dist, 0.1, seed=42).samples(N)
    b = HeldNoise(dist, 0.1, seed=42).samples(N)
    c = HeldNoise(dist, 0.1, seed=43).samples(N)
    assert a.tobytes() == b.tobytes()  # bit for bit
    assert not np.any(a == c)  # continuous distribution: no coincidences
    np.testing.assert_allclose(sample_moments(c), sample_moments(a), rtol=0.02, atol=0.02)


def test_spawned_streams_are_reproducible_and_independent():
    w1, w2 = spawn_rngs(5, 2)
    x1, x2 = w1.standard_normal(N), w2.standard_normal(N)
    y1, _ = spawn_rngs(5, 2)
    np.testing.assert_array_equal(x1, y1.standard_normal(N))
    assert abs(np.corrcoef(x1, x2)[0, 1]) < 5 / np.sqrt(N)
