"""The L2-gain experiment: does the nonlinear MuJoCo loop meet ∫‖p‖² ≤ γ² ∫‖w‖² (eq. 14)?

The paper's R_a (eq. 32) is measured on a run whose numerator is mostly the reference-step
error, against γ = 1 while the loop's linear H∞ norm from w1 to p is ~1e-3: it cannot fail.
Here the bound is tested where it can fail:

- :func:`linear_loop`, :func:`hinf_norm`: the synthesis's own linear closed loop
  ``x' = (F + G2 K) x + G1 w1``, ``p = [H x; l12 K x]`` (p and w exactly as in the
  synthesis: ``h1 = diag(W_s) x``, ``l12 = W_su``, w = w1 alone) and its H∞ norm by
  Hamiltonian bisection (Boyd–Balakrishnan–Bruinsma–Steinbuch), with the peak frequency.
- :func:`disturbance_signals`: finite-energy w1(t) [N] from x(0) = 0: the signal that
  approaches the supremum (a long sinusoid at the peak frequency, or a long constant pulse
  when the peak is at 0 rad/s), a chirp, a short pulse.
- :func:`gain_point`: one MuJoCo run (:func:`auvsim.runs.loop.run_steering`, constant yaw
  reference 0, no measurement noise) and its ratio ∫‖p‖²dt / ∫‖w‖²dt.
- :func:`dissipation`: V(x(T)) − V(x(0)) against ∫(γ²‖w‖² − ‖p‖²)dt from x(0) ≠ 0
  driven by the synthesis's own worst case w*(x) (eq. 18), in MuJoCo and, as the
  reference, on the synthesis's polynomial model (where the two sides differ only by the
  integrated HJI residual).

Integrals: w1 is held over each control period (zero-order hold), so ∫w² is the exact
sum of the held samples; p is integrated by the trapezoid rule on the control samples.
The rudder in p is the actual fin angle (servo output), the input the hull sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg
from scipy.integrate import solve_ivp

from auvsim.errors import AuvsimError, ConfigError
from auvsim.experiments import analysis
from auvsim.experiments.steering import steering_error_state
from auvsim.physics.simulator import Simulator
from auvsim.runs.loop import run_steering
from controllers.angles import wrap_angle
from controllers.hinf_synthesis import linear_part

__all__ = [
    "Disturbance",
    "DissipationResult",
    "GainPoint",
    "LinearLoop",
    "dissipation",
    "disturbance_signals",
    "energy_ratio",
    "first_exceedance",
    "gain_point",
    "hinf_norm",
    "linear_loop",
    "model_dissipation",
]

#: Amplitudes of w1 [N] swept by the experiment (C_s1 = C_s2 = 1: sway force [N] and yaw
#: moment [N m] per unit w1). Fins saturate (±45°) near 1000 N for a constant pulse.
AMPLITUDES_N = (1.0, 10.0, 100.0, 300.0, 600.0, 1000.0, 2000.0)
#: Length of the long signals (pulse, sinusoid, chirp) and of the zero tail after every
#: signal, so the response's energy after the disturbance counts too [s].
LONG_S = 200.0
SHORT_PULSE_S = 5.0
TAIL_S = 40.0
#: Chirp band [rad/s] (linear in frequency over LONG_S).
CHIRP_BAND_RAD_S = (0.01, 1.0)


# ---------------------------------------------------------------------------------------
# the linear closed loop and its H-infinity norm


@dataclass(frozen=True)
class LinearLoop:
    """``x' = a x + b w``, ``p = c x`` (state x = [v, r, ψ − ψ_d], w = w1, p of eq. 8)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def gain(self, omega_rad_s: float) -> float:
        """‖C (jωI − A)⁻¹ B‖ (largest singular value) at ω [rad/s]."""
        n = self.a.shape[0]
        h = self.c @ np.linalg.solve(1j * omega_rad_s * np.eye(n) - self.a, self.b)
        return float(np.linalg.svd(np.atleast_2d(h), compute_uv=False)[0])


def linear_loop(synthesis) -> LinearLoop:
    """The linear closed loop of a synthesis (its first-order law u[1] = K x) from w to p.

    Parameters
    ----------
    synthesis : controllers.hinf_synthesis.SynthesisResult
        Its ``model`` gives F, G1, G2, H (h1's linear part) and χ = l12ᵀ l12.
    """
    f_mat, g1, g2, _q, chi = linear_part(synthesis.model)
    n = f_mat.shape[0]
    eye = np.eye(n, dtype=np.int64)
    h_mat = np.array([[p.coefficient(e) for e in eye] for p in synthesis.model.h1])
    k = np.atleast_2d(np.asarray(synthesis.linear_gain, dtype=float))
    l12 = linalg.cholesky(chi, lower=False)  # chi = l12^T l12, upper triangular
    return LinearLoop(a=f_mat + g2 @ k, b=g1, c=np.vstack([h_mat, l12 @ k]))


def hinf_norm(loop: LinearLoop, *, rtol: float = 1e-10, max_iter: int = 100):
    """H∞ norm of ``C (sI − A)⁻¹ B`` and the frequency of the peak [rad/s].

    Two-step algorithm of Boyd–Balakrishnan / Bruinsma–Steinbuch: with a lower bound γ_lb,
    the Hamiltonian ``[[A, B Bᵀ/γ²], [−Cᵀ C, −Aᵀ]]`` at γ = (1 + 2 rtol) γ_lb has
    eigenvalues jω exactly at the frequencies where a singular value of G(jω) equals γ;
    the largest gain at the midpoints of those intervals is the next lower bound; none on
    the axis ends the iteration.

    Raises
    ------
    ConfigError
        A is not Hurwitz (the norm is infinite).
    """
    a, b, c = (np.asarray(m, dtype=float) for m in (loop.a, loop.b, loop.c))
    poles = np.linalg.eigvals(a)
    if np.max(poles.real) >= 0:
        raise ConfigError(f"closed loop not stable (eigenvalues {poles}): H-inf norm infinite")
    candidates = [0.0, *np.abs(poles)]
    gains = [loop.gain(w) for w in candidates]
    best = int(np.argmax(gains))
    lower, omega_peak = gains[best], candidates[best]
    if lower == 0.0:
        return 0.0, 0.0
    for _ in range(max_iter):
        g = (1.0 + 2.0 * rtol) * lower
        ham = np.block([[a, b @ b.T / g**2], [-c.T @ c, -a.T]])
        eigs = np.linalg.eigvals(ham)
        scale = max(1.0, float(np.max(np.abs(eigs))))
        axis = np.sort(eigs.imag[(np.abs(eigs.real) < 1e-8 * scale) & (eigs.imag > 0)])
        if axis.size == 0:
            return lower, omega_peak
        edges = np.concatenate([[0.0], axis])  # a band above g may start at 0 rad/s
        mids = 0.5 * (edges[:-1] + edges[1:])
        mid_gains = [loop.gain(w) for w in mids]
        i = int(np.argmax(mid_gains))
        if mid_gains[i] <= lower:
            return lower, omega_peak
        lower, omega_peak = mid_gains[i], float(mids[i])
    raise ConfigError(f"hinf_norm: no convergence in {max_iter} iterations")


# ---------------------------------------------------------------------------------------
# disturbance signals


@dataclass(frozen=True)
class Disturbance:
    """A finite-energy w1(t) [N]: ``kind`` in ``peak`` (sinusoid at ``omega_rad_s``, or a
    constant pulse when it is 0), ``chirp`` and ``pulse``; zero after ``duration_s``."""

    name: str
    kind: str
    amplitude_n: float
    duration_s: float
    omega_rad_s: float = 0.0

    def __call__(self, t_s: float) -> float:
        if t_s >= self.duration_s:
            return 0.0
        if self.kind == "chirp":
            w0, w1 = CHIRP_BAND_RAD_S
            phase = w0 * t_s + 0.5 * (w1 - w0) * t_s**2 / self.duration_s
            return self.amplitude_n * math.sin(phase)
        if self.kind == "peak" and self.omega_rad_s > 0:
            return self.amplitude_n * math.sin(self.omega_rad_s * t_s)
        return self.amplitude_n


def disturbance_signals(omega_peak_rad_s: float, amplitude_n: float) -> list[Disturbance]:
    """The three signals of the experiment at one amplitude [N].

    The peak-frequency signal is a long constant pulse when the peak is at 0 rad/s (below
    1e-6 rad/s), else a sinusoid of at least 20 periods.
    """
    if omega_peak_rad_s < 1e-6:
        peak = Disturbance(f"constant pulse {LONG_S:g} s (peak at 0 rad/s)", "peak",
                           amplitude_n, LONG_S)  # fmt: skip
    else:
        length = max(LONG_S, 20 * 2 * math.pi / omega_peak_rad_s)
        peak = Disturbance(f"sinusoid at the peak {omega_peak_rad_s:.3g} rad/s", "peak",
                           amplitude_n, length, omega_peak_rad_s)  # fmt: skip
    w0, w1 = CHIRP_BAND_RAD_S
    return [
        peak,
        Disturbance(f"chirp {w0:g}–{w1:g} rad/s, {LONG_S:g} s", "chirp", amplitude_n, LONG_S),
        Disturbance(f"pulse {SHORT_PULSE_S:g} s", "pulse", amplitude_n, SHORT_PULSE_S),
    ]


# ---------------------------------------------------------------------------------------
# one run and its energy ratio


def _energies(record, wsu: float, state_weights=(1.0, 1.0, 1.0)):
    """(∫‖p‖² dt, ∫‖w‖² dt) of a steering record; see the module docstring for the rules."""
    t = np.asarray(record["t_s"])
    p = analysis.steering_penalty(steering_error_state(record), record["rudder_rad"], wsu,
                                  state_weights)  # fmt: skip
    p_energy = float(np.trapezoid(np.sum(p * p, axis=1), t))
    w = np.asarray(record["w1"])
    w_energy = float(np.sum(w[:-1] ** 2 * np.diff(t)))  # held over each control period
    return p_energy, w_energy


def energy_ratio(record, wsu: float) -> float:
    """∫‖p‖²dt / ∫‖w‖²dt of a steering record (p of eq. 8 with W_s = 1, w = w1)."""
    p_energy, w_energy = _energies(record, wsu)
    if w_energy <= 0:
        raise ConfigError("energy_ratio: the record's w1 has no energy")
    return p_energy / w_energy


@dataclass(frozen=True)
class GainPoint:
    """One run of the L2-gain experiment.

    ``ratio`` is ∫‖p‖²/∫‖w‖², ``ratio_over_gamma_sq`` = ratio / γ² (≤ 1 is the claim);
    ``max_fin_deg`` the largest commanded rudder; ``saturated`` whether the command
    reached the fin limit; ``outcome`` the run's (``completed`` or why it stopped).
    """

    gamma: float
    order: int
    signal: str
    kind: str
    amplitude_n: float
    ratio: float
    ratio_over_gamma_sq: float
    max_fin_deg: float
    saturated: bool
    outcome: str


def gain_point(controller, disturbance: Disturbance, vehicle, *, wsu: float = 1.0) -> GainPoint:
    """Run ``disturbance`` through the nonlinear MuJoCo loop from x(0) = 0; see module doc.

    A diverging run is a result (ratio ``inf``), not an error.
    """
    syn = controller.synthesis
    try:
        record = run_steering(
            controller, lambda t: 0.0, disturbance.duration_s + TAIL_S,
            sim=Simulator(vehicle), process_disturbance=disturbance,
        )  # fmt: skip
        ratio = energy_ratio(record, wsu)
        outcome = record.metadata["outcome"]
        cmd = np.abs(record["rudder_cmd_rad"])
    except AuvsimError as exc:
        record = getattr(exc, "record", None)
        ratio, outcome = math.inf, f"diverged ({type(exc).__name__})"
        cmd = np.abs(record["rudder_cmd_rad"]) if record is not None else np.array([math.inf])
    limit = controller.limit_rad
    return GainPoint(
        gamma=syn.gamma, order=syn.order, signal=disturbance.name, kind=disturbance.kind,
        amplitude_n=disturbance.amplitude_n, ratio=ratio,
        ratio_over_gamma_sq=ratio / syn.gamma**2,
        max_fin_deg=math.degrees(float(cmd.max())),
        saturated=bool(cmd.max() >= limit * (1 - 1e-9)), outcome=outcome,
    )  # fmt: skip


def first_exceedance(points) -> GainPoint | None:
    """The smallest-amplitude point whose ratio exceeds γ² (``None`` if none does)."""
    over = [p for p in points if p.ratio_over_gamma_sq > 1.0]
    return min(over, key=lambda p: p.amplitude_n) if over else None


# ---------------------------------------------------------------------------------------
# dissipation inequality along the worst case


@dataclass(frozen=True)
class DissipationResult:
    """V(x(T)) − V(x(0)) ≤ ∫₀ᵀ (γ²‖w‖² − ‖p‖²) dt along one run.

    ``storage_change`` is the left side, ``supply`` the right side, ``slack`` = supply −
    storage_change (≥ 0 when the inequality holds; 0 along the exact worst case of an exact
    storage function), ``relative_slack`` = slack / V(x(0)).
    """

    gamma: float
    order: int
    x0: tuple
    v0: float
    storage_change: float
    supply: float
    slack: float
    relative_slack: float
    max_fin_deg: float
    outcome: str


def _result(syn, x0, v0, v_end, supply, max_fin_deg, outcome) -> DissipationResult:
    change = v_end - v0
    return DissipationResult(
        gamma=syn.gamma, order=syn.order, x0=tuple(float(a) for a in x0), v0=v0,
        storage_change=change, supply=supply, slack=supply - change,
        relative_slack=(supply - change) / v0, max_fin_deg=max_fin_deg, outcome=outcome,
    )  # fmt: skip


def dissipation(
    controller, vehicle, yaw_error0_rad: float, duration_s: float = 60.0, *, wsu: float = 1.0
) -> DissipationResult:
    """The dissipation inequality in MuJoCo from x(0) = [0, 0, ψ(0) − ψ_d] under w*(x).

    x(0) is set by a constant reference ψ_d = −yaw_error0_rad with the vehicle at ψ = 0;
    w1 = w*(x) (the synthesis's worst case, eq. 18) of the current state at every control
    step, held over the step.
    """
    syn = controller.synthesis
    sim = Simulator(vehicle)
    yaw_desired = -float(yaw_error0_rad)

    def worst_case(t_s: float) -> float:
        s = sim.state()
        x = np.array([s.nu[1], s.nu[5], wrap_angle(s.yaw_rad - yaw_desired)])
        return float(syn.w[0](x))

    storage = syn.storage_function
    try:
        record = run_steering(controller, lambda t: yaw_desired, duration_s, sim=sim,
                              process_disturbance=worst_case)  # fmt: skip
        outcome = record.metadata["outcome"]
    except AuvsimError as exc:
        record, outcome = exc.record, f"diverged ({type(exc).__name__})"
    x = steering_error_state(record)
    p_energy, w_energy = _energies(record, wsu)
    v = storage(x[[0, -1]])
    fin = math.degrees(float(np.abs(record["rudder_cmd_rad"]).max()))
    supply = syn.gamma**2 * w_energy - p_energy
    return _result(syn, x[0], float(v[0]), float(v[1]), supply, fin, outcome)


def model_dissipation(synthesis, x0, duration_s: float = 60.0) -> DissipationResult:
    """The same inequality on the synthesis's own polynomial model (no servo, no hold).

    ẋ = f(x) + g1(x) w*(x) + g2(x) u(x), integrated with the energies by ``solve_ivp``
    (rtol 1e-10). The slack is then −∫ HJI(x(t)) dt: zero for an exact storage function,
    the truncation's trace otherwise.
    """
    model, storage, gamma = synthesis.model, synthesis.storage_function, synthesis.gamma
    chi = np.asarray(model.chi, dtype=float)

    def evaluate(x):
        row = x[None, :]
        f = np.array([p(row)[0] for p in model.f])
        g1 = np.array([[p(row)[0] for p in r] for r in model.g1])
        g2 = np.array([[p(row)[0] for p in r] for r in model.g2])
        u = np.array([p(row)[0] for p in synthesis.u])
        w = np.array([p(row)[0] for p in synthesis.w])
        h = np.array([p(row)[0] for p in model.h1])
        return f + g1 @ w + g2 @ u, float(h @ h + u @ chi @ u), float(w @ w)

    def rhs(_t, y):
        dx, p2, w2 = evaluate(y[:-2])
        return [*dx, p2, w2]

    n = model.n
    sol = solve_ivp(rhs, (0.0, duration_s), [*np.asarray(x0, float), 0.0, 0.0],
                    rtol=1e-10, atol=1e-13, method="DOP853")  # fmt: skip
    end = sol.y[:, -1]
    v = storage(np.vstack([np.asarray(x0, float), end[:n]]))
    supply = gamma**2 * end[n + 1] - end[n]
    return _result(synthesis, x0, float(v[0]), float(v[1]), supply, math.nan,
                   "completed" if sol.success else sol.message)  # fmt: skip
