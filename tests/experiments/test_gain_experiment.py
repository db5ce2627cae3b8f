"""The L2-gain experiment: linear H∞ norm against scipy, and the bound where it can fail.

Oracles: the H∞ norm by an independent route (``scipy.signal.ss2tf`` transfer functions
evaluated by ``scipy.signal.freqs`` on a dense grid, refined by ``minimize_scalar``);
the linear prediction (‖T‖∞/γ)² for the measured ratio of a long pulse when the peak is
at 0 rad/s; the synthesis's own polynomial model for the dissipation inequality.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal
from scipy.optimize import minimize_scalar

from auvsim.experiments import gain as ge
from auvsim.runs.controller_factory import synthesised


@pytest.fixture(scope="module")
def gamma_min(vehicle):
    return synthesised("steering", vehicle.params, order=1).synthesis.gamma_min


def _law(vehicle, order, gamma):
    return synthesised("steering", vehicle.params, order=order, gamma=gamma)


def scipy_hinf(loop: ge.LinearLoop) -> tuple[float, float]:
    """max over ω of ‖G(jω)‖ from per-output transfer functions (SISO input)."""
    num, den = signal.ss2tf(loop.a, loop.b, loop.c, np.zeros((loop.c.shape[0], 1)))

    def gain(w):
        return math.sqrt(sum(abs(signal.freqs(n, den, [w])[1][0]) ** 2 for n in num))

    grid = np.concatenate([[0.0], np.geomspace(1e-4, 1e2, 4000)])
    values = [gain(w) for w in grid]
    i = int(np.argmax(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    best = minimize_scalar(lambda w: -gain(w), bounds=(lo, hi), method="bounded",
                           options={"xatol": 1e-10})  # fmt: skip
    return (values[i], grid[i]) if values[i] >= -best.fun else (-best.fun, best.x)


@pytest.mark.parametrize("factor", [None, 1.2])
def test_hinf_norm_of_the_steering_loop_matches_scipy(vehicle, gamma_min, factor):
    gamma = 1.0 if factor is None else factor * gamma_min
    loop = ge.linear_loop(_law(vehicle, 1, gamma).synthesis)
    norm, omega = ge.hinf_norm(loop)
    ref, ref_omega = scipy_hinf(loop)
    assert norm == pytest.approx(ref, rel=1e-4)  # the report's 1 % with room
    assert omega == pytest.approx(ref_omega, abs=1e-3)
    assert norm < gamma
    if factor is None:  # the paper's design: five hundredths of its bound (issue 10)
        assert norm == pytest.approx(1.5714e-3, rel=1e-3) and 0.0011 < gamma_min < 0.0013
    else:  # near gamma_min the bound is tight
        assert 0.8 < norm / gamma < 1.0


def test_hinf_norm_finds_a_resonance_away_from_zero():
    # x'' + 2 zeta wn x' + wn^2 x = w, p = x: peak 1 / (2 zeta wn^2 sqrt(1 - zeta^2))
    wn, zeta = 2.0, 0.05
    loop = ge.LinearLoop(
        a=np.array([[0.0, 1.0], [-(wn**2), -2 * zeta * wn]]),
        b=np.array([[0.0], [1.0]]),
        c=np.array([[1.0, 0.0]]),
    )
    norm, omega = ge.hinf_norm(loop)
    assert norm == pytest.approx(1 / (2 * zeta * wn**2 * math.sqrt(1 - zeta**2)), rel=1e-9)
    assert omega == pytest.approx(wn * math.sqrt(1 - 2 * zeta**2), rel=1e-6)
    assert norm == pytest.approx(scipy_hinf(loop)[0], rel=1e-6)


def test_near_gamma_min_the_peak_signal_ratio_is_tight(vehicle, gamma_min):
    """At 1.2 γ_min, 10 N: the measured ratio is in [0.5, 1] γ², near (‖T‖∞/γ)²."""
    law = _law(vehicle, 2, 1.2 * gamma_min)
    norm, omega = ge.hinf_norm(ge.linear_loop(law.synthesis))
    assert omega == 0.0  # the loop's gain peaks at 0 rad/s: the long constant pulse
    peak = ge.disturbance_signals(omega, 10.0)[0]
    point = ge.gain_point(law, peak, vehicle)
    assert point.outcome == "completed" and not point.saturated
    assert 0.5 <= point.ratio_over_gamma_sq <= 1.0
    assert point.ratio_over_gamma_sq == pytest.approx(point.ratio / law.synthesis.gamma**2)
    # a 150 s pulse through a loop with a ~3 s time constant: a few % under the sup
    linear = (norm / law.synthesis.gamma) ** 2
    assert 0.9 * linear < point.ratio_over_gamma_sq < linear


def test_unsaturated_runs_stay_under_gamma_sq_and_saturation_breaks_it(vehicle, gamma_min):
    law = _law(vehicle, 2, 1.2 * gamma_min)
    points = [
        ge.gain_point(law, signal_, vehicle)
        for amplitude in (300.0, 600.0)
        for signal_ in ge.disturbance_signals(0.0, amplitude)
    ]
    for p in points:
        if not p.saturated:
            assert p.ratio_over_gamma_sq <= 1.0, p
    first = ge.first_exceedance(points)
    assert first is not None and first.saturated and first.amplitude_n == 600.0  # it can fail


def test_worst_case_dissipation_on_the_synthesis_model_is_an_equality(vehicle):
    x0 = (0.0, 0.0, math.radians(5.0))
    slack = [
        ge.model_dissipation(_law(vehicle, q, 1.0).synthesis, x0, 40.0).relative_slack
        for q in (1, 2, 3)
    ]
    # along w* the inequality is an equality up to the integrated HJI residual, which
    # falls with the order
    assert abs(slack[2]) < 1e-5 < abs(slack[1]) < abs(slack[0]) < 0.05


def test_worst_case_dissipation_in_mujoco(vehicle):
    law = _law(vehicle, 3, 1.0)
    result = ge.dissipation(law, vehicle, math.radians(5.0), 40.0)
    assert result.outcome == "completed"
    assert result.v0 == pytest.approx(law.synthesis.storage_function(np.array([result.x0]))[0])
    assert result.storage_change < 0
    assert abs(result.relative_slack) < 0.05  # fin servo lag: a few % of V(x0), see note


def test_reproduce_gain_section_rows_are_the_measured_ones(tmp_path, monkeypatch, vehicle):
    """``reproduce --only gain`` on a reduced grid: the rows carry the measured numbers."""
    from auvsim.cli.main import main

    monkeypatch.setattr(ge, "AMPLITUDES_N", (10.0,))
    monkeypatch.setattr(ge, "ORDERS", (2,))
    assert main(["reproduce", "--only", "gain", "--no-rerun", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    rows = {}
    for line in report.splitlines():
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        if line.startswith("| ") and len(cells) == 4:
            rows[cells[0]] = cells[1:]
    g_min = float(rows["γ_min (W_su = 1, smallest γ with a stabilising Riccati)"][1])
    gamma = 1.2 * g_min
    for design, g in (("γ = 1 (paper)", 1.0), (f"γ = 1.2 γ_min = {gamma:.4g}", gamma)):
        ours = float(rows[f"‖T(w1→p)‖∞ of the linear closed loop, {design}"][1])
        ref, _ = scipy_hinf(ge.linear_loop(_law(vehicle, 1, g).synthesis))
        assert ours == pytest.approx(ref, rel=0.01)  # the report row against scipy, 1 %
    key = next(k for k in rows if k.startswith("ratio ÷ γ² at γ = 1.2 γ_min"))
    assert 0.5 <= float(rows[key][1]) <= 1.0 and "tight" in rows[key][2]
    assert rows["runs above γ² with the fins unsaturated"][1:] == ["0", "holds"]
    png = (tmp_path / "fig_l2_gain.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
