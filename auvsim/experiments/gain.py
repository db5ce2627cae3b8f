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

import mujoco
import numpy as np
from scipy import linalg
from scipy.integrate import solve_ivp

from auvsim.errors import AuvsimError, ConfigError
from auvsim.experiments.steering import steering_error_state
from auvsim.physics.simulator import Simulator
from auvsim.runs import metrics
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
AMPLITUDES_N = (10.0, 100.0, 300.0, 600.0, 1000.0, 2000.0)
#: Length of the long signals (pulse, sinusoid, chirp) and of the zero tail after every
#: signal, so the response's energy after the disturbance counts too [s].
LONG_S = 150.0
SHORT_PULSE_S = 5.0
TAIL_S = 30.0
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
    """The signals of the experiment at one amplitude [N]: the peak-frequency signal, the
    same with the opposite sign (the nonlinear loop is not odd: the paper's v|v| = v²
    makes the even terms of u[2] act one way), a chirp and a short pulse.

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
    negative = Disturbance(f"{peak.name}, negative", peak.kind, -amplitude_n,
                           peak.duration_s, peak.omega_rad_s)  # fmt: skip
    return [
        peak,
        negative,
        Disturbance(f"chirp {w0:g}–{w1:g} rad/s, {LONG_S:g} s", "chirp", amplitude_n, LONG_S),
        Disturbance(f"pulse {SHORT_PULSE_S:g} s", "pulse", amplitude_n, SHORT_PULSE_S),
    ]


# ---------------------------------------------------------------------------------------
# one run and its energy ratio


def _energies(record, wsu: float, state_weights=(1.0, 1.0, 1.0)):
    """(∫‖p‖² dt, ∫‖w‖² dt) of a steering record; see the module docstring for the rules."""
    t = np.asarray(record["t_s"])
    p = metrics.steering_penalty(steering_error_state(record), record["rudder_rad"], wsu,
                                 state_weights)  # fmt: skip
    p_energy = float(np.trapezoid(np.sum(p * p, axis=1), t))
    w = np.asarray(record["w1_n"])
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
    """The point of smallest |amplitude| whose ratio exceeds γ² (``None`` if none does)."""
    over = [p for p in points if p.ratio_over_gamma_sq > 1.0]
    return min(over, key=lambda p: abs(p.amplitude_n)) if over else None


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


def _rudder_actuator(sim: Simulator) -> int:
    return mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_ACTUATOR, "rudder")


def rudder_servo_tau_s(sim: Simulator) -> float:
    """Time constant of the rudder servo (first-order filter ``dynprm[0]``) [s]."""
    return float(sim.model.actuator_dynprm[_rudder_actuator(sim), 0])


def dissipation(
    controller,
    vehicle,
    yaw_error0_rad: float,
    duration_s: float = 60.0,
    *,
    wsu: float = 1.0,
    servo_tau_s: float | None = None,
) -> DissipationResult:
    """The dissipation inequality in MuJoCo from x(0) = [0, 0, ψ(0) − ψ_d] under w*(x).

    x(0) is set by a constant reference ψ_d = −yaw_error0_rad with the vehicle at ψ = 0;
    w1 = w*(x) (the synthesis's worst case, eq. 18) of the current state at every control
    step, held over the step. ``servo_tau_s`` replaces the rudder servo's time constant
    (the synthesis's model has none: δ = u(x) at once).
    """
    syn = controller.synthesis
    sim = Simulator(vehicle)
    if servo_tau_s is not None:
        sim.model.actuator_dynprm[_rudder_actuator(sim), 0] = float(servo_tau_s)
    yaw_desired = -float(yaw_error0_rad)
    servo = _servo_aware(syn)

    def worst_case(t_s: float) -> float:
        s = sim.state()
        x = np.array([s.nu[1], s.nu[5], wrap_angle(s.yaw_rad - yaw_desired)])
        if servo:
            x = np.append(x, s.rudder_rad)
        return float(syn.w[0](x))

    storage = syn.storage_function
    try:
        record = run_steering(controller, lambda t: yaw_desired, duration_s, sim=sim,
                              process_disturbance=worst_case)  # fmt: skip
        outcome = record.metadata["outcome"]
    except AuvsimError as exc:
        record, outcome = exc.record, f"diverged ({type(exc).__name__})"
    x = steering_error_state(record)
    if servo:
        x = np.column_stack([x, record["rudder_rad"]])
        p_energy, w_energy = _servo_energies(record, syn, x)
    else:
        p_energy, w_energy = _energies(record, wsu)
    v = storage(x[[0, -1]])
    fin = math.degrees(float(np.abs(record["rudder_cmd_rad"]).max()))
    supply = syn.gamma**2 * w_energy - p_energy
    return _result(syn, x[0], float(v[0]), float(v[1]), supply, fin, outcome)


def _servo_aware(synthesis) -> bool:
    """The synthesis's model has the rudder servo as its last state (``delta``), the law's
    output its command (:func:`controllers.planes.with_servo`)."""
    return tuple(synthesis.model.state_names) == ("v", "r", "psi_e", "delta")


def _servo_energies(record, synthesis, z):
    """(∫‖p‖² dt, ∫‖w‖² dt) for a servo-aware design: p = [h1(z); l12 u_cmd] with z =
    [v, r, ψ − ψ_d, δ] (δ the actual fin, a state, by the trapezoid rule) and u_cmd the
    servo command (held over each control period: the exact sum, as for w1)."""
    t = np.asarray(record["t_s"])
    h = np.stack([p(z) for p in synthesis.model.h1], axis=-1)
    cmd = np.asarray(record["rudder_cmd_rad"], dtype=float)
    chi = float(np.asarray(synthesis.model.chi).reshape(-1)[0])
    held = float(np.sum(chi * cmd[:-1] ** 2 * np.diff(t)))  # the command is held, as w1
    w = np.asarray(record["w1_n"])
    p_energy = float(np.trapezoid(np.sum(h * h, axis=1), t)) + held
    return p_energy, float(np.sum(w[:-1] ** 2 * np.diff(t)))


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


# ---------------------------------------------------------------------------------------
# the whole study (``auvsim reproduce --only gain``)

#: Designs: the paper's γ = 1 and one near γ_min, where the bound is tight.
GAMMA_MIN_FACTOR = 1.2
ORDERS = (1, 2, 3)
#: Yaw error of x(0) for the dissipation runs [rad], and their length [s].
DISSIPATION_YAW_ERROR_RAD = math.radians(5.0)
DISSIPATION_S = 60.0
#: Amplitude of the headline check (small: the linear regime) [N].
SMALL_AMPLITUDE_N = 10.0


@dataclass
class GainStudy:
    """Everything the report's L2-gain section and figure show.

    ``norms[gamma] = (‖T‖∞, ω_peak, grid maximum)``; ``points`` every run;
    ``dissipation[(gamma, order)] = (MuJoCo result, polynomial-model result)``.
    """

    gamma_min: float
    gammas: tuple
    norms: dict
    points: list
    dissipation: dict
    servo_tau_s: float = math.nan
    fast_servo: tuple = ()


#: Rudder servo time constant of the control run that shows what the servo costs [s].
FAST_SERVO_TAU_S = 0.01


def study(vehicle, *, synthesised, amplitudes=None, orders=None) -> GainStudy:
    """Run the L2-gain experiment for γ = 1 and γ = 1.2 γ_min, orders ``orders``.

    ``synthesised(order=, gamma=)`` returns the NHSF controller (W_su = 1). At γ = 1 only
    the peak-frequency signal is run (its ratio is ~1e-6 γ²); near γ_min all three.
    Default ``amplitudes`` :data:`AMPLITUDES_N` [N], ``orders`` :data:`ORDERS`.
    """
    amplitudes = AMPLITUDES_N if amplitudes is None else tuple(amplitudes)
    orders = ORDERS if orders is None else tuple(orders)
    g_min = synthesised(order=1, gamma=1.0).synthesis.gamma_min
    gammas = (1.0, GAMMA_MIN_FACTOR * g_min)
    norms, points, diss = {}, [], {}
    for gamma in gammas:
        for order in orders:
            law = synthesised(order=order, gamma=gamma)
            if gamma not in norms:
                loop = linear_loop(law.synthesis)
                norm, omega = hinf_norm(loop)
                grid = max(loop.gain(w) for w in np.concatenate([[0], np.geomspace(1e-3, 10, 400)]))
                norms[gamma] = (norm, omega, grid)
            omega = norms[gamma][1]
            for amplitude in amplitudes:
                signals = disturbance_signals(omega, amplitude)
                for signal_ in signals if gamma != 1.0 else signals[:1]:
                    points.append(gain_point(law, signal_, vehicle))
            x0 = (0.0, 0.0, DISSIPATION_YAW_ERROR_RAD)
            diss[(gamma, order)] = (
                dissipation(law, vehicle, DISSIPATION_YAW_ERROR_RAD, DISSIPATION_S),
                model_dissipation(law.synthesis, x0, DISSIPATION_S),
            )
    law = synthesised(order=max(orders), gamma=1.0)
    fast = dissipation(law, vehicle, DISSIPATION_YAW_ERROR_RAD, DISSIPATION_S,
                       servo_tau_s=FAST_SERVO_TAU_S)  # fmt: skip
    tau = rudder_servo_tau_s(Simulator(vehicle))
    return GainStudy(g_min, gammas, norms, points, diss, tau, (FAST_SERVO_TAU_S, fast))


def _fmt(x: float) -> str:
    """4 significant digits; |x| < 1e-12 prints as 0."""
    return "0" if abs(x) < 1e-12 else f"{x:.4g}"


def _design(gamma: float, g_min: float) -> str:
    return "γ = 1 (paper)" if gamma == 1.0 else f"γ = {gamma / g_min:g} γ_min = {gamma:.4g}"


def report_rows(s: GainStudy) -> list:
    """Report rows of the L2-gain section (see :func:`study`)."""
    from auvsim.experiments.report import Row

    sec = "L2 gain (eq. 14): finite-energy w1 through the nonlinear MuJoCo loop, x(0) = 0"
    rows = [
        Row(sec, "γ_min (W_su = 1, smallest γ with a stabilising Riccati)", "—",
            f"{s.gamma_min:.4g}", "from the synthesis's bisection on eq. (28)"),
    ]  # fmt: skip
    for gamma in s.gammas:
        norm, omega, grid = s.norms[gamma]
        rows.append(
            Row(sec, f"‖T(w1→p)‖∞ of the linear closed loop, {_design(gamma, s.gamma_min)}",
                "≤ γ", _fmt(norm),
                f"Hamiltonian bisection; peak at ω = {_fmt(omega)} rad/s; max over a "
                f"400-point frequency grid {_fmt(grid)}; (‖T‖∞/γ)² = {_fmt((norm / gamma) ** 2)}")
        )  # fmt: skip
    for gamma in s.gammas:
        design = _design(gamma, s.gamma_min)
        for order in sorted({p.order for p in s.points}):
            for sig in dict.fromkeys(p.signal for p in s.points if p.gamma == gamma):
                pts = [p for p in s.points if (p.gamma, p.order, p.signal) == (gamma, order, sig)]
                free = [p for p in pts if not p.saturated]
                best = max(free, key=lambda p: p.ratio_over_gamma_sq) if free else None
                first = first_exceedance(pts)
                listing = ", ".join(
                    f"{p.amplitude_n:g} N: {_fmt(p.ratio_over_gamma_sq)}" + "*" * p.saturated
                    for p in pts
                )
                where = ("none exceeds γ²" if first is None else
                         f"first > γ² at {first.amplitude_n:g} N (fins "
                         f"{'saturated' if first.saturated else 'unsaturated'}, "
                         f"max {first.max_fin_deg:.1f}°)")  # fmt: skip
                rows.append(
                    Row(sec, f"max ∫‖p‖²/∫‖w‖² ÷ γ², fins unsaturated, {design}, order {order}, "
                        f"{sig}", "≤ 1",
                        "—" if best is None else
                        f"{_fmt(best.ratio_over_gamma_sq)} (at {best.amplitude_n:g} N)",
                        f"{where}; per amplitude (* = fins saturated): {listing}")
                )  # fmt: skip
    near = s.gammas[-1]
    small = [p for p in s.points if p.gamma == near and p.kind == "peak"
             and p.amplitude_n == SMALL_AMPLITUDE_N]  # fmt: skip
    for p in small:
        tight = 0.5 <= p.ratio_over_gamma_sq <= 1.0
        rows.append(
            Row(sec, f"ratio ÷ γ² at {_design(near, s.gamma_min)}, order {p.order}, "
                f"{p.signal}, {p.amplitude_n:g} N", "≤ 1 (tight near γ_min)",
                _fmt(p.ratio_over_gamma_sq),
                "within [0.5, 1]: the bound is tight, not vacuous" if tight
                else "outside [0.5, 1]")
        )  # fmt: skip
    bad = [p for p in s.points if not p.saturated and p.ratio_over_gamma_sq > 1.0]
    rows.append(
        Row(sec, "runs above γ² with the fins unsaturated", "none (eq. 14)",
            str(len(bad)), "holds" if not bad else
            "does not hold: " + "; ".join(f"{p.signal} {p.amplitude_n:g} N order {p.order}"
                                          for p in bad))
    )  # fmt: skip
    sec_d = "L2 gain: dissipation V(x(T)) − V(x(0)) ≤ ∫(γ²‖w‖² − ‖p‖²)dt along w = w*(x)"
    for (gamma, order), (mj, model) in s.dissipation.items():
        holds = mj.slack >= 0
        rows.append(
            Row(sec_d, f"(supply − ΔV) / V(x(0)), {_design(gamma, s.gamma_min)}, order {order}, "
                f"x(0) = [0, 0, {math.degrees(mj.x0[2]):g}°], {DISSIPATION_S:g} s", "≥ 0",
                _fmt(mj.relative_slack),
                ("holds" if holds else "violated") + f" in MuJoCo (ΔV = {_fmt(mj.storage_change)}, "
                f"supply {_fmt(mj.supply)}, max fin {mj.max_fin_deg:.1f}°, {mj.outcome}); on the "
                f"synthesis's polynomial model {_fmt(model.relative_slack)} (0 for an exact V "
                "along its worst case: the integrated HJI residual)")
        )  # fmt: skip
    rows += _gain_claims(s)
    if s.fast_servo:
        tau, fast = s.fast_servo
        rows.append(
            Row(sec_d, f"the same with a {tau:g} s rudder servo (model: {s.servo_tau_s:g} s), "
                f"{_design(fast.gamma, s.gamma_min)}, order {fast.order}", "≥ 0",
                _fmt(fast.relative_slack),
                "along w* the inequality is an equality for the synthesis's model (δ = u(x) "
                "at once); what MuJoCo leaves beyond it is mostly the fin servo's lag, "
                "which the synthesis does not model")
        )  # fmt: skip
    return rows


def _gain_claims(s: GainStudy) -> list:
    """The verdicts of eq. (14) (fins free), of the order's effect and of the dissipation
    inequality at the paper's design (:class:`auvsim.experiments.report.Claim`)."""
    from auvsim.experiments.report import AT_LEAST, AT_MOST, Claim

    free = [p for p in s.points if not p.saturated]
    worst = max(free, key=lambda p: p.ratio_over_gamma_sq)
    orders = sorted({p.order for p in free})
    near = s.gammas[-1]

    def worst_of(order):
        return max(p.ratio_over_gamma_sq for p in free if p.order == order and p.gamma == near)

    low, high = worst_of(orders[0]), worst_of(orders[-1])
    paper = {order: mj for (gamma, order), (mj, _) in s.dissipation.items() if gamma == 1.0}
    least = min(paper, key=lambda o: paper[o].relative_slack)
    claims = [
        Claim("With the fins free the closed loop has L2 gain ≤ γ: ∫‖p‖² ≤ γ² ∫‖w‖² from "
              "x(0) = 0.", "§3, eq. (14); §5.1 'Disturbance attenuation'",
              f"max ∫‖p‖²/∫‖w‖² ÷ γ² over {len(free)} unsaturated runs "
              f"({_design(worst.gamma, s.gamma_min)}, order {worst.order}, {worst.signal}, "
              f"{worst.amplitude_n:g} N)", worst.ratio_over_gamma_sq, AT_MOST, 1.0, 0.02,
              "finite-energy w1 through the MuJoCo loop; near γ_min the bound is tight, at γ = 1 "
              f"it is ~{1 / max(p.ratio_over_gamma_sq for p in free if p.gamma == 1.0):.0e} "
              "times above; saturated runs (eq. 14 assumes free fins) exceed it"),
        Claim("A higher Taylor order attenuates disturbances better.",
              "§5.1 'Disturbance attenuation'; §1",
              f"(worst ratio order {orders[0]} − order {orders[-1]}) / order {orders[0]}, "
              f"fins free, {_design(near, s.gamma_min)}", (low - high) / low, AT_LEAST, 0.0,
              0.02, f"worst unsaturated ratio ÷ γ²: order {orders[0]} {_fmt(low)}, order "
              f"{orders[-1]} {_fmt(high)}; the linear term sets it near x = 0"),
    ]  # fmt: skip
    if paper:
        claims.append(
            Claim("The storage function of the HJI solution satisfies the dissipation "
                  "inequality V(x(T)) − V(x(0)) ≤ ∫(γ²‖w‖² − ‖p‖²) along w*(x).",
                  "§3, eqs. (13)–(24)",
                  f"least (supply − ΔV) / V(x(0)) in MuJoCo, γ = 1, order {least}, "
                  f"x(0) = [0, 0, {math.degrees(paper[least].x0[2]):g}°], {DISSIPATION_S:g} s",
                  paper[least].relative_slack, AT_LEAST, 0.0, 0.005,
                  "on the synthesis's own polynomial model the slack is ~0 (equality along "
                  "w*); MuJoCo's deficit is mostly the fin servo's lag, which the synthesis "
                  "does not model (see the dissipation rows)")
        )  # fmt: skip
    return claims
