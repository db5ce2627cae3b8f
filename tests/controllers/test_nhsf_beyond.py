"""NHSF beyond the paper (issue 19): integral action, the servo in the model, the odd v|v|.

Golden values and their sources:

- the paper's design (W_su = 1, γ = 1): u[1] = −1.35 v + 1.95 r + 1.0 ψ_e (paper eq. 29a;
  docs/design.md §4), γ_min = 0.0011985 (our bisection on eq. 28, as the reproduce report);
- the H∞ norm of each augmented linear closed loop is computed here independently of
  ``auvsim.experiments.gain.hinf_norm``: a 2000-point frequency grid and the Hamiltonian
  test (no imaginary-axis eigenvalue of [[A, B Bᵀ/γ²], [−Cᵀ C, −Aᵀ]] ⇔ ‖T‖∞ < γ for a
  Hurwitz A);
- the MuJoCo numbers (24.7° steady heading error, 4.8 m cross-track error of the paper's
  law in a 0.5 m/s cross current; 1.5–5 % dissipation slack with the servo unmodelled) are
  the measurements of issue 19, re-measured by this file.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import linalg

from auvsim.errors import ConfigError
from auvsim.experiments import gain as ge
from auvsim.physics.simulator import Simulator
from auvsim.runs.compose import run_scenario
from auvsim.runs.controller_factory import controllers_for
from auvsim.runs.loop import run_steering
from auvsim.scenarios.scenario import load_scenario, parse_scenario
from controllers.guidance import PathFollower
from controllers.hinf_synthesis import linear_part
from controllers.nhsf import AugmentedNHSFController, NHSFController, steering_controller
from controllers.paths import path_from_spec
from controllers.planes import steering_model, with_integral, with_servo
from controllers.polynomial import Polynomial

BEYOND = "auvsim/scenarios/beyond"
DESIGNS = {
    "integral": {"integral": True},
    "servo": {"servo_tau_s": 0.2},
    "integral+servo": {"integral": True, "servo_tau_s": 0.2},
}


def _loop(syn):
    """(A, B, C) of the linear closed loop w1 -> p = [H z; l12 K z], built from the model."""
    f_mat, g1, g2, _, chi = linear_part(syn.model)
    n = f_mat.shape[0]
    eye = np.eye(n, dtype=np.int64)
    h = np.array([[p.coefficient(e) for e in eye] for p in syn.model.h1])
    k = np.atleast_2d(syn.linear_gain)
    return f_mat + g2 @ k, g1, np.vstack([h, np.sqrt(chi) @ k])


def _grid_norm(a, b, c):
    n = a.shape[0]
    omegas = np.concatenate([[0.0], np.geomspace(1e-4, 1e3, 2000)])
    return max(
        np.linalg.svd(c @ np.linalg.solve(1j * w * np.eye(n) - a, b), compute_uv=False)[0]
        for w in omegas
    )


def _hamiltonian_below(a, b, c, gamma):
    ham = np.block([[a, b @ b.T / gamma**2], [-c.T @ c, -a.T]])
    eigs = linalg.eigvals(ham)
    return not np.any(np.abs(eigs.real) < 1e-9 * max(1.0, np.abs(eigs).max()))


@pytest.mark.parametrize("name", list(DESIGNS))
def test_augmented_linear_loop_norm_below_gamma(vehicle, name):
    g_min = steering_controller(vehicle.params, order=1, **DESIGNS[name]).synthesis.gamma_min
    for gamma in (1.0, 1.2 * g_min):  # the paper's γ and a tight one near γ_min
        syn = steering_controller(vehicle.params, order=2, gamma=gamma, **DESIGNS[name]).synthesis
        a, b, c = _loop(syn)
        assert np.max(np.linalg.eigvals(a).real) < 0
        grid = _grid_norm(a, b, c)
        assert grid < gamma and _hamiltonian_below(a, b, c, gamma)
        # ...and it is not vacuous near γ_min: the norm is within a factor 2 of the bound
        if gamma < 1.0:
            assert grid > 0.5 * gamma
        assert ge.hinf_norm(ge.LinearLoop(a, b, c))[0] == pytest.approx(grid, rel=1e-3)


@pytest.mark.parametrize("name", ["integral", "servo"])
def test_augmented_hji_residual_falls_like_s_to_the_q_plus_2(vehicle, name):
    rng = np.random.default_rng(1)
    for order in (1, 2, 3):
        syn = steering_controller(vehicle.params, order=order, cache=False,
                                  **DESIGNS[name]).synthesis  # fmt: skip
        x = rng.uniform(-1, 1, size=(64, syn.model.n))
        scales = np.array([0.04, 0.02, 0.01])
        res = [np.max(np.abs(syn.hji(s * x))) for s in scales]
        slope = np.polyfit(np.log(scales), np.log(res), 1)[0]
        assert slope == pytest.approx(order + 2, abs=0.3), (order, res)


def test_paper_design_unchanged_with_the_options_off(vehicle):
    law = steering_controller(vehicle.params)
    assert isinstance(law, NHSFController)
    np.testing.assert_allclose(law.synthesis.linear_gain, [-1.35, 1.95, 1.0], rtol=2e-3)
    assert law.synthesis.gamma_min == pytest.approx(0.0011985, rel=1e-4)
    scenario = load_scenario("steering")
    assert scenario.controller.beyond_paper == {} and not scenario.controller.stateful
    steering, _ = controllers_for(scenario.controller, vehicle.params, 2.0,
                                  follows_path=False, depth=False)  # fmt: skip
    np.testing.assert_array_equal(steering.law.coefs, law.law.coefs)
    # the augmentations leave the plant's linear model alone: Theta's plant block moves,
    # but the paper's F, G1, G2 sit unchanged inside the augmented model
    aug = steering_controller(vehicle.params, integral=True).synthesis
    f_aug, g1_aug, g2_aug, _, _ = linear_part(aug.model)
    f, g1, g2, _, _ = linear_part(law.synthesis.model)
    np.testing.assert_array_equal(f_aug[:3, :3], f)
    np.testing.assert_array_equal(g2_aug[:3], g2)
    np.testing.assert_array_equal(f_aug[3], [0, 0, 1, 0])  # xi_dot = psi_e


def test_servo_model_structure(vehicle):
    plane = with_servo(steering_model(vehicle.params), 0.2)
    syn = steering_controller(vehicle.params, servo_tau_s=0.2).synthesis
    f_mat, _, g2, _, chi = linear_part(syn.model)
    paper_g2 = linear_part(steering_controller(vehicle.params).synthesis.model)[2]
    np.testing.assert_allclose(f_mat[:3, 3], paper_g2[:, 0])  # the fin drives the hull
    assert f_mat[3, 3] == pytest.approx(-5.0) and g2[3, 0] == pytest.approx(5.0)
    assert np.all(g2[:3] == 0) and chi[0, 0] == 1.0
    assert plane.servo_index == 3 and plane.state_names[-1] == "delta"
    with pytest.raises(Exception, match="already has a servo"):
        with_servo(plane, 0.2)
    with pytest.raises(Exception, match="already augmented"):
        with_integral(plane)
    with pytest.raises(Exception, match="tau_s"):
        with_servo(steering_model(vehicle.params), 0.0)


def test_odd_surrogate_keeps_the_linear_law_and_has_no_even_terms(vehicle):
    paper = steering_controller(vehicle.params, order=3).synthesis
    for eps in (0.1, 1.0):
        syn = steering_controller(vehicle.params, order=3, abs_terms="odd",
                                  abs_epsilon=eps).synthesis  # fmt: skip
        np.testing.assert_allclose(syn.linear_gain, paper.linear_gain, rtol=1e-12)
        np.testing.assert_allclose(syn.theta, paper.theta, rtol=1e-12)
        assert not np.any(syn.u_term(2).coefs)  # odd: no degree-2 term
        # the law is odd: u(-x) = -u(x)
        x = np.random.default_rng(0).uniform(-0.2, 0.2, size=(20, 3))
        np.testing.assert_allclose(syn.u[0](-x), -syn.u[0](x), atol=1e-15)
        cubic = syn.u_term(3)
        assert np.any(cubic.coefs)
    # the cubic terms scale like 1/eps (the surrogate's cubic is a^3 / (2 eps))
    c01 = steering_controller(vehicle.params, order=3, abs_terms="odd", abs_epsilon=0.1)
    c1 = steering_controller(vehicle.params, order=3, abs_terms="odd", abs_epsilon=1.0)
    big = np.max(np.abs(c01.synthesis.u_term(3).coefs))
    small = np.max(np.abs(c1.synthesis.u_term(3).coefs))
    assert big / small == pytest.approx(10.0, rel=0.05)


def _steady_heading(vehicle, **opts):
    law = steering_controller(vehicle.params, **opts)
    sim = Simulator(vehicle, current_ned_m_s=(0.0, 0.5, 0.0))  # towards east: 90° to ψ = 0
    rec = run_steering(law, lambda t: 0.0, 150.0, sim=sim)
    t = np.asarray(rec["t_s"])
    return np.degrees(np.abs(np.asarray(rec["yaw_rad"])[t >= 120.0])).max(), rec


def test_a_cross_current_biases_no_heading_held_through_the_water(vehicle):
    # The laws get the sway through the water (issue 29 item 8): a uniform current moves the
    # whole loop with the water (Galilean), so the paper's law holds psi = 0 exactly, drifting
    # at the current's 0.5 m/s. Issue 19 measured 24.7 deg when the law fed back the sway over
    # ground (v = 0.5 cos psi, the law's equilibrium u([v, 0, e]) = 0).
    paper, rec = _steady_heading(vehicle)
    assert paper < 1e-9
    assert rec["v_m_s"][-1] == pytest.approx(0.5, abs=1e-9)  # over ground: the drift
    err, rec = _steady_heading(vehicle, integral=True)
    assert err < 0.5  # measured 0.0023°
    assert abs(rec["rudder_rad"][-1]) < 1e-3  # no drag to hold: the rudder back at 0


def _straight_in_current(name):
    sc = load_scenario(name)
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, duration_s=400.0))
    a = math.radians(135.0)  # across the 45° path, pushing to starboard
    sim = Simulator(current_ned_m_s=(0.5 * math.cos(a), 0.5 * math.sin(a), 0.0))
    rec = run_scenario(sc, sim=sim)
    t, y = np.asarray(rec["t_s"]), np.asarray(rec["y_error_m"])
    return float(np.abs(y[t >= 300.0]).max()), rec


def test_the_paper_law_and_the_integral_one_crab_into_a_cross_current():
    # eq. (26)'s sideslip term atan(v/u) over ground crabs the paper's guidance into the
    # current once the law no longer fights the drift's sway (issue 19: 4.1-5.6 m off the
    # path when it did); the integral law with integral LOS does the same
    into_it = -math.degrees(math.asin(0.5 / 2.0))  # held 2 m/s through the water
    for name in ("path_straight", f"{BEYOND}/path_straight_integral.toml"):
        err, rec = _straight_in_current(name)
        assert err < 1e-3, name  # measured 3e-7 m and 5e-5 m
        crab = math.degrees(float(rec["yaw_rad"][-1])) - 45.0
        assert crab == pytest.approx(into_it, abs=0.01), name  # measured -14.4775 deg


def test_servo_aware_dissipation_in_mujoco_within_half_a_percent(vehicle):
    for order in (2, 3):
        law = steering_controller(vehicle.params, order=order, servo_tau_s=0.2)
        assert isinstance(law, AugmentedNHSFController)
        result = ge.dissipation(law, vehicle, math.radians(5.0), 60.0)
        assert abs(result.relative_slack) < 0.005, result  # measured +0.03 %, +0.04 %
    paper = ge.dissipation(steering_controller(vehicle.params, order=2), vehicle,
                           math.radians(5.0), 60.0)  # fmt: skip
    assert paper.relative_slack < -0.015  # issue 19: −1.5 … −5 % with the servo unmodelled


def test_fin_estimate_follows_the_mujoco_servo(vehicle):
    law = steering_controller(vehicle.params, servo_tau_s=0.2)
    rec = run_steering(law, lambda t: math.radians(20.0), 30.0, sim=Simulator(vehicle))
    # re-run the estimate on the recorded commands: it matches the actual fin (RK4 servo)
    est, prev, out = 0.0, 0.0, []
    for k in range(len(rec["t_s"])):
        est = prev + (est - prev) * (math.exp(-0.1 / 0.2) if k else 1.0)
        out.append(est)
        prev = rec["rudder_cmd_rad"][k]
    np.testing.assert_allclose(out, rec["rudder_rad"], atol=2e-4)


def _toy_law(k_e=1.0, k_i=0.5):
    # u = k_e e + k_i xi over [v, r, e, xi]
    exps = np.array([[0, 0, 1, 0], [0, 0, 0, 1]])
    return Polynomial(exps, [k_e, k_i])


def test_anti_windup_holds_the_integral_while_saturated(vehicle):
    plane = with_integral(steering_model(vehicle.params))
    law = AugmentedNHSFController(_toy_law(), 0.1, plane, integral_gain=0.5)
    for k in range(50):  # e = 1 rad: saturated from the start, pushing further in
        assert law(0.1 * k, [0.0, 0.0, 1.0]) == pytest.approx(0.1)
    assert law.integral == 0.0 and law.saturated_steps == 50
    law(5.0, [0.0, 0.0, -0.05])  # error of the other sign: integrates again
    assert law.integral == pytest.approx(0.1 * -0.05)
    law.reset()
    assert law.integral == 0.0 and law(0.0, [0.0, 0.0, 0.01]) == pytest.approx(0.01)
    # unsaturated, the integral is the rectangle sum of the error
    law.reset()
    for k in range(10):
        law(0.1 * k, [0.0, 0.0, 0.02])
    assert law.integral == pytest.approx(9 * 0.1 * 0.02)
    with pytest.raises(Exception, match="backwards"):
        law(0.0, [0.0, 0.0, 0.0])


def test_integral_los_is_eq_26_when_off_and_integrates_when_on():
    path = path_from_spec({"kind": "straight", "angle_deg": 0.0, "start_ned_m": [0, 0]})
    plain, ilos = PathFollower(path, 10.0), PathFollower(path, 10.0, integral_gain=0.5)
    a, b = plain(0.0, [0.0, 3.0, 0.0], 2.0, 0.2), ilos(0.0, [0.0, 3.0, 0.0], 2.0, 0.2)
    assert a.psi_d_rad == pytest.approx(-math.atan2(0.2, 2.0) - math.atan(0.3))
    assert b.psi_d_rad == pytest.approx(-math.atan(0.3))  # Børhaug form: no sideslip term
    ilos(1.0, [2.0, 3.0, 0.0], 2.0, 0.2)
    assert ilos.y_int_m == pytest.approx(10.0 * 3.0 / (9.0 + 100.0))
    with pytest.raises(ValueError, match="integral_gain"):
        PathFollower(path, 10.0, integral_gain=-1.0)


def test_scenario_keys_and_their_errors():
    sc = load_scenario(f"{BEYOND}/steering_integral.toml")
    assert sc.controller.integral and sc.controller.stateful
    assert sc.controller.beyond_paper == {"integral": True, "integral_weight": 0.1}
    sc = parse_scenario('[controller]\nservo_in_model = true\nabs_terms = "odd"\n')
    assert sc.controller.beyond_paper == {"servo_tau_s": 0.2, "abs_terms": "odd",
                                          "abs_epsilon": 1.0}  # fmt: skip
    bad = {
        '[controller]\nkind = "afpid"\nintegral = true\n': r"\[controller\] integral: only for",
        "[controller]\nintegral = 1\n": r"\[controller\] integral = 1: expected true or false",
        '[controller]\nabs_terms = "cube"\n': r"\[controller\] abs_terms: unknown value",
        "[controller]\nservo_tau_s = 0\n": r"\[controller\] servo_tau_s = 0.0: expected > 0",
        "[controller]\nintegral_weight = -1\n": r"integral_weight = -1.0: expected > 0",
        '[path]\nkind = "straight"\nangle_deg = 0\nstart_ned_m = [0, 0]\n'
        "[guidance]\nintegral_gain = -0.5\n": r"\[guidance\] integral_gain = -0.5: expected >= 0",
    }
    for text, message in bad.items():
        with pytest.raises(ConfigError, match=message):
            parse_scenario(text)


def test_synth_cli_integral_and_servo(capsys):
    import json

    from auvsim.cli.main import main

    assert main(["synth", "--integral", "--servo-in-model", "--order", "1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["state"] == ["v", "r", "psi_e", "psi_i", "delta"]
    assert data["linear_gain"][3] == pytest.approx(0.1, rel=1e-4)  # K_i = W_i / W_cmd
    assert main(["synth", "--integral", "--integral-weight", "0"]) != 0
    assert "synth --integral-weight 0.0: expected a finite value > 0" in capsys.readouterr().err


def test_diving_plane_integral_design(vehicle):
    from controllers.nhsf import diving_controller

    law = diving_controller(vehicle.params, integral=True)
    syn = law.synthesis
    assert syn.model.state_names == ("w", "q", "theta", "z_e", "z_i")
    assert law.plane.integrated_index == 3 and law.yaw_index is None
    a, b, c = _loop(syn)
    assert _grid_norm(a, b, c) < 1.0 and _hamiltonian_below(a, b, c, 1.0)
    assert syn.linear_gain[4] == pytest.approx(0.1, rel=1e-4)


def test_campaign_runs_a_stateful_law_row_by_row(vehicle):
    from auvsim.experiments import beyond
    from auvsim.experiments.campaign import run_chunk

    text = beyond.campaign_spec_text(f"{BEYOND}/steering_integral.toml", runs=2,
                                     duration_s=20.0)  # fmt: skip
    rows = run_chunk(text, "test", None, 0)
    assert len(rows) == 2 and not any(r["diverged"] for r in rows)
    assert all(len(r["yaw_error_trace_rad"]) == 21 for r in rows)
    assert all(0.0 <= r["current_speed_m_s"] <= 1.0 for r in rows)


def test_steady_yaw_error_takes_the_worst_segment_mean():
    from auvsim.experiments.beyond import steady_yaw_error_deg
    from auvsim.scenarios.scenario import ReferenceConfig

    ref = ReferenceConfig(yaw_deg=(30.0, 10.0), switch_period_s=200.0)
    trace = np.zeros(401)
    trace[150:200] = math.radians(2.0)  # last 50 s of segment 1
    trace[350:] = math.radians(-0.5) + 0.01 * np.sin(np.arange(51))  # noise averages out
    assert steady_yaw_error_deg(trace, ref) == pytest.approx(2.0)
    trace[150:200] = 0.0
    assert steady_yaw_error_deg(trace, ref) == pytest.approx(0.5, abs=0.02)
    assert math.isnan(steady_yaw_error_deg(np.full(401, np.nan), ref))
