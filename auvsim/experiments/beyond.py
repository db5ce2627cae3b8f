"""``auvsim reproduce --only beyond``: the NHSF design beyond the paper (issue 19).

Three weaknesses of the paper's law that a vehicle in real water meets, and what the
options of :mod:`controllers.nhsf` (``integral``, ``servo_tau_s``, ``abs_terms="odd"``) do
about them, each measured in MuJoCo:

- **currents**: :func:`current_checks`: the heading held at 0 in a 0.5 m/s current at 90°
  to it, and the straight path in a 0.5 m/s current across it, for the paper's order-2 law
  and for the law with integral action (and, on the path, integral line-of-sight);
  :func:`cross_current_campaigns`: the robustness campaign (current 0–1 m/s towards
  0–360°, ±20 % on the six linear steering coefficients, Latin hypercube, 200 runs) for the
  paper's order-2 law, the integral law and AFPID, run by the one campaign engine
  (:func:`auvsim.experiments.campaign.run_campaign`, a scenario plus a sampler);
- **the fin servo**: :func:`dissipation_table`: the dissipation inequality along the worst
  case w*(x) in MuJoCo (:func:`auvsim.experiments.gain.dissipation`), with and without the
  0.2 s servo in the synthesis model;
- **v|v|**: :func:`equilibrium_table`: a ±600 N constant sway force near γ_min for orders
  1–3 with the paper's v|v| = v² and with the odd surrogate.

Every run is noise-free except the campaign's, which keeps the steering scenario's
band-limited w1 (PSD 10) and w2 (PSD 1e-5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np

from auvsim.experiments import gain
from auvsim.experiments.report import Row
from auvsim.physics.simulator import Simulator
from auvsim.runs.compose import run_scenario
from auvsim.runs.controller_factory import synthesised
from auvsim.runs.loop import run_steering
from auvsim.scenarios.scenario import load_scenario

__all__ = [
    "BEYOND_DIR",
    "CAMPAIGN_LAWS",
    "campaign_spec_text",
    "cross_current_campaigns",
    "current_checks",
    "dissipation_table",
    "equilibrium_table",
    "steady_yaw_error_deg",
    "synthesis_rows",
]

#: The scenarios of this section (package data).
BEYOND_DIR = Path(str(resources.files("auvsim.scenarios") / "beyond"))
#: Laws of the campaign: label -> steering scenario (shipped name or file).
CAMPAIGN_LAWS = {
    "NHSF order 2 (paper)": "steering",
    "NHSF order 2 + integral": str(BEYOND_DIR / "steering_integral.toml"),
    "AFPID": str(BEYOND_DIR / "steering_afpid.toml"),
}
#: Campaign: runs, sampler seed, run length (two reference segments, +30° then +10°) [s].
CAMPAIGN_RUNS = 200
CAMPAIGN_SEED = 0
CAMPAIGN_DURATION_S = 400.0
#: Steady window: the last part of each reference segment [s].
STEADY_WINDOW_S = 50.0
#: Current of the heading and path checks [m/s]; heading check length and its deadline [s].
CURRENT_M_S = 0.5
HEADING_CHECK_S = 200.0
HEADING_DEADLINE_S = 120.0
PATH_CHECK_S = 400.0
PATH_STEADY_S = 100.0
#: ±600 N case: amplitude [N], length [s], designs at this multiple of γ_min.
EQUILIBRIUM_FORCE_N = 600.0
EQUILIBRIUM_S = 150.0
GAMMA_MIN_FACTOR = gain.GAMMA_MIN_FACTOR
#: eps of the odd surrogate in the ±600 N table (the default, and a tighter one).
ODD_EPSILONS = (1.0, 0.1)
SECTION = "Beyond the paper"


def campaign_spec_text(scenario: str, runs: int = CAMPAIGN_RUNS,
                       duration_s: float = CAMPAIGN_DURATION_S) -> str:  # fmt: skip
    """The cross-current campaign of one law as spec text
    (:mod:`auvsim.scenarios.campaign_spec`)."""
    lines = [
        'description = "cross-current robustness (issue 19): current 0-1 m/s, any direction, '
        '+-20 % on the linear steering coefficients"',
        f"scenario = {scenario!r}".replace("'", '"'),
        'design = "latin_hypercube"',
        f"runs = {int(runs)}",
        f"seed = {CAMPAIGN_SEED}",
        f"duration_s = {float(duration_s)!r}",
        "chunk_size = 25",
        "",
        "[parameters]",
        *(
            f"{c} = {{ relative = 0.2 }}"
            for c in ("C_Yv", "C_Yr", "C_Nv", "C_Nr", "C_Ydr", "C_Ndr")
        ),  # fmt: skip
        "current_speed_m_s = { low = 0.0, high = 1.0 }",
        "current_direction_deg = { low = 0.0, high = 360.0 }",
    ]
    return "\n".join(lines) + "\n"


def steady_yaw_error_deg(trace_rad, reference, period_s: float = 1.0,
                         window_s: float = STEADY_WINDOW_S) -> float:  # fmt: skip
    """Largest |mean yaw error| over the last ``window_s`` of each reference segment [deg].

    ``trace_rad`` is a run's yaw error sampled every ``period_s`` from t = 0 (the
    campaign's ``yaw_error_trace_rad``); the mean removes the noise, so what is left is the
    steady error a current or a plant error leaves. NaN for a diverged run.
    """
    e = np.asarray(trace_rad, dtype=float)
    if e.size == 0 or not np.all(np.isfinite(e)):
        return math.nan
    t = np.arange(e.size) * period_s
    worst = 0.0
    end = t[-1]
    edges = [k * reference.switch_period_s for k in range(len(reference.yaw_deg))] + [math.inf]
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        stop = min(hi, end + period_s)
        if lo >= end:
            break
        mask = (t >= stop - window_s) & (t < stop) & (t >= lo)
        if mask.any():
            worst = max(worst, abs(float(np.mean(e[mask]))))
    return math.degrees(worst)


@dataclass
class CampaignResult:
    """One law's campaign: its rows (run, parameters, metrics, trace) and the steady errors."""

    label: str
    rows: list
    steady_deg: np.ndarray


def cross_current_campaigns(out_dir: Path, *, runs: int = CAMPAIGN_RUNS,
                            duration_s: float = CAMPAIGN_DURATION_S, engine: str = "process",
                            workers: int = 2) -> list[CampaignResult]:  # fmt: skip
    """Run (or resume: the engine keeps finished chunks) the campaign of every law of
    :data:`CAMPAIGN_LAWS` into ``out_dir/<law>/``."""
    import pyarrow.parquet as pq

    from auvsim.experiments.campaign import run_campaign
    from auvsim.scenarios.campaign_spec import parse_campaign_spec

    out = []
    for i, (label, scenario) in enumerate(CAMPAIGN_LAWS.items()):
        text = campaign_spec_text(scenario, runs, duration_s)
        spec, sc = parse_campaign_spec(text, f"beyond campaign {i}")
        table = run_campaign(spec, out_dir / f"law{i}", engine=engine, workers=workers)
        rows = pq.read_table(table).to_pylist()
        steady = np.array([steady_yaw_error_deg(r["yaw_error_trace_rad"], sc.reference)
                           for r in rows])  # fmt: skip
        out.append(CampaignResult(label, rows, steady))
    return out


def _campaign_rows(results: list[CampaignResult]) -> list[Row]:
    sec = (f"{SECTION}: cross-current campaign ({len(results[0].rows)} runs, Latin hypercube: "
           "current 0–1 m/s towards 0–360°, ±20 % on C_Yv, C_Yr, C_Nv, C_Nr, C_Ydr, C_Ndr; "
           f"{CAMPAIGN_DURATION_S:g} s: +30° then +10°; paper noise)")  # fmt: skip
    rows = []
    for res in results:
        n = len(res.rows)
        diverged = sum(bool(r["diverged"]) for r in res.rows)
        unsettled = sum(not math.isfinite(r["settling_time_s"]) for r in res.rows
                        if not r["diverged"])  # fmt: skip
        steady = res.steady_deg[np.isfinite(res.steady_deg)]
        above = int(np.sum(steady > 1.0))
        p99 = np.array([r["rudder_p99_deg"] for r in res.rows if not r["diverged"]])
        rows += [
            Row(sec, f"{res.label}: failure rate (diverged or never inside the 5 % band)", "—",
                f"{(diverged + unsettled) / n:.3g}",
                f"{diverged} diverged, {unsettled} of the others never settled"),
            Row(sec, f"{res.label}: steady yaw error median / 95th percentile [deg]", "—",
                f"{np.median(steady):.3g} / {np.percentile(steady, 95):.3g}",
                f"|mean error| over the last {STEADY_WINDOW_S:g} s of each segment, worst "
                f"segment; {above} runs above 1°; max {np.max(steady):.3g}°"),
            Row(sec, f"{res.label}: rudder activity, 99th percentile of |δ| median / 95th "
                "percentile [deg]", "—",
                f"{np.median(p99):.3g} / {np.percentile(p99, 95):.3g}",
                "per run the 99th percentile of |rudder|, then across runs"),
        ]  # fmt: skip
    return rows


def _current_sim(vehicle, towards_deg: float) -> Simulator:
    a = math.radians(towards_deg)
    return Simulator(vehicle, current_ned_m_s=(CURRENT_M_S * math.cos(a),
                                               CURRENT_M_S * math.sin(a), 0.0))  # fmt: skip


def current_checks(vehicle) -> dict:
    """The heading-hold and straight-path runs in a 0.5 m/s current (noise off).

    Returns ``{"heading": {label: record}, "path": {label: record}}``: the heading held at 0
    with the current towards 90° (across the hull) for the paper's order-2 law and the
    integral law; the straight path (``path_straight``, 45°) with the current towards 135°
    (across it) for the paper's law and ``beyond/path_straight_integral.toml``.
    """
    params = vehicle.params
    heading = {}
    for label, opts in (("paper order 2", {}), ("order 2 + integral", {"integral": True})):
        law = synthesised("steering", params, order=2, **opts)
        heading[label] = run_steering(law, lambda t: 0.0, HEADING_CHECK_S,
                                      sim=_current_sim(vehicle, 90.0))  # fmt: skip
    path = {}
    for label, name in (("paper order 2", "path_straight"),
                        ("integral + integral LOS",
                         str(BEYOND_DIR / "path_straight_integral.toml"))):  # fmt: skip
        sc = load_scenario(name)
        sc = replace(sc, run=replace(sc.run, duration_s=PATH_CHECK_S))
        path[label] = run_scenario(sc, sim=_current_sim(vehicle, 135.0))
    return {"heading": heading, "path": path}


def _current_rows(checks: dict) -> list[Row]:
    sec = f"{SECTION}: integral action in a {CURRENT_M_S:g} m/s cross current (MuJoCo, no noise)"
    rows = []
    for label, rec in checks["heading"].items():
        t, yaw = np.asarray(rec["t_s"]), np.degrees(np.asarray(rec["yaw_rad"]))
        late = float(np.max(np.abs(yaw[t >= HEADING_DEADLINE_S])))
        target = ("< 0.5 (issue 19)" if "integral" in label
                  else "0: v through the water (24.7 with v over ground, issue 19)")  # fmt: skip
        rows.append(
            Row(
                sec,
                f"heading held at 0°, current at 90°: max |ψ| after "
                f"{HEADING_DEADLINE_S:g} s [deg], {label}",
                target,
                f"{late:.3g}",
                f"rudder at the end {math.degrees(rec['rudder_rad'][-1]):.2g}°",
            )
        )
    for label, rec in checks["path"].items():
        t, y = np.asarray(rec["t_s"]), np.asarray(rec["y_error_m"])
        late = float(np.max(np.abs(y[t >= t[-1] - PATH_STEADY_S])))
        target = ("< 0.5 (issue 19)" if "integral" in label
                  else "0: v through the water (4.8 with v over ground, issue 19)")  # fmt: skip
        crab = math.degrees(float(np.mean(rec["yaw_rad"][-100:])) - math.pi / 4)
        rows.append(
            Row(
                sec,
                f"straight path at 45°, current towards 135°: max |y_b/r| over the "
                f"last {PATH_STEADY_S:g} s of {PATH_CHECK_S:g} s [m], {label}",
                target,
                f"{late:.3g}",
                f"heading − path angle at the end {crab:+.1f}° (crab)",
            )
        )
    return rows


def synthesis_rows(vehicle) -> list[Row]:
    """γ_min, the linear gains and the H∞ norm of the linear closed loop of each design."""
    sec = f"{SECTION}: augmented syntheses (order 2, W_su = 1, γ = 1)"
    params = vehicle.params
    rows = []
    for label, opts in (("paper", {}), ("integral (W_i = 0.1)", {"integral": True}),
                        ("servo in the model (τ = 0.2 s)", {"servo_tau_s": 0.2}),
                        ("integral + servo", {"integral": True, "servo_tau_s": 0.2})):  # fmt: skip
        syn = synthesised("steering", params, order=2, **opts).synthesis
        names = syn.model.state_names
        gains = ", ".join(f"{g:+.4g} {n}" for g, n in zip(np.atleast_1d(syn.linear_gain), names))
        norm, omega = gain.hinf_norm(gain.linear_loop(syn))
        rows += [
            Row(sec, f"{label}: γ_min", "0.001198 (paper design, ours)" if not opts else "—",
                f"{syn.gamma_min:.4g}", "bisection on the game Riccati equation (28)"),
            Row(sec, f"{label}: u[1]", "−1.35 v + 1.95 r + 1.0 ψ_e (eq. 29a)" if not opts
                else "—", gains, f"‖T(w1→p)‖∞ = {norm:.3g} at {omega:.3g} rad/s (≤ γ = 1); "
                f"slowest closed-loop pole {max(syn.closed_loop_eigs.real):.3g} 1/s"),
        ]  # fmt: skip
    return rows


def dissipation_table(vehicle, orders=(1, 2, 3)) -> dict:
    """``{(order, servo): (MuJoCo, polynomial model)}`` dissipation results along w*(x)
    from x(0) = [0, 0, 5°] (and δ(0) = 0), γ = 1, 60 s (as the L2-gain section)."""
    out = {}
    for order in orders:
        for servo in (False, True):
            opts = {"servo_tau_s": 0.2} if servo else {}
            law = synthesised("steering", vehicle.params, order=order, **opts)
            x0 = (0.0, 0.0, gain.DISSIPATION_YAW_ERROR_RAD) + ((0.0,) if servo else ())
            out[(order, servo)] = (
                gain.dissipation(
                    law, vehicle, gain.DISSIPATION_YAW_ERROR_RAD, gain.DISSIPATION_S
                ),  # fmt: skip
                gain.model_dissipation(law.synthesis, x0, gain.DISSIPATION_S),
            )
    return out


def _dissipation_rows(table: dict) -> list[Row]:
    sec = (f"{SECTION}: dissipation (supply − ΔV) / V(x(0)) along w*(x) in MuJoCo, "
           "x(0) = [0, 0, 5°], γ = 1, 60 s")  # fmt: skip
    rows = []
    for (order, servo), (mj, model) in table.items():
        label = "servo in the model" if servo else "paper model (δ = u at once)"
        target = "within ±0.005 (issue 19)" if servo else "−0.015 … −0.05 (issue 19)"
        rows.append(
            Row(
                sec,
                f"order {order}, {label}",
                target,
                f"{mj.relative_slack:+.4f}",
                f"on the synthesis's polynomial model {model.relative_slack:+.2e}; "
                f"max fin {mj.max_fin_deg:.1f}°, {mj.outcome}",
            )
        )
    return rows


def equilibrium_table(vehicle, orders=(1, 2, 3)) -> dict:
    """``{(abs_terms label, order, force): record}``: ±600 N constant sway force for 150 s,
    heading reference 0, designs at γ = 1.2 γ_min (noise off)."""
    params = vehicle.params
    g_min = synthesised("steering", params, order=1).synthesis.gamma_min
    gamma = GAMMA_MIN_FACTOR * g_min
    designs = [("v|v| = v² (paper)", {})] + [
        (f"odd surrogate ε = {eps:g}", {"abs_terms": "odd", "abs_epsilon": eps})
        for eps in ODD_EPSILONS
    ]
    out = {}
    for label, opts in designs:
        for order in orders:
            law = synthesised("steering", params, order=order, gamma=gamma, **opts)
            for force in (EQUILIBRIUM_FORCE_N, -EQUILIBRIUM_FORCE_N):
                dist = gain.Disturbance("constant", "pulse", force, EQUILIBRIUM_S + 1.0)
                out[(label, order, force)] = run_steering(
                    law, lambda t: 0.0, EQUILIBRIUM_S, sim=Simulator(vehicle),
                    process_disturbance=dist,
                )  # fmt: skip
    return out


def _holds(rec) -> bool:
    return abs(float(rec["r_rad_s"][-1])) < 1e-3


def _equilibrium_rows(table: dict) -> list[Row]:
    sec = (
        f"{SECTION}: ±{EQUILIBRIUM_FORCE_N:g} N constant sway force, γ = "
        f"{GAMMA_MIN_FACTOR:g} γ_min, {EQUILIBRIUM_S:g} s, heading reference 0"
    )
    rows = []
    for label, order in dict.fromkeys((k[0], k[1]) for k in table):
        cells, notes = [], []
        for force in (EQUILIBRIUM_FORCE_N, -EQUILIBRIUM_FORCE_N):
            rec = table[(label, order, force)]
            cells.append(f"{force:+g} N: {'holds' if _holds(rec) else 'lost'}")
            notes.append(
                f"{force:+g} N: r = {float(rec['r_rad_s'][-1]):.3g} rad/s, ψ = "
                f"{math.degrees(float(rec['yaw_rad'][-1])):.1f}°, rudder "
                f"{math.degrees(float(rec['rudder_cmd_rad'][-1])):.1f}°"
            )
        paper = ("lost at +600 N only (issue 19)" if (label.startswith("v|v|") and order == 2)
                 else "—")  # fmt: skip
        rows.append(
            Row(
                sec,
                f"order {order}, {label}: equilibrium",
                paper,
                ", ".join(cells),
                "; ".join(notes),
            )
        )
    return rows


def _figures(out_dir: Path, campaigns, checks, diss, equilibrium) -> list[Path]:
    from auvsim.experiments.figures import plt, save_figure  # pyplot on the Agg backend

    paths = []
    if campaigns:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        top = max(float(np.nanmax(c.steady_deg)) for c in campaigns)
        bins = np.geomspace(1e-3, max(top, 1.0) * 1.5, 40)
        for c in campaigns:
            axes[0].hist(np.clip(c.steady_deg[np.isfinite(c.steady_deg)], 1e-3, None),
                         bins=bins, histtype="step", label=c.label)  # fmt: skip
            speed = np.array([r["current_speed_m_s"] for r in c.rows])
            axes[1].scatter(speed, np.clip(c.steady_deg, 1e-3, None), s=8, label=c.label)
        axes[0].set(xscale="log", xlabel="steady yaw error [deg]", ylabel="runs",
                    title="cross-current campaign")  # fmt: skip
        axes[0].axvline(1.0, color="k", lw=0.8, ls="--")
        axes[1].set(yscale="log", xlabel="current speed [m/s]", ylabel="steady yaw error [deg]")
        axes[0].legend(fontsize=8)
        fig.suptitle("Cross-current campaign: steady yaw error per law (Latin hypercube over "
                     "current and ±20 % coefficients)")  # fmt: skip
        paths.append(save_figure(fig, out_dir / "fig_beyond_campaign.png"))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for label, rec in checks["heading"].items():
        axes[0].plot(rec["t_s"], np.degrees(rec["yaw_rad"]), label=label)
    axes[0].set(xlabel="t [s]", ylabel="ψ [deg]", title=f"heading 0, {CURRENT_M_S:g} m/s at 90°")
    for label, rec in checks["path"].items():
        axes[1].plot(rec["t_s"], rec["y_error_m"], label=label)
    axes[1].set(
        xlabel="t [s]",
        ylabel="y_b/r [m]",
        ylim=(-10, 45),
        title=f"straight path, {CURRENT_M_S:g} m/s across",
    )
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"A {CURRENT_M_S:g} m/s cross current: the paper's law against integral "
                 "action (heading hold, straight path)")  # fmt: skip
    paths.append(save_figure(fig, out_dir / "fig_beyond_current.png"))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    orders = sorted({k[0] for k in diss})
    for j, servo in enumerate((False, True)):
        vals = [100 * diss[(o, servo)][0].relative_slack for o in orders]
        axes[0].bar(np.array(orders) + (j - 0.5) * 0.35, vals, 0.35,
                    label="servo in the model" if servo else "paper model")  # fmt: skip
    axes[0].axhspan(-0.5, 0.5, color="g", alpha=0.15)
    axes[0].set(xlabel="order", ylabel="slack / V(x(0)) [%]", title="dissipation along w*")
    axes[0].legend(fontsize=8)
    for (label, order, force), rec in equilibrium.items():
        if order == 2 or label.startswith("odd surrogate ε = 1") and order == 3:
            axes[1].plot(rec["t_s"], rec["r_rad_s"], label=f"{label}, q={order}, {force:+g} N")
    axes[1].set(xlabel="t [s]", ylabel="r [rad/s]", title="±600 N constant sway force")
    axes[1].legend(fontsize=6)
    fig.suptitle("The fin servo in the synthesis model (dissipation along w*) and the odd "
                 "surrogate of v|v| (±600 N sway force)")  # fmt: skip
    paths.append(save_figure(fig, out_dir / "fig_beyond_servo_vv.png"))
    return paths


def section(ctx, *, campaign: bool = True, runs: int = CAMPAIGN_RUNS) -> list:
    """The summary's claims (:func:`_summary_claims`) and all rows of the section; figures
    into ``ctx.out_dir`` (``ctx.figures`` extended)."""
    vehicle = ctx.vehicle
    head = synthesis_rows(vehicle)
    checks = current_checks(vehicle)
    head += _current_rows(checks)
    diss = dissipation_table(vehicle)
    equilibrium = equilibrium_table(vehicle)
    tail = _dissipation_rows(diss) + _equilibrium_rows(equilibrium)
    campaigns = []  # last: the longest part, resumable (finished chunks are kept)
    if campaign:
        campaigns = cross_current_campaigns(ctx.out_dir / "beyond_campaign", runs=runs)
    ctx.figures += _figures(ctx.out_dir, campaigns, checks, diss, equilibrium)
    summary = _summary_claims(checks, diss, campaigns)
    return summary + head + (_campaign_rows(campaigns) if campaigns else []) + tail


#: Goals of the design beyond the paper (issue 19) and the noise band of their verdicts.
HEADING_GOAL_DEG = 0.5
PATH_GOAL_M = 0.5
SERVO_SLACK_GOAL = 0.005
CAMPAIGN_STEADY_GOAL_DEG = 1.0
GOAL_NOISE_FRACTION = 0.05


def _summary_claims(checks: dict, diss: dict, campaigns: list) -> list:
    """The beyond-the-paper summary of the report: each goal of issue 19 with its verdict
    (:class:`auvsim.experiments.report.Claim`, ``group = "beyond"``)."""
    from auvsim.experiments.report import AT_MOST, Claim

    def late_yaw(rec):
        t, yaw = np.asarray(rec["t_s"]), np.degrees(np.asarray(rec["yaw_rad"]))
        return float(np.max(np.abs(yaw[t >= HEADING_DEADLINE_S])))

    def late_y(rec):
        t, y = np.asarray(rec["t_s"]), np.asarray(rec["y_error_m"])
        return float(np.max(np.abs(y[t >= t[-1] - PATH_STEADY_S])))

    heading, path = checks["heading"], checks["path"]
    servo = {order: mj.relative_slack for (order, with_servo), (mj, _) in diss.items()
             if with_servo}  # fmt: skip
    worst = max(servo, key=lambda o: abs(servo[o]))
    claims = [
        Claim(f"Integral action holds the heading in a {CURRENT_M_S:g} m/s current across "
              "the hull.", "issue 19 (beyond the paper)",
              f"max |ψ| after {HEADING_DEADLINE_S:g} s [deg], order 2 + integral",
              late_yaw(heading["order 2 + integral"]), AT_MOST, HEADING_GOAL_DEG,
              GOAL_NOISE_FRACTION * HEADING_GOAL_DEG,
              f"the paper's law: {late_yaw(heading['paper order 2']):.3g}° (no integral "
              "action: a steady offset)", "beyond"),
        Claim(f"Integral action and integral LOS keep the straight path in a {CURRENT_M_S:g} "
              "m/s cross current.", "issue 19 (beyond the paper)",
              f"max |y_b/r| over the last {PATH_STEADY_S:g} s [m]",
              late_y(path["integral + integral LOS"]), AT_MOST, PATH_GOAL_M,
              GOAL_NOISE_FRACTION * PATH_GOAL_M,
              f"the paper's law: {late_y(path['paper order 2']):.3g} m", "beyond"),
        Claim("With the fin servo in the synthesis model, MuJoCo's dissipation slack along "
              f"w*(x) is within ±{SERVO_SLACK_GOAL:g} V(x(0)): tight, as on the synthesis's "
              "own model.", "issue 19 (beyond the paper); paper eq. (24)",
              f"largest |(supply − ΔV) / V(x(0))|, order {worst}", abs(servo[worst]), AT_MOST,
              SERVO_SLACK_GOAL, 0.0,
              "per order: " + ", ".join(f"{o}: {v:+.4f}" for o, v in sorted(servo.items()))
              + " (the paper's model leaves −0.015 … −0.05)", "beyond"),
    ]  # fmt: skip
    for res in campaigns:
        if "integral" not in res.label:
            continue
        steady = res.steady_deg[np.isfinite(res.steady_deg)]
        claims.append(
            Claim("In the cross-current campaign the integral law's steady yaw error stays "
                  f"under {CAMPAIGN_STEADY_GOAL_DEG:g}° in 95 % of runs.",
                  "issue 19 (beyond the paper)",
                  f"95th percentile of the steady yaw error [deg], {len(res.rows)} runs",
                  float(np.percentile(steady, 95)), AT_MOST, CAMPAIGN_STEADY_GOAL_DEG,
                  GOAL_NOISE_FRACTION * CAMPAIGN_STEADY_GOAL_DEG,
                  "; ".join(f"{c.label}: 95th pct "
                            f"{np.percentile(c.steady_deg[np.isfinite(c.steady_deg)], 95):.3g}°"
                            for c in campaigns), "beyond")
        )  # fmt: skip
    return claims
