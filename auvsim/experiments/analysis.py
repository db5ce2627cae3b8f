"""Pure metrics of the steering experiments (paper §5.1, DESIGN.md §4, §6).

- :func:`attenuation_ratio` -- the running disturbance attenuation ratio R_a(t) of paper
  eq. (32), :func:`final_attenuation_ratio`, and the penalty :func:`steering_penalty` (eq. 8);
- :func:`yaw_mse`, :func:`rudder_amplitude`, :func:`step_metrics` -- tracking quality;
- :func:`closed_loop_yaw_response`, :func:`bandwidth_rad_s` -- the frequency response
  ψ_d → ψ of the linearised steering loop and its −3 dB bandwidth;
- :func:`fit_sinusoid`, :func:`sine_gain_phase` -- amplitude and phase of a sine response
  measured from a time series (for a sine sweep of the nonlinear loop).

Everything is numpy/scipy on plain arrays; times in s, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.optimize import brentq

from auvsim.errors import ConfigError
from controllers.angles import wrap_angle

__all__ = [
    "SineFit",
    "StepMetrics",
    "attenuation_ratio",
    "bandwidth_rad_s",
    "closed_loop_yaw_response",
    "final_attenuation_ratio",
    "fit_sinusoid",
    "rudder_amplitude",
    "sine_gain_phase",
    "steering_penalty",
    "step_metrics",
    "yaw_mse",
]


def _time_axis(t_s) -> np.ndarray:
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ConfigError(f"t_s: expected a 1-D array of >= 2 times, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ConfigError("t_s: expected finite, strictly increasing times [s]")
    return t


def _rows(name: str, x, n: int) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] != n:
        raise ConfigError(f"{name}: expected shape ({n},) or ({n}, m), got {np.shape(x)}")
    return a


# ---------------------------------------------------------------------------------------
# attenuation ratio, paper eq. (32)


def attenuation_ratio(t_s, p, w) -> np.ndarray:
    """Running attenuation ratio ``R_a(t) = ∫₀ᵗ ‖p‖² dτ / ∫₀ᵗ ‖w‖² dτ`` (paper eq. 32).

    Both integrals by the trapezoid rule on the samples' own time axis, as plotted in the
    paper's Figs 6d–9d. The L2-gain bound γ of the H∞ design promises ``R_a(t) <= γ²``
    for every t (from a zero initial state).

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Strictly increasing sample times [s].
    p : array_like, shape (N,) or (N, m)
        Penalty signal, e.g. ``[W1 v, W2 r, W3 (psi - psi_d), W_su delta_r]`` (eq. 8).
    w : array_like, shape (N,) or (N, q)
        Disturbance signal, e.g. ``[w1, w2]``.

    Returns
    -------
    numpy.ndarray, shape (N,)
        R_a at every sample time; ``nan`` while ``∫‖w‖²`` is still 0 (always at t_0).
    """
    t = _time_axis(t_s)
    p2 = np.sum(_rows("p", p, t.size) ** 2, axis=1)
    w2 = np.sum(_rows("w", w, t.size) ** 2, axis=1)
    num = cumulative_trapezoid(p2, t, initial=0.0)
    den = cumulative_trapezoid(w2, t, initial=0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def steering_penalty(x, delta_rad, wsu: float, state_weights=(1.0, 1.0, 1.0)) -> np.ndarray:
    """Penalty vector ``p = H_s1 x + L_s12 δ = [W1 v, W2 r, W3 (ψ − ψ_d), W_su δ]`` (eq. 8).

    Parameters
    ----------
    x : array_like, shape (N, 3)
        Steering error state ``[v, r, psi - psi_d]`` [m/s, rad/s, rad] per sample.
    delta_rad : array_like, shape (N,)
        Rudder angle [rad].
    wsu : float
        Control weight W_su.
    state_weights : sequence of 3 floats, optional
        ``W_s1, W_s2, W_s3`` (paper Table 2: H_s1 from W_si = I_3, default).

    Returns
    -------
    numpy.ndarray, shape (N, 4)
    """
    x = np.asarray(x, dtype=float)
    d = np.asarray(delta_rad, dtype=float).reshape(-1)
    if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] != d.size:
        raise ConfigError(f"x: expected shape ({d.size}, 3), got {x.shape}")
    weights = np.asarray(state_weights, dtype=float)
    if weights.shape != (3,):
        raise ConfigError(f"state_weights: expected 3 values, got {state_weights!r}")
    return np.column_stack([x * weights, wsu * d])


def final_attenuation_ratio(t_s, p, w) -> float:
    """R_a over the whole record, ``R_a(t_N)`` of :func:`attenuation_ratio`."""
    return float(attenuation_ratio(t_s, p, w)[-1])


# ---------------------------------------------------------------------------------------
# tracking metrics


def yaw_mse(psi_rad, psi_desired_rad, wrap: bool = True) -> float:
    """Mean square yaw tracking error [rad²], the mean over the samples.

    Parameters
    ----------
    psi_rad, psi_desired_rad : array_like, shape (N,)
        Yaw and desired yaw [rad], sampled on a uniform grid (the paper's MSE is the
        sample mean of a fixed-step simulation).
    wrap : bool, optional
        Wrap the error to (-pi, pi] first (default True).
    """
    e = np.asarray(psi_rad, dtype=float) - np.asarray(psi_desired_rad, dtype=float)
    if e.size == 0:
        raise ConfigError("yaw_mse: empty signals")
    if wrap:
        e = wrap_angle(e)
    return float(np.mean(e * e))


def rudder_amplitude(delta_rad, percentile: float = 99.0) -> tuple[float, float]:
    """Rudder amplitude: ``(max |δ|, percentile of |δ|)`` [rad].

    The percentile (default 99th) is robust to single spikes, closer to what one reads as
    "the rudder moves about ±x°" off a plot (paper §5.1: ±2.5° case I, ±6° case II).
    """
    d = np.abs(np.asarray(delta_rad, dtype=float))
    if d.size == 0:
        raise ConfigError("rudder_amplitude: empty signal")
    if not 0.0 <= percentile <= 100.0:
        raise ConfigError(f"percentile = {percentile}: expected 0 .. 100")
    return float(d.max()), float(np.percentile(d, percentile))


@dataclass(frozen=True)
class StepMetrics:
    """Step response figures.

    Attributes
    ----------
    overshoot_pct : float
        Peak excursion beyond the final value, in % of the step size (0 if none).
    settling_time_s : float
        Time from the first sample until the response enters, and stays within, the band
        ``±band_fraction·|step|`` about the final value [s]; ``inf`` if it is outside the
        band at the last sample.
    peak : float
        The extreme value reached in the step's direction.
    """

    overshoot_pct: float
    settling_time_s: float
    peak: float


def step_metrics(t_s, y, y_initial: float, y_final: float, band_fraction: float = 0.02):
    """Overshoot [%] and settling time [s] of one step response.

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Times from the step onwards [s]; the step happens at ``t_s[0]``.
    y : array_like, shape (N,)
        Response (e.g. yaw [rad]).
    y_initial, y_final : float
        Value before the step and the commanded final value.
    band_fraction : float, optional
        Settling band as a fraction of ``|y_final - y_initial|`` (default 0.02: 2 %).

    Returns
    -------
    StepMetrics
    """
    t = _time_axis(t_s)
    y = np.asarray(y, dtype=float)
    if y.shape != t.shape:
        raise ConfigError(f"y: expected shape {t.shape}, got {y.shape}")
    step = float(y_final) - float(y_initial)
    if step == 0.0:
        raise ConfigError("step_metrics: y_final == y_initial, no step to measure")
    if not 0.0 < band_fraction < 1.0:
        raise ConfigError(f"band_fraction = {band_fraction}: expected 0 < band_fraction < 1")
    direction = math.copysign(1.0, step)
    excursion = (y - y_final) * direction  # > 0 beyond the target
    peak_index = int(np.argmax(excursion))
    overshoot = max(0.0, float(excursion[peak_index]) / abs(step) * 100.0)
    outside = np.abs(y - y_final) > band_fraction * abs(step)
    if outside[-1]:
        settling = math.inf
    elif not outside.any():
        settling = 0.0
    else:
        last_out = int(np.nonzero(outside)[0][-1])
        settling = float(t[last_out + 1] - t[0])
    return StepMetrics(overshoot_pct=overshoot, settling_time_s=settling, peak=float(y[peak_index]))


# ---------------------------------------------------------------------------------------
# linear closed-loop frequency response


def _plant(a, b, k):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float).reshape(-1)
    k = np.asarray(k, dtype=float).reshape(-1)
    if a.shape != (3, 3) or b.shape != (3,) or k.shape != (3,):
        raise ConfigError(
            f"expected A (3, 3), B (3,), K (3,) for x = [v, r, psi - psi_d]; got "
            f"{a.shape}, {b.shape}, {k.shape}"
        )
    if np.any(a[:, 2] != 0) or not np.array_equal(a[2], [0.0, 1.0, 0.0]) or b[2] != 0:
        raise ConfigError(
            "expected the steering plant of x = [v, r, psi - psi_d]: A[:, 2] = 0, "
            "A[2] = [0, 1, 0] (psi_dot = r), B[2] = 0"
        )
    return a, b, k


def closed_loop_yaw_response(a, b, k, omega_rad_s) -> np.ndarray:
    """Frequency response ψ_d → ψ of the linear steering loop with state feedback.

    Plant ``ẋ = A x + B δ`` for ``x = [v, r, ψ − ψ_d]`` (ψ_d constant between changes,
    so ψ̇ = r), control ``δ = K x`` -- the paper's sign (eq. 29a: ``u[1] = −1.35 v +
    1.95 r + 1.0 (ψ − ψ_d)``, so ``K = [−1.35, 1.95, 1.0]``). For
    :class:`controllers.base.LinearStateFeedback` (``δ = −G x``) pass ``K = −G``.

    With ``z = [v, r, ψ]``: ``ż = (A + B K) z − B K₃ ψ_d``, ``ψ = z₃``, so
    ``H(s) = e₃ᵀ (sI − A − B K)⁻¹ (−B K₃)``; ``H(0) = 1`` whenever the loop is stable.

    Parameters
    ----------
    a : array_like, shape (3, 3)
        Linear plant matrix (paper F_s [1/s]).
    b : array_like, shape (3,)
        Rudder input column (paper G_s2 [1/s² per rad]).
    k : array_like, shape (3,)
        Feedback row gain [rad per state unit].
    omega_rad_s : array_like
        Frequencies [rad/s].

    Returns
    -------
    numpy.ndarray (complex), shape of ``omega_rad_s``
    """
    a, b, k = _plant(a, b, k)
    return output_response(a + np.outer(b, k), -b * k[2], 2, omega_rad_s)


def output_response(a_cl, b_in, output_index: int, omega_rad_s) -> np.ndarray:
    """Frequency response ``H(jω) = e_iᵀ (jωI − A)⁻¹ b`` of a single-input system to its
    state ``output_index``; complex, shape of ``omega_rad_s``.

    Solved per frequency in state space: ``scipy.signal.freqresp`` converts a StateSpace
    to a transfer function first, which is badly conditioned for these loops (it warns).
    """
    a_cl = np.asarray(a_cl, dtype=float)
    w = np.asarray(omega_rad_s, dtype=float)
    eye = np.eye(len(a_cl))
    pencil = 1j * w.reshape(-1, 1, 1) * eye - a_cl  # one (n, n) matrix per frequency
    rhs = np.broadcast_to(np.asarray(b_in, dtype=complex), (pencil.shape[0], len(a_cl)))
    return np.linalg.solve(pencil, rhs[..., None])[:, output_index, 0].reshape(w.shape)


def bandwidth_rad_s(a, b, k, drop_db: float = -3.0, omega_max_rad_s: float = 1e3) -> float:
    """−3 dB bandwidth of ψ_d → ψ [rad/s]: the first frequency where |H| falls ``drop_db``
    below its DC value (MATLAB ``bandwidth`` convention), by a log-spaced scan and
    Brent's root finding.

    Parameters are those of :func:`closed_loop_yaw_response`; ``drop_db`` < 0.

    Raises
    ------
    auvsim.errors.ConfigError
        Unstable closed loop, or no crossing below ``omega_max_rad_s``.
    """
    a, b, k = _plant(a, b, k)
    if drop_db >= 0:
        raise ConfigError(f"drop_db = {drop_db}: expected < 0 dB")
    eig = np.linalg.eigvals(a + np.outer(b, k))
    if np.any(eig.real >= 0):
        raise ConfigError(f"closed loop A + B K is not stable (eigenvalues {eig}); no bandwidth")
    dc = abs(closed_loop_yaw_response(a, b, k, 0.0))
    level = dc * 10.0 ** (drop_db / 20.0)

    def gap(w):
        return abs(closed_loop_yaw_response(a, b, k, w)) - level

    grid = np.geomspace(1e-6, omega_max_rad_s, 400)
    g = np.abs(closed_loop_yaw_response(a, b, k, grid)) - level
    below = np.nonzero(g < 0)[0]
    if below.size == 0:
        raise ConfigError(f"|H| does not drop {drop_db} dB below {omega_max_rad_s} rad/s")
    i = int(below[0])
    if i == 0:
        return float(grid[0])
    return float(brentq(gap, grid[i - 1], grid[i], xtol=1e-12, rtol=1e-12))


# ---------------------------------------------------------------------------------------
# sine fits


@dataclass(frozen=True)
class SineFit:
    """``y(t) ≈ offset + slope·t + amplitude·sin(ω t + phase_rad)``, least squares.

    ``rms_residual`` is the RMS of what the model leaves unexplained.
    """

    amplitude: float
    phase_rad: float
    offset: float
    slope: float
    rms_residual: float


def fit_sinusoid(t_s, y, omega_rad_s: float, trend: bool = False) -> SineFit:
    """Least-squares fit of a sinusoid of known frequency to a time series.

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Times [s]; discard the transient before calling (fit a whole number of periods
        for the least leakage from other components).
    y : array_like, shape (N,)
        Signal.
    omega_rad_s : float
        Known frequency ω > 0 [rad/s].
    trend : bool, optional
        Also fit a linear drift ``slope·t`` (default False).

    Returns
    -------
    SineFit
        Amplitude >= 0, phase wrapped to (-pi, pi].
    """
    t = _time_axis(t_s)
    y = np.asarray(y, dtype=float)
    if y.shape != t.shape:
        raise ConfigError(f"y: expected shape {t.shape}, got {y.shape}")
    if not (math.isfinite(omega_rad_s) and omega_rad_s > 0):
        raise ConfigError(f"omega_rad_s = {omega_rad_s}: expected > 0 rad/s")
    columns = [np.sin(omega_rad_s * t), np.cos(omega_rad_s * t), np.ones_like(t)]
    if trend:
        columns.append(t - t[0])
    m = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(m, y, rcond=None)
    residual = y - m @ coef
    s, c = coef[0], coef[1]
    slope = float(coef[3]) if trend else 0.0
    offset = float(coef[2] - slope * t[0])
    # s sin + c cos = A sin(wt + phi), A cos phi = s, A sin phi = c
    return SineFit(
        amplitude=float(math.hypot(s, c)),
        phase_rad=float(wrap_angle(math.atan2(c, s))),
        offset=offset,
        slope=slope,
        rms_residual=float(np.sqrt(np.mean(residual**2))),
    )


def sine_gain_phase(t_s, u, y, omega_rad_s: float, trend: bool = False) -> tuple[float, float]:
    """Gain |Y|/|U| and phase ∠Y − ∠U [rad, wrapped to (-pi, pi]] of the response ``y`` to
    the sine input ``u`` at ``omega_rad_s``, both fitted with :func:`fit_sinusoid`.

    Compare with ``closed_loop_yaw_response`` at the same ω for the sine-sweep check.
    """
    fu = fit_sinusoid(t_s, u, omega_rad_s, trend=trend)
    fy = fit_sinusoid(t_s, y, omega_rad_s, trend=trend)
    if fu.amplitude == 0:
        raise ConfigError("sine_gain_phase: the input has no component at omega_rad_s")
    return fy.amplitude / fu.amplitude, float(wrap_angle(fy.phase_rad - fu.phase_rad))


@dataclass(frozen=True)
class RudderSweep:
    """Rudder activity in steady state (the paper's "the rudder moves around ±x°").

    Attributes
    ----------
    half_ranges_rad : tuple of float
        Half the peak-to-peak range swept in each window [rad] ("±" that value).
    std_rad : float
        Standard deviation about each window's own mean, pooled over the windows [rad].
    """

    half_ranges_rad: tuple
    std_rad: float


def rudder_sweep(t_s, delta_rad, windows) -> RudderSweep:
    """Range swept and standard deviation of the rudder over the windows ``[(t0, t1), ...]``
    [s] (each ``t0 <= t < t1``), e.g. from each step's settling to the next step.

    Raises
    ------
    ConfigError
        A window holds fewer than two samples.
    """
    t = _time_axis(t_s)
    d = np.asarray(delta_rad, dtype=float)
    if d.shape != t.shape:
        raise ConfigError(f"delta_rad: expected shape {t.shape}, got {d.shape}")
    halves, squares, count = [], 0.0, 0
    for t0, t1 in windows:
        seg = d[(t >= t0) & (t < t1)]
        if seg.size < 2:
            raise ConfigError(f"rudder_sweep: window [{t0}, {t1}) s holds {seg.size} samples")
        halves.append(0.5 * float(np.ptp(seg)))
        squares += float(np.sum((seg - seg.mean()) ** 2))
        count += seg.size
    return RudderSweep(tuple(halves), math.sqrt(squares / count))


def held_noise_through_lag(sample_time_s: float, tau_s: float) -> float:
    """Std ratio of a first-order lag's output (time constant ``tau_s``) to its input, white
    samples held for ``sample_time_s`` each, at the sample instants: √((1 − a)/(1 + a)),
    a = exp(−T_s/τ) (stationary variance of y⁺ = a y + (1 − a) u)."""
    a = math.exp(-sample_time_s / tau_s)
    return math.sqrt((1.0 - a) / (1.0 + a))
