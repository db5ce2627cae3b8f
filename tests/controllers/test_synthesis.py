"""NHSF synthesis: the paper's numbers from the model's coefficients, and checks beyond it.

Golden values: paper §4 (Theta_s, eqs. 29a, 29b, 31a, 31b) as quoted in docs/design.md §4;
the W_su sweep gains are docs/design.md §4's exact solve. Independent oracles: a closed-form
scalar HJI solution and an exact-rational ``sympy.solve`` of the degree-3 equation.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from controllers.hinf_synthesis import (
    SynthesisError,
    hji_values,
    linear_part,
    solve_game_riccati,
    synthesize,
    taylor_model,
)
from controllers.planes import diving_model, steering_model


def design(plane, order, gamma=1.0, model_order=None):
    model = taylor_model(
        plane.f,
        plane.g1,
        plane.g2,
        plane.symbols,
        model_order or order,
        state_weights=plane.state_weights,
        control_weights=plane.wsu,
        state_names=plane.state_names,
    )
    return synthesize(model, gamma, order)


@pytest.fixture(scope="module")
def paper(params):
    return design(steering_model(params), 2)


# ----------------------------------------------------------------------------- paper §4

THETA_PAPER = np.array(
    [[3.9818, -2.7643, 0.2115], [-2.7643, 5.0947, 3.2261], [0.2115, 3.2261, 4.8898]]
)
# exponents over x = [v, r, psi_e] -> coefficient
U1_PAPER = {(1, 0, 0): -1.35, (0, 1, 0): 1.95, (0, 0, 1): 1.0}  # eq. 29a
W1_PAPER = {(1, 0, 0): 1.83e-4, (0, 1, 0): 8.21e-4, (0, 0, 1): 1.02e-3}  # eq. 29b
U2_PAPER = {  # eq. 31a
    (2, 0, 0): 0.736,
    (1, 1, 0): -0.426,
    (1, 0, 1): 0.155,
    (0, 2, 0): -0.131,
    (0, 1, 1): -0.0997,
}
W2_PAPER = {  # eq. 31b
    (2, 0, 0): -3.87e-4,
    (1, 1, 0): 4.84e-4,
    (1, 0, 1): -2.32e-4,
    (0, 2, 0): -2.02e-4,
    (0, 1, 1): -5.66e-5,
    (0, 0, 2): -1.71e-4,
}


def test_theta_matches_the_paper_to_0p1_percent(paper):
    np.testing.assert_allclose(paper.theta, THETA_PAPER, rtol=1e-3)
    assert np.all(np.linalg.eigvalsh(paper.theta) > 0)
    assert paper.riccati_residual < 1e-10


@pytest.mark.parametrize(
    ("degree", "channel", "golden"),
    [(1, "u", U1_PAPER), (1, "w", W1_PAPER), (2, "u", U2_PAPER), (2, "w", W2_PAPER)],
)
def test_law_and_worst_case_disturbance_match_the_paper_to_1_percent(
    paper, degree, channel, golden
):
    term = paper.u_term(degree) if channel == "u" else paper.w_term(degree)
    for exponent, value in golden.items():
        assert term.coefficient(exponent) == pytest.approx(value, rel=0.01), exponent
    assert len(term) == (3 if degree == 1 else 6)


def test_tiny_psi_squared_term_of_u2(paper):
    """Paper eq. 31a: -1.74e-7 x3^2, to 1e-9 absolute."""
    assert abs(paper.u_term(2).coefficient((0, 0, 2)) - (-1.74e-7)) < 1e-9


def test_linear_gain_is_u1_and_stabilises(paper):
    np.testing.assert_allclose(paper.linear_gain, [-1.35, 1.95, 1.0], rtol=0.01)
    assert np.max(paper.closed_loop_eigs.real) < 0 and np.max(paper.game_eigs.real) < 0


@pytest.mark.parametrize(
    ("wsu", "gain"),
    [(2.0, [-1.1367, 1.3944, 0.5]), (5.0, [-1.0015, 1.0439, 0.2]), (10.0, [-0.9531, 0.9212, 0.1])],
)
def test_wsu_sweep_first_order_gains(params, wsu, gain):
    result = design(steering_model(params, wsu=wsu), 1)
    np.testing.assert_allclose(result.linear_gain, gain, atol=6e-5)


# ----------------------------------------------------------------------------- beyond


@pytest.mark.parametrize("order", [1, 2, 3, 5, 7])
def test_hji_residual_falls_like_s_to_the_q_plus_2(params, order):
    """Along x = s x_hat the HJI of the order-q design against the exact (quadratic) plant."""
    result = design(steering_model(params), order, model_order=7)
    x_hat = np.array([0.3, -0.2, 0.9])
    s = np.geomspace(0.05, 0.4, 8)
    residual = np.abs(hji_values(result.model, result.storage_function, 1.0, s[:, None] * x_hat))
    slope = np.polyfit(np.log(s), np.log(residual), 1)[0]
    assert slope == pytest.approx(order + 2, abs=0.25)


def scalar_case():
    """x_dot = x + x^2/2 + (1/2 - x/5) w + (1 + x/3) u, h1 = x + x^2/4, chi = 1, gamma = 1.

    HJI: c(x) p^2 - f p - h^2 = 0 with c = ((1 + x/3)^2 - (1/2 - x/5)^2) / 4, whose
    stabilising root p = V'(x) = (f + sqrt(f^2 + 4 c h^2)) / (2 c) is analytic at 0.
    """
    x = sp.Symbol("x")
    half, third, fifth = sp.Rational(1, 2), sp.Rational(1, 3), sp.Rational(1, 5)
    f = x + half * x**2
    g1, g2, h = half - fifth * x, 1 + third * x, x + x**2 / 4
    c = ((g2**2) - g1**2) / 4
    p = (f + x * sp.sqrt((f / x) ** 2 + 4 * c * (h / x) ** 2)) / (2 * c)
    return x, f, g1, g2, h, sp.simplify(p)


def test_scalar_system_matches_closed_form_taylor_coefficients():
    x, f, g1, g2, h, p = scalar_case()
    q = 7
    model = taylor_model([f], [[g1]], [[g2]], [x], q, h1=[h])
    result = synthesize(model, 1.0, q)
    series = sp.series(p, x, 0, q + 1).removeO()
    v_exact = sp.integrate(series, x)
    for degree in range(2, q + 2):
        exact = float(v_exact.coeff(x, degree))
        ours = result.storage[degree - 2].coefficient((degree,))
        assert abs(ours - exact) < 1e-10, (degree, ours, exact)


def oracle_v3(plane, result, gamma):
    """Degree-3 storage coefficients by ``sympy.solve`` in exact rationals (like MuPAD)."""
    x = sp.Matrix(plane.symbols)

    def exact(expr):
        return expr.xreplace({a: sp.Rational(float(a)) for a in expr.atoms(sp.Float)})

    f, g1, g2 = exact(plane.f), exact(plane.g1), exact(plane.g2)
    theta = sp.Matrix(3, 3, lambda i, j: sp.Rational(float(result.theta[i, j])))
    exps = [e for e in np.ndindex(4, 4, 4) if sum(e) == 3]
    unknowns = sp.symbols("q0:10")
    v3 = sum(qj * sp.prod([s**k for s, k in zip(x, e)]) for qj, e in zip(unknowns, exps))
    vx = (x.T * theta * x)[0] + v3
    grad = sp.Matrix([vx.diff(s) for s in x])
    chi, g = sp.Rational(float(plane.wsu)) ** 2, sp.Rational(float(gamma))
    u = -(g2.T * grad)[0] / (2 * chi)
    w = (g1.T * grad)[0] / (2 * g**2)
    weights = [sp.Rational(float(a)) for a in plane.state_weights]
    h2 = sum((wi * s) ** 2 for wi, s in zip(weights, x))
    hji = sp.Poly(sp.expand((grad.T * f)[0] + h2 - chi * u**2 + g**2 * w**2), *x)
    equations = [c for mono, c in zip(hji.monoms(), hji.coeffs()) if sum(mono) == 3]
    solution = sp.solve(equations, unknowns, dict=True)[0]
    return {e: float(solution[qj]) for qj, e in zip(unknowns, exps)}


@pytest.mark.parametrize(
    ("speed", "wsu", "gamma"),
    [(2.0, 1.0, 1.0), (1.5, 3.0, 0.05)],
)
def test_degree_three_term_equals_exact_rational_oracle(params, speed, wsu, gamma):
    plane = steering_model(params, speed_m_s=speed, wsu=wsu)
    result = design(plane, 2, gamma)
    oracle = oracle_v3(plane, result, gamma)
    v3 = result.storage[1]
    scale = max(abs(c) for c in oracle.values())
    for exponent, value in oracle.items():
        assert abs(v3.coefficient(exponent) - value) < 1e-10 * scale, exponent


def test_diving_design_is_stabilising_and_hji_residual_shrinks(params):
    plane = diving_model(params)
    residuals = []
    for order in (1, 2, 3):
        result = design(plane, order, model_order=5)
        assert np.max(result.closed_loop_eigs.real) < 0
        assert result.gamma_min < 1.0
        x = 0.05 * np.array([[0.3, -0.2, 0.5, 1.0]])
        residuals.append(abs(hji_values(result.model, result.storage_function, 1.0, x)[0]))
    assert residuals[0] > residuals[1] > residuals[2]


# ----------------------------------------------------------------------------- bad input


def test_gamma_below_gamma_min_names_gamma_min(params, paper):
    g_min = paper.gamma_min
    assert 0 < g_min < 1
    design(steering_model(params), 1, gamma=g_min * 1.01)
    with pytest.raises(SynthesisError, match=f"gamma_min = {g_min:.6g}"):
        design(steering_model(params), 1, gamma=g_min * 0.9)


def test_gamma_min_is_the_riccati_solvability_edge(paper):
    """Just above gamma_min the game closed loop nears the imaginary axis; below: no solution."""
    f_mat, g1, g2, q_mat, chi = linear_part(paper.model)
    g_min = paper.gamma_min
    near = solve_game_riccati(f_mat, g1, g2, q_mat, chi, g_min * 1.001)
    assert -0.05 < np.max(near.game_eigs.real) < 0
    assert np.max(paper.game_eigs.real) < -0.2
    with pytest.raises(SynthesisError, match="unsolvable"):
        solve_game_riccati(f_mat, g1, g2, q_mat, chi, g_min * 0.999)


def test_non_stabilisable_model_is_refused(params):
    dead_rudder = params.with_coefficients(C_Ydr=0.0, C_Ndr=0.0)
    with pytest.raises(SynthesisError, match="not stabilisable"):
        design(steering_model(dead_rudder), 2)


@pytest.mark.parametrize("order", [0, -1, 1.5])
def test_order_below_one_is_refused(params, order):
    with pytest.raises(SynthesisError, match="order q"):
        design(steering_model(params), order)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"wsu": 0.0}, "W_su"),
        ({"wsu": -1.0}, "W_su"),
        ({"state_weights": (1.0, 0.0, 1.0)}, "W_s"),
        ({"state_weights": (1.0, 1.0, -2.0)}, "W_s"),
    ],
)
def test_non_positive_weights_are_refused(params, kwargs, needle):
    with pytest.raises(SynthesisError, match=needle):
        design(steering_model(params, **kwargs), 2)


def test_gamma_must_be_positive(paper):
    with pytest.raises(SynthesisError, match="gamma"):
        synthesize(paper.model, 0.0, 2)


def test_untrimmed_diving_model_is_refused(params):
    heavy = params.with_coefficients(buoyancy_to_weight=0.9)
    with pytest.raises(SynthesisError, match="equilibrium"):
        design(diving_model(heavy), 2)
