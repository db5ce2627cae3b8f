"""Metrics of a steering run, each defined once (paper §5.1, eqs. 8 and 32; docs/design.md §4, §6).

Two forms of the same definitions:

- the **record form**, functions of a run's sampled arrays: :func:`yaw_mse`,
  :func:`rudder_amplitude`, :func:`saturation_time_s`, :func:`worst_settling_time_s`,
  :func:`attenuation_ratio` with the penalty :func:`steering_penalty` (eq. 8) and
  :func:`steering_attenuation` (R_a(t) of a steering run), :func:`step_metrics`,
  :func:`rudder_sweep`; :func:`steering_metrics` gives every value of :data:`METRICS` for one
  record (a single run, e.g. AFPID in a campaign);
- the **incremental form**, :class:`SteeringMetrics`, the same values of N vehicles
  accumulated a block of control steps at a time during a fleet run
  (:func:`auvsim.runs.fleet.run_fleet`), so that no trajectory is kept.

Both build on the same pieces (:func:`yaw_error_rad`, the squared penalty and disturbance
norms, the trapezoid rule on the samples' own time axis) and agree to rounding on the same
run (``tests/runs/test_metrics.py``).

Everything is numpy on plain arrays; times in s, angles in rad (degrees only in the names
that say so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid

from auvsim.errors import ConfigError
from controllers.angles import wrap_angle

#: Per-run metrics of a steering run (record and incremental form), then its outcome.
METRICS = (
    "yaw_mse_rad2",
    "rudder_max_deg",
    "rudder_p99_deg",
    "saturation_time_s",
    "settling_time_s",
    "attenuation_max",
    "diverged",
    "diverged_at_s",
)
#: The metrics that are numbers of a completed run (NaN for a diverged one).
VALUE_METRICS = METRICS[:-2]
#: Percentile of |rudder| reported as ``rudder_p99_deg``.
RUDDER_PERCENTILE = 99.0


def check_time_axis(t_s) -> np.ndarray:
    """``t_s`` as a float array, checked: 1-D, >= 2 samples, finite, strictly increasing [s]."""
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
    t = check_time_axis(t_s)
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
    t = check_time_axis(t_s)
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
    t = check_time_axis(t_s)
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


def yaw_error_rad(yaw_rad, yaw_desired_rad) -> np.ndarray:
    """The yaw tracking error ``wrap(psi - psi_d)`` in (-pi, pi] [rad], elementwise (true
    yaw, not the measured one)."""
    return wrap_angle(np.asarray(yaw_rad, dtype=float) - np.asarray(yaw_desired_rad, dtype=float))


def penalty_norm2(v_m_s, r_rad_s, yaw_error, rudder_rad, wsu) -> np.ndarray:
    """``|p|^2`` of the steering penalty (eq. 8, W_s1 = W_s2 = W_s3 = 1):
    ``v^2 + r^2 + e^2 + (W_su delta)^2``, elementwise (the squared norm of
    :func:`steering_penalty`)."""
    return v_m_s * v_m_s + r_rad_s * r_rad_s + yaw_error * yaw_error + (wsu * rudder_rad) ** 2


def disturbance_norm2(w1, w2) -> np.ndarray:
    """``|w|^2 = w1^2 + w2^2`` of the steering disturbance (process, measurement)."""
    return w1 * w1 + w2 * w2


def steering_attenuation(t_s, v_m_s, r_rad_s, yaw_rad, yaw_desired_rad, rudder_rad, w1, w2,
                         wsu: float) -> np.ndarray:  # fmt: skip
    """R_a(t) of a steering run (eq. 32): penalty ``[v, r, wrap(psi - psi_d), W_su delta]``
    (eq. 8), disturbance ``[w1, w2]``; shape (N,), NaN while ``∫|w|^2`` is 0."""
    x = np.column_stack([v_m_s, r_rad_s, yaw_error_rad(yaw_rad, yaw_desired_rad)])
    p = steering_penalty(x, rudder_rad, wsu)
    return attenuation_ratio(t_s, p, np.column_stack([w1, w2]))


def saturation_time_s(rudder_cmd_rad, limit_rad: float, dt_s: float) -> float:
    """Time the rudder command sat at its limit [s]: samples with ``|delta_cmd| >= limit``
    times the control period ``dt_s`` [s]."""
    return float(np.sum(np.abs(np.asarray(rudder_cmd_rad, dtype=float)) >= limit_rad) * dt_s)


def worst_settling_time_s(t_s, yaw_rad, yaw_desired_rad, yaw0_rad: float, dt_s: float,
                          band_fraction: float = 0.05) -> float:  # fmt: skip
    """Worst settling time over the reference steps of a yaw schedule [s].

    A reference step is a run of equal ``psi_d`` starting at sample ``a``; its band is
    ``band_fraction * |wrap(psi_d - previous psi_d)|`` (the first step is from ``yaw0_rad``,
    the initial heading). Its settling time is 0 if ``|wrap(psi - psi_d)|`` never leaves the
    band, ``inf`` if it is outside at the step's last sample, else the time of the last
    sample outside plus ``dt_s`` minus ``t_a``. Returns the largest over the steps.
    """
    t = np.asarray(t_s, dtype=float)
    ref = np.asarray(yaw_desired_rad, dtype=float)
    e = yaw_error_rad(yaw_rad, ref)
    cuts = np.flatnonzero(np.diff(ref) != 0) + 1
    worst, previous = 0.0, float(yaw0_rad)
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(ref)], strict=True):
        band = band_fraction * abs(float(wrap_angle(ref[a] - previous)))
        outside = np.flatnonzero(np.abs(e[a:b]) > band)
        if outside.size and outside[-1] == b - a - 1:
            return math.inf
        if outside.size:
            worst = max(worst, float(t[a + outside[-1]] + dt_s - t[a]))
        previous = float(ref[a])
    return worst


def steering_metrics(
    record,
    *,
    wsu: float,
    limit_rad: float,
    dt_s: float,
    yaw0_rad: float | None = None,
    band_fraction: float = 0.05,
) -> dict:
    """Every value of :data:`VALUE_METRICS` for one completed steering record (the record
    form of :class:`SteeringMetrics`).

    Parameters
    ----------
    record : mapping of channel name to array
        A :class:`telemetry.record.RunRecord` of a steering run (channels ``t_s``,
        ``yaw_rad``, ``yaw_desired_rad``, ``v_m_s``, ``r_rad_s``, ``rudder_rad``,
        ``rudder_cmd_rad``, ``w1``, ``w2``).
    wsu : float
        W_su of the penalty in R_a (eq. 8).
    limit_rad : float
        Rudder limit [rad] (for ``saturation_time_s``).
    dt_s : float
        Control period [s] (the record's sample period).
    yaw0_rad : float, optional
        Initial heading [rad] for the first step's band; default the record's first yaw.
    band_fraction : float
        Settling band per reference step, a fraction of the step.

    Returns
    -------
    dict of str to float
        ``yaw_mse_rad2`` [rad²], ``rudder_max_deg`` and ``rudder_p99_deg`` (actual fin)
        [deg], ``saturation_time_s`` [s], ``settling_time_s`` [s], ``attenuation_max``
        (max over t of R_a(t), NaN if ``w`` is 0 throughout).
    """
    yaw, ref = record["yaw_rad"], record["yaw_desired_rad"]
    peak, p99 = rudder_amplitude(record["rudder_rad"], RUDDER_PERCENTILE)
    ratio = steering_attenuation(
        record["t_s"], record["v_m_s"], record["r_rad_s"], yaw, ref, record["rudder_rad"],
        record["w1_n"], record["w2_rad"], wsu,
    )  # fmt: skip
    finite = ratio[np.isfinite(ratio)]
    return {
        "yaw_mse_rad2": yaw_mse(yaw, ref),
        "rudder_max_deg": math.degrees(peak),
        "rudder_p99_deg": math.degrees(p99),
        "saturation_time_s": saturation_time_s(record["rudder_cmd_rad"], limit_rad, dt_s),
        "settling_time_s": worst_settling_time_s(
            record["t_s"],
            yaw,
            ref,
            float(yaw[0]) if yaw0_rad is None else yaw0_rad,
            dt_s,
            band_fraction,
        ),
        "attenuation_max": float(finite.max()) if finite.size else math.nan,
    }


class SteeringMetrics:
    """Steering metrics of N vehicles, accumulated over blocks of control steps (the
    incremental form of :func:`steering_metrics`, same definitions).

    Per vehicle, over all samples of the run: ``yaw_mse_rad2`` the mean of
    :func:`yaw_error_rad` squared (:func:`yaw_mse`); ``rudder_max_deg`` and
    ``rudder_p99_deg`` max and 99th percentile of |actual rudder| (:func:`rudder_amplitude`;
    the percentile keeps |rudder| of every sample, N x steps doubles); ``saturation_time_s``
    (:func:`saturation_time_s`); ``attenuation_max`` max over t of R_a(t) (eq. 32, trapezoid
    integrals of :func:`penalty_norm2` and :func:`disturbance_norm2`, as
    :func:`attenuation_ratio`); ``settling_time_s`` (:func:`worst_settling_time_s`), the
    first step from the vehicle's initial heading ``yaw0_rad``.

    Parameters
    ----------
    yaw0_rad, wsu, limit_rad : array_like, shape (N,)
        Initial heading [rad], W_su and rudder limit [rad] of each vehicle.
    dt_s : float
        Control period [s].
    band_fraction : float
        Settling band per reference step, a fraction of the step.
    """

    def __init__(self, yaw0_rad, wsu, limit_rad, dt_s: float, band_fraction: float):
        n = len(yaw0_rad)
        self.yaw0 = np.asarray(yaw0_rad, dtype=float)
        self.wsu, self.limit, self.dt = np.asarray(wsu), np.asarray(limit_rad), dt_s
        self.band_fraction = band_fraction
        self.samples = 0
        self.sq_err, self.peak, self.saturated = np.zeros(n), np.zeros(n), np.zeros(n)
        self.abs_rudder: list[np.ndarray] = []  # blocks of |rudder|, (B, N) each
        self.num, self.den = np.zeros(n), np.zeros(n)
        self.ratio_max = np.full(n, -np.inf)
        self.last = None  # (t, p2, w2) of the previous sample
        self.settle_worst = np.zeros(n)
        self.ref = None  # current reference step: value, start time, band, last outside
        self.ref_start = self.ref_end = 0.0
        self.band = self.last_out = None

    def add(self, t_s, yaw_desired, yaw, v, r, rudder, rudder_cmd, w1, w2) -> None:
        """One block: ``t_s``, ``yaw_desired`` shape (B,), the rest (B, N)."""
        e = yaw_error_rad(yaw, yaw_desired[:, None])
        self.samples += len(t_s)
        self.sq_err += np.sum(e * e, axis=0)
        magnitude = np.abs(rudder)
        self.abs_rudder.append(magnitude.copy())
        np.maximum(self.peak, magnitude.max(axis=0), out=self.peak)
        self.saturated += np.sum(np.abs(rudder_cmd) >= self.limit, axis=0)
        p2 = penalty_norm2(v, r, e, rudder, self.wsu)
        w2sum = disturbance_norm2(w1, w2)
        if self.last is not None:
            t_s = np.concatenate([[self.last[0]], t_s])
            p2 = np.vstack([self.last[1], p2])
            w2sum = np.vstack([self.last[2], w2sum])
        if len(t_s) > 1:
            half_dt = 0.5 * np.diff(t_s)[:, None]
            num = self.num + np.cumsum(half_dt * (p2[:-1] + p2[1:]), axis=0)
            den = self.den + np.cumsum(half_dt * (w2sum[:-1] + w2sum[1:]), axis=0)
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio = np.where(den > 0, num / den, -np.inf)
            self.ratio_max = np.fmax(self.ratio_max, ratio.max(axis=0))
            self.num, self.den = num[-1], den[-1]
        self.last = (t_s[-1], p2[-1], w2sum[-1])
        t_s = t_s[-len(yaw_desired) :]
        # reference steps: runs of equal psi_d
        cuts = np.flatnonzero(np.diff(yaw_desired) != 0) + 1
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(yaw_desired)], strict=True):
            ref = yaw_desired[a]
            if self.ref is None or ref != self.ref:
                start_yaw = self.yaw0 if self.ref is None else self.ref
                if self.ref is not None:
                    self._close()
                self.ref, self.ref_start = ref, t_s[a]
                self.band = self.band_fraction * np.abs(wrap_angle(ref - start_yaw))
                self.last_out = np.full(e.shape[1], np.nan)
            outside = np.where(np.abs(e[a:b]) > self.band, t_s[a:b, None], np.nan)
            with np.errstate(invalid="ignore"):
                self.last_out = np.fmax(self.last_out, np.nanmax(outside, axis=0, initial=-np.inf))
            self.last_out[np.isneginf(self.last_out)] = np.nan
            self.ref_end = t_s[b - 1]

    def _close(self) -> None:
        out = self.last_out
        settle = np.where(np.isnan(out), 0.0, out + self.dt - self.ref_start)
        settle = np.where(out >= self.ref_end, np.inf, settle)  # outside at the last sample
        self.settle_worst = np.maximum(self.settle_worst, settle)

    def result(self) -> dict[str, np.ndarray]:
        """The :data:`VALUE_METRICS` of every vehicle, arrays of shape (N,)."""
        if self.ref is not None:
            self._close()
            self.ref = None
        magnitudes = np.concatenate(self.abs_rudder, axis=0)
        return {
            "yaw_mse_rad2": self.sq_err / self.samples,
            "rudder_max_deg": np.degrees(self.peak),
            "rudder_p99_deg": np.degrees(np.percentile(magnitudes, RUDDER_PERCENTILE, axis=0)),
            "saturation_time_s": self.saturated * self.dt,
            "settling_time_s": self.settle_worst,
            "attenuation_max": np.where(np.isfinite(self.ratio_max), self.ratio_max, np.nan),
        }
