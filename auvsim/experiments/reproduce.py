"""``auvsim reproduce``: every experiment of the paper's §5, figures and ``report.md``.

Each experiment is a function ``(context) -> list[Row | Claim]`` that runs what it needs,
writes its figures and run records into the output directory and returns report rows
(paper value, ours, note) and the paper's claims it decides
(:class:`auvsim.experiments.report.Claim`: the number, the bound, the tolerance; the report
opens with their verdicts). :func:`reproduce` runs them in order with a progress line per
experiment.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from auvsim.experiments import analysis, figures
from auvsim.experiments import steering as experiments
from auvsim.experiments.report import AT_LEAST, AT_MOST, Claim, Row, fmt_number, write_report
from auvsim.physics.linearize import straight_flight
from auvsim.physics.noise import INTERVAL_GUARD
from auvsim.physics.vehicle import Vehicle, load_vehicle
from auvsim.runs import metrics
from auvsim.runs.compose import run_scenario
from auvsim.runs.controller_factory import synthesised
from auvsim.scenarios.scenario import NoiseConfig, load_scenario
from telemetry.record import RunRecord

#: Paper §4, W_su = 1, gamma = 1 (docs/design.md §4): Θ_s, eqs. (29a), (29b), (31a) and w1[2].
PAPER_THETA = np.array(
    [[3.9818, -2.7643, 0.2115], [-2.7643, 5.0947, 3.2261], [0.2115, 3.2261, 4.8898]]
)
PAPER_U1 = {(1, 0, 0): -1.35, (0, 1, 0): 1.95, (0, 0, 1): 1.0}
PAPER_W1 = {(1, 0, 0): 1.83e-4, (0, 1, 0): 8.21e-4, (0, 0, 1): 1.02e-3}
PAPER_U2 = {
    (2, 0, 0): 0.736, (1, 1, 0): -0.426, (1, 0, 1): 0.155,
    (0, 2, 0): -0.131, (0, 1, 1): -0.0997, (0, 0, 2): -1.74e-7,
}  # fmt: skip
PAPER_W2 = {
    (2, 0, 0): -3.87e-4, (1, 1, 0): 4.84e-4, (1, 0, 1): -2.32e-4,
    (0, 2, 0): -2.02e-4, (0, 1, 1): -5.66e-5, (0, 0, 2): -1.71e-4,
}  # fmt: skip
#: Paper §5.1: the W_su sweep and the two robustness cases.
WSU_SCENARIOS = {
    1.0: "steering",
    2.0: "steering_wsu2",
    5.0: "steering_wsu5",
    10.0: "steering_wsu10",
}
ROBUST_CASES = {
    "case I": ("robust_case1", 0.0038, 2.5),  # scenario, paper yaw MSE, paper rudder ±deg
    "case II": ("robust_case2", 0.0129, 6.0),
}
#: Sine sweep of the nonlinear MuJoCo loop: amplitude and frequencies [rad/s].
SWEEP_AMPLITUDE_DEG = 5.0
SWEEP_OMEGAS_RAD_S = (0.03, 0.1, 0.3)
STATE_NAMES = ("v", "r", "ψ−ψ_d")
#: Tolerances of the verdicts (docs/reproduce.md): Θ_s to 0.1 % (docs/design.md §4: the
#: paper rounded F), the printed gains to 1 % (3 digits printed), a ratio or a bound of a
#: noisy run to 2 % (as the path comparisons), a number printed in the paper's text to 10 %
#: with a noise band of 2 points (a value read from a figure: ±6° is not exact).
THETA_TOLERANCE_PCT = 0.1
GAIN_TOLERANCE_PCT = 1.0
NOISE_FRACTION = 0.02
PRINTED_VALUE_TOLERANCE_PCT = 10.0
PRINTED_VALUE_NOISE_PCT = 2.0


@dataclass
class Context:
    """What the experiments share: output directory, vehicle, collected figures."""

    out_dir: Path
    vehicle: Vehicle
    rerun: bool = True
    figures: list[Path] = field(default_factory=list)

    def save_run(self, name: str, record: RunRecord) -> None:
        """Record file (NPZ) and, if enabled, a rerun recording of one run."""
        record.save(self.out_dir / "runs" / f"{name}.npz")
        if self.rerun:
            experiments.write_recording(record, self.out_dir / "rrd" / f"{name}.rrd",
                                        self.vehicle, name)  # fmt: skip


def _pct(ours: float, paper: float) -> str:
    return f"{100 * (ours - paper) / abs(paper):+.2f} %"


def _fmt(x: float) -> str:
    return fmt_number(x)


# ---------------------------------------------------------------------------------------
# experiments


def synthesis(ctx: Context) -> list[Row]:
    """Θ_s and the first- and second-order terms of u and w1 against the paper (§4)."""
    law = synthesised("steering", ctx.vehicle.params, order=2, wsu=1.0, gamma=1.0)
    syn = law.synthesis
    rows = []
    theta = np.asarray(syn.theta)
    for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        rows.append(
            Row("Synthesis (W_su = 1, γ = 1)", f"Θ_s[{i + 1},{j + 1}]", f"{PAPER_THETA[i, j]}",
                f"{theta[i, j]:.4f}", _pct(theta[i, j], PAPER_THETA[i, j]))
        )  # fmt: skip
    for label, paper, poly in (
        ("u[1]", PAPER_U1, syn.u[0]),
        ("w1[1]", PAPER_W1, syn.w[0]),
        ("u[2]", PAPER_U2, syn.u[0]),
        ("w1[2]", PAPER_W2, syn.w[0]),
    ):
        for exponent, value in paper.items():
            ours = poly.coefficient(exponent)
            term = _term(exponent)
            note = _pct(ours, value) if abs(value) > 1e-6 else f"abs. diff {ours - value:+.2e}"
            rows.append(Row("Synthesis (W_su = 1, γ = 1)", f"{label} coefficient of {term}",
                            f"{value:g}", f"{ours:.4g}", note))  # fmt: skip
    rows.append(
        Row("Synthesis (W_su = 1, γ = 1)", "γ_min (smallest γ with a stabilising Riccati)",
            "—", f"{syn.gamma_min:.4f}", "paper designs at γ = 1")
    )  # fmt: skip
    return rows + _synthesis_claims(syn, theta)


def _term(exponent) -> str:
    """``(1, 1, 0)`` -> ``"x1·x2"``."""
    return "·".join(f"x{k + 1}" + ("²" if e == 2 else "") for k, e in enumerate(exponent) if e)


def _largest_deviation_pct(pairs) -> tuple[float, str]:
    """``(max |ours − paper| / |paper| [%], label of the largest)`` over ``(label, paper,
    ours)`` triples."""
    worst = max(pairs, key=lambda p: abs(p[2] - p[1]) / abs(p[1]))
    return 100 * abs(worst[2] - worst[1]) / abs(worst[1]), worst[0]


def _synthesis_claims(syn, theta) -> list[Claim]:
    ij = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
    theta_dev, theta_at = _largest_deviation_pct(
        [(f"Θ_s[{i + 1},{j + 1}]", PAPER_THETA[i, j], theta[i, j]) for i, j in ij]
    )

    def deviation(*terms):
        return _largest_deviation_pct(
            [(f"{label} {_term(e)}", value, poly.coefficient(e))
             for label, paper, poly in terms for e, value in paper.items()]
        )  # fmt: skip

    first, first_at = deviation(("u[1]", PAPER_U1, syn.u[0]), ("w1[1]", PAPER_W1, syn.w[0]))
    second, second_at = deviation(("u[2]", PAPER_U2, syn.u[0]), ("w1[2]", PAPER_W2, syn.w[0]))
    where = "§4 (Table 2's parameters)"
    return [
        Claim("The game Riccati equation (28) at W_su = 1, γ = 1 has the printed solution Θ_s.",
              f"{where}, eq. (28)", f"largest |Δ| of the 6 entries [%], {theta_at}",
              theta_dev, AT_MOST, THETA_TOLERANCE_PCT, 0.0,
              "our exact solve; the paper rounded F (docs/design.md §4)"),
        Claim("The first-order law and worst case are u[1], w1[1] as printed.",
              f"{where}, eqs. (29a), (29b)", f"largest |Δ| of 6 coefficients [%], {first_at}",
              first, AT_MOST, GAIN_TOLERANCE_PCT, 0.0, "the paper prints 3 digits"),
        Claim("The second-order terms u[2], w1[2] (HJI eq. 30) are as printed.",
              "§4, eqs. (30), (31a), (31b)", f"largest |Δ| of 12 coefficients [%], {second_at}",
              second, AT_MOST, GAIN_TOLERANCE_PCT, 0.0,
              "degree-3 storage term solved from the linear equations of eq. (30)"),
    ]  # fmt: skip


def steering_sweep(ctx: Context) -> list[Row]:
    """Figs 6-9: the three-step yaw run for W_su = 1, 2, 5, 10; R_a (eq. 32)."""
    rows, peak_ra, settling = [], {}, {}
    for i, (wsu, name) in enumerate(WSU_SCENARIOS.items()):
        scenario = load_scenario(name)
        record = run_scenario(scenario, vehicle=ctx.vehicle)
        ctx.save_run(name, record)
        ratio = experiments.attenuation(record, wsu)
        ctx.figures.append(
            figures.steering_response(
                record, ratio, wsu, ctx.out_dir / f"fig{6 + i}_wsu{wsu:g}.png"
            )
        )
        rows += steering_rows(f"Yaw steps, W_su = {wsu:g} (Fig. {6 + i})", record, scenario, wsu)
        peak_ra[wsu] = float(np.nanmax(ratio))
        settling[wsu] = float(np.mean([m.settling_time_s for *_, m in _steps(record, scenario)]))
    return rows + _steering_claims(peak_ra, settling)


def _steering_claims(peak_ra: dict, settling: dict) -> list[Claim]:
    """R_a ≤ 1 for every W_su; the transient faster for a smaller W_su."""
    worst = max(peak_ra, key=peak_ra.get)
    wsus = sorted(settling)
    growth = [(settling[b] - settling[a]) / settling[b] for a, b in zip(wsus, wsus[1:])]
    slowest = int(np.argmin(growth))
    times = ", ".join(f"{settling[w]:.1f}" for w in wsus)
    return [
        Claim("The attenuation ratio R_a of eq. (32) stays below γ² = 1 for W_su = 1, 2, 5, 10.",
              "§5.1 'Disturbance attenuation', eq. (32), Figs 6d–9d",
              f"max R_a(t) over the four runs, at W_su = {worst:g}", peak_ra[worst], AT_MOST,
              1.0, NOISE_FRACTION,
              "with the paper's noise (w1 PSD 10, w2 PSD 1e-5) and yaw steps; nearly all of "
              "R_a's numerator accrues in the step transients, so this does not test the L2 "
              "gain: see the eq. (14) row"),
        Claim("The transient is faster when W_su is smaller.", "§5.1, Figs 6a–9a",
              f"least relative rise of the mean 2 % settling time from one W_su to the next "
              f"(W_su {wsus[slowest]:g} → {wsus[slowest + 1]:g})", growth[slowest], AT_LEAST,
              0.0, NOISE_FRACTION, f"mean settling of the three steps: {times} s for W_su = "
              + ", ".join(f"{w:g}" for w in wsus)),
    ]  # fmt: skip


def steering_rows(section: str, record: RunRecord, scenario, wsu: float) -> list[Row]:
    """The report's rows of one yaw-step run (R_a of eq. 32, yaw MSE, max rudder, each
    step's overshoot and settling), as printed; also what ``auvsim bench --convergence``
    compares between physics steps."""
    ratio = experiments.attenuation(record, wsu)
    valid = ratio[np.isfinite(ratio)]
    holds = bool(np.all(valid <= 1.0))
    p = metrics.steering_penalty(experiments.steering_error_state(record),
                                 record["rudder_rad"], wsu)  # fmt: skip
    p2 = np.sum(p * p, axis=1)
    t = _schedule_time(record["t_s"], scenario.reference.switch_period_s)
    transient = np.zeros(t.shape, dtype=bool)
    for t0, t1 in _step_transients(record, scenario):
        transient |= (t >= t0) & (t < t1)
    share = float(np.sum(p2[transient]) / np.sum(p2))
    rows = [
        Row(section, "max R_a(t) of eq. (32) over the run", "≤ 1 (γ² = 1)",
            _fmt(valid.max()), ("holds" if holds else "EXCEEDS γ² = 1") + "; the paper's "
            "figure: p of eq. (8) with this run's W_su, w = [w1, w2]; "
            f"{100 * share:.1f} % of its numerator accrues in the step transients (each "
            "step to its 2 % settling), so it does not test the L2 gain (see the L2 gain "
            "section)"),
        Row(section, f"R_a of eq. (32) at {record['t_s'][-1]:g} s", "< 1",
            _fmt(valid[-1]), ""),
        Row(section, "yaw MSE [rad²]", "—",
            _fmt(metrics.yaw_mse(record["yaw_rad"], record["yaw_desired_rad"])), ""),
        Row(section, "max |δ_r| [deg]", "≤ 45",
            f"{math.degrees(np.abs(record['rudder_rad']).max()):.2f}", ""),
    ]  # fmt: skip
    return rows + _step_rows(section, record, scenario)


def _segment_index(t_s: np.ndarray, period_s: float) -> np.ndarray:
    """Reference segment of each record time, as the yaw schedule assigns it (the guard of
    :data:`auvsim.physics.noise.INTERVAL_GUARD`: a record's t = k T is MuJoCo's sum of
    steps, a little early or late, and ``t >= k T`` put a step's first row in the segment
    before at 10 ms, its settling 0.1 s short)."""
    return np.floor(np.asarray(t_s) / period_s + INTERVAL_GUARD)


def _schedule_time(t_s: np.ndarray, period_s: float) -> np.ndarray:
    """Record times as the yaw schedule reads them (shifted by the guard of
    :func:`_segment_index`), for windows that end or start at a step: the row at a step's
    t = k T belongs to the step whichever side of k T MuJoCo's summed time fell (at 10 ms
    it fell early, and ``t < k T`` put the step's first command into the window before)."""
    return np.asarray(t_s) + INTERVAL_GUARD * period_s


def _steps(record: RunRecord, scenario):
    """``(step time [s], from [deg], to [deg], StepMetrics)`` of each yaw step of the run."""
    t, period, start_deg = record["t_s"], scenario.reference.switch_period_s, 0.0
    index = _segment_index(t, period)
    for i, target_deg in enumerate(scenario.reference.yaw_deg):
        seg = index == i
        if not seg.any():
            return
        m = metrics.step_metrics(t[seg] - t[seg][0], np.degrees(record["yaw_rad"][seg]),
                                 start_deg, target_deg)  # fmt: skip
        yield i * period, start_deg, target_deg, m
        start_deg = target_deg


def _step_transients(record: RunRecord, scenario) -> list[tuple[float, float]]:
    """``[(step time, step time + 2 % settling time)]`` of each yaw step of the run [s]."""
    period = scenario.reference.switch_period_s
    return [(t0, t0 + min(m.settling_time_s, period)) for t0, _, _, m in _steps(record, scenario)]


def _step_rows(section: str, record: RunRecord, scenario) -> list[Row]:
    """Overshoot and 2 % settling time of each yaw step of the run."""
    return [
        Row(section, f"step {start_deg:+g}° → {target_deg:+g}°: overshoot, 2 % settling",
            "—", f"{m.overshoot_pct:.2f} %, {m.settling_time_s:.1f} s",
            "with the process and measurement noise of the run")
        for _, start_deg, target_deg, m in _steps(record, scenario)
    ]  # fmt: skip


def frequency_response(ctx: Context) -> list[Row]:
    """Fig. 10: bandwidth of ψ_d -> ψ per W_su; a sine sweep of the nonlinear MuJoCo loop."""
    lin = straight_flight(ctx.vehicle, 2.0)
    # the kinematic row psi_dot = r and the zero psi column are exact; FD leaves ~1e-7 there
    a3 = np.zeros((3, 3))
    a3[:2, :2] = lin.block(["v", "r"])
    a3[2, 1] = 1.0
    b3 = np.append(lin.block(["v", "r"], ["rudder"]).ravel(), 0.0)
    omega = np.geomspace(1e-3, 3.0, 300)
    responses, rows, bandwidths = {}, [], {}
    for wsu in WSU_SCENARIOS:
        law = synthesised("steering", ctx.vehicle.params, order=1, wsu=wsu)
        gain = law.synthesis.linear_gain
        bw = analysis.bandwidth_rad_s(a3, b3, gain)
        bandwidths[wsu] = bw
        responses[f"W_su = {wsu:g}"] = analysis.closed_loop_yaw_response(a3, b3, gain, omega)
        rows.append(
            Row("Frequency response (Fig. 10)", f"−3 dB bandwidth ψ_d→ψ, W_su = {wsu:g} [rad/s]",
                "within 0.1 (claimed for all four)", f"{bw:.3f}",
                "meets" if bw <= 0.1 else "above 0.1 rad/s: the claim does not hold here")
        )  # fmt: skip
    # sine sweep, W_su = 1, second-order law, no noise, against the linear loop with servo
    law = synthesised("steering", ctx.vehicle.params, order=2, wsu=1.0)
    gains, phases = [], []
    for w in SWEEP_OMEGAS_RAD_S:
        g, p = experiments.sine_sweep_point(law, ctx.vehicle, w, math.radians(SWEEP_AMPLITUDE_DEG))
        h = experiments.servo_loop_response(lin, law.synthesis.linear_gain, [w])[0]
        gains.append(g)
        phases.append(p)
        rows.append(
            Row("Frequency response (Fig. 10)", f"MuJoCo sine sweep ±{SWEEP_AMPLITUDE_DEG:g}° at "
                f"{w:g} rad/s: gain (phase)", "—", f"{g:.4f} ({math.degrees(p):.1f}°)",
                f"linear loop with fin servo: {abs(h):.4f} ({math.degrees(np.angle(h)):.1f}°)")
        )  # fmt: skip
    ctx.figures.append(
        figures.frequency_response(
            omega, responses,
            {"MuJoCo sweep, W_su = 1": (np.array(SWEEP_OMEGAS_RAD_S), np.array(gains),
                                        np.array(phases))},
            ctx.out_dir / "fig10_frequency_response.png",
        )
    )  # fmt: skip
    widest = max(bandwidths, key=bandwidths.get)
    return rows + [
        Claim("The closed loop's bandwidth ψ_d → ψ is within 0.1 rad/s for all four W_su.",
              "§5.1 'Closed-loop frequency response', Fig. 10",
              f"largest −3 dB bandwidth [rad/s], W_su = {widest:g}", bandwidths[widest],
              AT_MOST, 0.1, NOISE_FRACTION * 0.1,
              "linear closed loop of each design; per W_su: " + ", ".join(
                  f"{w:g}: {b:.3f}" for w, b in bandwidths.items()) + " rad/s"),
    ]  # fmt: skip


def _quiet(scenario):
    """The scenario without process and measurement noise."""
    none = NoiseConfig("none")
    return replace(scenario, disturbance=replace(scenario.disturbance, process=none,
                                                 measurement=none))  # fmt: skip


def _steady_windows(scenario, quiet_record) -> list[tuple[float, float]]:
    """From each yaw step's 2 % settling time (measured on the noise-free run) to the next
    step [s]."""
    period = scenario.reference.switch_period_s
    return [
        (t0 + m.settling_time_s, (i + 1) * period)
        for i, (t0, _, _, m) in enumerate(_steps(quiet_record, scenario))
    ]


def _steps_text(scenario) -> str:
    return "/".join(f"{a:+g}" for a in scenario.reference.yaw_deg) + "°"


def robustness(ctx: Context) -> list[Row]:
    """Figs 11-12: Gaussian (case I) and non-Gaussian (case II) noise; yaw MSE, rudder."""
    from auvsim.experiments.gain import rudder_servo_tau_s
    from auvsim.physics.simulator import Simulator

    rows, records, signals = [], {}, {}
    servo_tau = rudder_servo_tau_s(Simulator(ctx.vehicle))
    for label, (name, paper_mse, paper_rudder_deg) in ROBUST_CASES.items():
        scenario = load_scenario(name)
        record = run_scenario(scenario, vehicle=ctx.vehicle)
        quiet_record = run_scenario(_quiet(scenario), vehicle=ctx.vehicle)
        ctx.save_run(name, record)
        records[label] = record
        dist = scenario.disturbance
        _, w2 = dist.make_noises(scenario.run.seed)
        signals[f"{label} w2"] = w2.samples(int(scenario.run.duration_s / w2.sample_time_s))
        mse = metrics.yaw_mse(record["yaw_rad"], record["yaw_desired_rad"])
        quiet_mse = metrics.yaw_mse(quiet_record["yaw_rad"], quiet_record["yaw_desired_rad"])
        peak, p99 = metrics.rudder_amplitude(record["rudder_rad"])
        windows = _steady_windows(scenario, quiet_record)
        t = _schedule_time(record["t_s"], scenario.reference.switch_period_s)
        steady = np.zeros(t.shape, dtype=bool)
        for t0, t1 in windows:
            steady |= (t >= t0) & (t < t1)
        _, p99_steady = metrics.rudder_amplitude(record["rudder_rad"][steady])
        fin = metrics.rudder_sweep(t, record["rudder_rad"], windows)
        cmd = metrics.rudder_sweep(t, record["rudder_cmd_rad"], windows)
        c = scenario.controller
        law = synthesised("steering", ctx.vehicle.params, speed_m_s=scenario.run.speed_m_s,
                          order=c.order, wsu=c.wsu, gamma=c.gamma)  # fmt: skip
        k3 = abs(float(np.asarray(law.synthesis.linear_gain)[2]))
        sigma_w2 = math.sqrt(dist.measurement.variance)
        from_w2 = k3 * dist.c_s3 * sigma_w2
        through_servo = analysis.held_noise_through_lag(dist.sample_time_s, servo_tau)
        windows_text = ", ".join(f"{a:.1f}–{b:.0f} s" for a, b in windows)
        sec = f"Robustness {label} (Fig. 12)"
        swept = max(fin.half_ranges_rad)
        rows += [
            Claim(f"With {'Gaussian' if label == 'case I' else 'non-Gaussian'} measurement "
                  f"noise ({label}) the yaw MSE is {paper_mse}.",
                  f"§5.1 'Robustness analysis', {label}, Fig. 12", "|ours − paper| / paper [%]",
                  100 * abs(mse - paper_mse) / paper_mse, AT_MOST, PRINTED_VALUE_TOLERANCE_PCT,
                  PRINTED_VALUE_NOISE_PCT, f"ours {_fmt(mse)} rad², noise-free {_fmt(quiet_mse)}: "
                  "most of it is the step transients, and the paper's yaw steps are not given "
                  f"(ours {_steps_text(scenario)})"),
            Claim(f"The rudder moves about ±{paper_rudder_deg:g}° ({label}).",
                  f"§5.1 'Robustness analysis', {label}, Fig. 12b/d",
                  "|ours − paper| / paper [%] of the steady-state range swept (± half "
                  "peak-to-peak, widest window)",
                  100 * abs(math.degrees(swept) - paper_rudder_deg) / paper_rudder_deg,
                  AT_MOST, PRINTED_VALUE_TOLERANCE_PCT, PRINTED_VALUE_NOISE_PCT,
                  f"ours ±{math.degrees(swept):.2f}° at the fin between steps (std "
                  f"{math.degrees(fin.std_rad):.2f}°); the paper does not say which measure"),
        ]  # fmt: skip
        rows += [
            Row(sec, "yaw MSE [rad²]", f"{paper_mse}", _fmt(mse),
                _pct(mse, paper_mse) + "; the paper's yaw steps are not given (ours "
                f"{_steps_text(scenario)}); the same run without noise: {_fmt(quiet_mse)}"),
            Row(sec, "rudder, 99th pct. of |δ_r| in steady state [deg]",
                f"±{paper_rudder_deg:g}", f"±{math.degrees(p99_steady):.2f}",
                f"max |δ_r| {math.degrees(peak):.1f}° (at the steps), 99th pct. overall "
                f"{math.degrees(p99):.1f}°; steady state = {windows_text} (from each step's 2 % "
                "settling in the noise-free run to the next step)"),
            Row(sec, "rudder range swept in steady state between steps, ± half peak-to-peak "
                "[deg]", f"±{paper_rudder_deg:g}",
                " / ".join(f"±{math.degrees(h):.2f}" for h in fin.half_ranges_rad),
                f"fin angle (servo output) per window {windows_text}; the command sweeps "
                + " / ".join(f"±{math.degrees(h):.2f}" for h in cmd.half_ranges_rad)),
            Row(sec, "rudder standard deviation in steady state [deg]", f"±{paper_rudder_deg:g}",
                f"{math.degrees(fin.std_rad):.2f}",
                f"commanded {math.degrees(cmd.std_rad):.2f}°; w2 alone through the yaw gain: "
                f"|K3| C_s3 σ_w2 = {k3:.3f} × {dist.c_s3:g} × {sigma_w2:.4g} rad = "
                f"{math.degrees(from_w2):.2f}° commanded, × {through_servo:.3f} through the "
                f"{servo_tau:g} s fin servo (held {dist.sample_time_s:g} s samples) = "
                f"{math.degrees(from_w2 * through_servo):.2f}° at the fin: the rudder's "
                "steady-state activity is the measurement noise"),
        ]  # fmt: skip
    case1, case2 = (load_scenario(v[0]) for v in ROBUST_CASES.values())
    m1, m2 = case1.disturbance.measurement, case2.disturbance.measurement
    paper_ratio = ROBUST_CASES["case II"][1] / ROBUST_CASES["case I"][1]
    rows.append(
        Row("Robustness case II (Fig. 12)",
            f"why case II's MSE is not {paper_ratio:.1f}x case I's", "—", "—",
            f"w2 has mean {m1.mean:g} and variance {m1.variance:g} in case I, mean {m2.mean:g} "
            f"and variance {m2.variance:g} in case II (scenario files); w2 reaches the loop "
            f"only through C_s3 = {case2.disturbance.c_s3:g} on the yaw measurement, and a "
            "near-linear loop's MSE depends on the first two moments only, so skewness and "
            f"kurtosis cannot multiply it by {paper_ratio:.1f}; most of our MSE is the step "
            "transients (the noise-free MSE in each case's row); the same variance gives the "
            "same rudder std in both cases, so the paper's ±6° of case II is not a std either: "
            "heavier tails widen only the range swept")
    )  # fmt: skip
    sample_time = case1.disturbance.sample_time_s
    ctx.figures.append(figures.noise_signals(signals, ctx.out_dir / "fig11_noise.png", sample_time))
    ctx.figures.append(figures.robustness(records, ctx.out_dir / "fig12_robustness.png"))
    return rows


def _path_setup_rows(ctx: Context) -> list[Row]:
    """The setup notes of §5.2, every number from the circle scenario or the model."""
    from auvsim.runs.controller_factory import turn_feedforward

    circle = load_scenario("path_circle")
    speed, radius = circle.run.speed_m_s, float(circle.path_spec["radius_m"])
    lookahead = circle.guidance.lookahead_m
    c = circle.controller
    law = synthesised("steering", ctx.vehicle.params, speed_m_s=speed,
                                  order=c.order, wsu=c.wsu, gamma=c.gamma)  # fmt: skip
    k = np.asarray(law.synthesis.linear_gain, dtype=float)
    ff = turn_feedforward(ctx.vehicle.params, speed)
    rate = speed / radius  # steady turn on the circle [rad/s]
    v_ss, delta_ss = ff.trim(rate)
    # delta = K1 v + K2 r + K3 e holds the turn's rudder only with this heading error
    heading = (delta_ss - k[0] * v_ss - k[1] * rate) / k[2]
    offset = lookahead * math.tan(abs(heading))
    start = circle.start.position_ned_m
    depth = float(circle.path_spec["depth_m"])
    start_text = "(" + ", ".join(f"{a:g}" for a in start) + ")"
    return [
        Row("Path following: setup", "steering law on curved paths", "NHSF on [v, r, ψ−ψ_d]",
            "NHSF + steady-turn feedforward", f"on the {radius:g} m circle at {speed:g} m/s "
            f"(r = {rate:.4g} rad/s, rudder {math.degrees(delta_ss):.2f}°) the integral-free "
            f"law alone holds the turn's rudder only with a {math.degrees(abs(heading)):.2f}° "
            f"heading error, i.e. {offset:.2f} m of path offset at Ξ = {lookahead:g} m "
            "(linear steady turn of the design model); [guidance] turn_feedforward = false "
            "restores the paper's structure"),
        Row("Path following: setup", "3-D circle depth error", "Fig. 15f",
            "0 (start on the path's depth)", f"the paper's start {start_text} is at the path "
            f"depth z_D = {depth:g} m, so the depth loop has nothing to correct; the shipped "
            "path_helix scenario exercises it"),
    ]  # fmt: skip


def path_following(ctx: Context) -> list[Row]:
    """§5.2, Figs 13-15 and Table 4: straight, spline and 3-D circle paths, NHSF and AFPID."""
    from auvsim.experiments import paths as path_experiments

    results = path_experiments.run_all()
    for (path, kind), record in results.items():
        ctx.save_run(f"path_{path}_{kind}", record)
    ctx.figures += path_experiments.plot_all(results, ctx.out_dir)
    notes = _path_setup_rows(ctx)
    return notes + path_experiments.table4_rows(results)


def l2_gain(ctx: Context) -> list[Row]:
    """The L2-gain experiment (eq. 14) where it can fail: γ = 1 and 1.2 γ_min, orders 1-3."""
    from functools import partial

    from auvsim.experiments import gain

    design = partial(synthesised, "steering", ctx.vehicle.params, wsu=1.0)
    result = gain.study(ctx.vehicle, synthesised=design)
    ctx.figures.append(figures.l2_gain(result, ctx.out_dir / "fig_l2_gain.png"))
    return gain.report_rows(result)


def beyond_paper(ctx: Context) -> list[Row]:
    """Beyond the paper (issue 19): integral action in currents, the servo in the model,
    the odd surrogate of v|v| (:mod:`auvsim.experiments.beyond`)."""
    from auvsim.experiments import beyond

    return beyond.section(ctx)


EXPERIMENTS: dict[str, Callable[[Context], list[Row | Claim]]] = {
    "synthesis": synthesis,
    "steering": steering_sweep,
    "frequency": frequency_response,
    "robustness": robustness,
    "paths": path_following,
    "gain": l2_gain,
    "beyond": beyond_paper,
}
#: What ``auvsim reproduce`` runs by default: the paper's own sections. ``beyond`` (three
#: 200-run campaigns, minutes of CPU) runs when named in ``only``.
PAPER_SECTIONS = tuple(name for name in EXPERIMENTS if name != "beyond")


def _progress(i: int, n: int, name: str, seconds: float | None) -> None:
    bar = "#" * i + "." * (n - i)
    tail = "" if seconds is None else f" done in {seconds:.1f} s"
    print(f"\r[{bar}] {i}/{n} {name}{tail}", file=sys.stderr, flush=True)


def reproduce(
    out_dir: str | Path,
    *,
    only: tuple[str, ...] | None = None,
    vehicle: Vehicle | None = None,
    rerun: bool = True,
    progress: Callable[[int, int, str, float | None], None] = _progress,
) -> Path:
    """Run the experiments (the paper's, :data:`PAPER_SECTIONS`, or the names in ``only``)
    and write ``OUT/report.md``.

    Returns the report's path. ``verdicts.json`` (the claims and their verdicts), figures
    (PNG), run records (``runs/*.npz``) and rerun recordings (``rrd/*.rrd``) are written
    beside it.
    """
    names = PAPER_SECTIONS if only is None else only
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        from auvsim.errors import ConfigError

        raise ConfigError(f"experiment {unknown[0]!r}: expected one of {', '.join(EXPERIMENTS)}")
    ctx = Context(Path(out_dir), vehicle or load_vehicle(), rerun=rerun)
    rows: list[Row | Claim] = []
    start = time.perf_counter()
    for i, name in enumerate(names):
        progress(i, len(names), name, None)
        t0 = time.perf_counter()
        rows += EXPERIMENTS[name](ctx)
        progress(i + 1, len(names), name, time.perf_counter() - t0)
    preamble = (
        "Every number in the 'ours' column was measured by `auvsim reproduce` on this run "
        f"({time.perf_counter() - start:.0f} s wall time); the model is `model/infante.xml` "
        "with the coefficients derived from the paper (see model/README.md)."
    )
    return write_report(
        ctx.out_dir / "report.md", rows, title="auvsim: reproduction of the NHSF steering paper",
        preamble=preamble, figures=ctx.figures,
    )  # fmt: skip
