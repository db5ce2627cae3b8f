"""Linear-loop and sine-fit analysis of the steering experiments (paper §5.1, docs/design.md §4).

- :func:`closed_loop_yaw_response`, :func:`bandwidth_rad_s` -- the frequency response
  ψ_d → ψ of the linearised steering loop and its −3 dB bandwidth;
- :func:`fit_sinusoid`, :func:`sine_gain_phase` -- amplitude and phase of a sine response
  measured from a time series (for a sine sweep of the nonlinear loop);
- :func:`held_noise_through_lag` -- the std ratio of held white noise through a first-order lag.

The metrics of a run (yaw MSE, rudder amplitude, R_a of eq. 32, settling) are defined once,
in :mod:`auvsim.runs.metrics`. Everything is numpy/scipy on plain arrays; times in s,
angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from auvsim.errors import ConfigError
from auvsim.runs.metrics import check_time_axis
from controllers.angles import wrap_angle

__all__ = [
    "SineFit",
    "bandwidth_rad_s",
    "closed_loop_yaw_response",
    "fit_sinusoid",
    "held_noise_through_lag",
    "output_response",
    "sine_gain_phase",
]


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
    t = check_time_axis(t_s)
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


def held_noise_through_lag(sample_time_s: float, tau_s: float) -> float:
    """Std ratio of a first-order lag's output (time constant ``tau_s``) to its input, white
    samples held for ``sample_time_s`` each, at the sample instants: √((1 − a)/(1 + a)),
    a = exp(−T_s/τ) (stationary variance of y⁺ = a y + (1 − a) u)."""
    a = math.exp(-sample_time_s / tau_s)
    return math.sqrt((1.0 - a) / (1.0 + a))
