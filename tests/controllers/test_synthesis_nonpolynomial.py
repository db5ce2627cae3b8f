"""NHSF synthesis of a non-polynomial plant (sin and exp terms): its Taylor model and HJI.

The steering plant is polynomial (degree 2), so a wrong degree-3 Taylor term cannot show
there. Oracles: sympy's ``series``, one variable at a time (independent of the scaling
``x -> t x`` that :func:`controllers.hinf_synthesis.taylor_model` uses), and the HJI (19)
evaluated with the exact (non-polynomial) f, g1, g2 by ``sympy.lambdify``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import sympy as sp

from controllers.hinf_synthesis import gradient_values, synthesize, taylor_model

X1, X2 = sp.symbols("x1 x2")
STATE = (X1, X2)
#: x1' = sin x2 + x1 e^{x1}/2 - x1/5 + g1 w + g2 u,  x2' = -sin x1 + 3 (e^{x2} - 1)/10 - x2 + ...
F = (sp.sin(X2) + X1 * sp.exp(X1) / 2 - X1 / 5, -sp.sin(X1) + 3 * (sp.exp(X2) - 1) / 10 - X2)
G1 = ((2 * sp.cos(X1) / 5,), (sp.exp(-X2) / 5,))
G2 = ((sp.Integer(0),), (1 + 3 * sp.sin(X1) / 10,))
GAMMA = 2.0
ORDER = 6


def _series(expr, order: int) -> dict[tuple[int, int], float]:
    """Coefficients of the total-degree <= order Taylor polynomial, by nested sp.series."""
    inner = sp.series(expr, X1, 0, order + 1).removeO()
    both = sp.expand(sp.series(inner, X2, 0, order + 1).removeO())
    poly = sp.Poly(both, X1, X2)
    return {m: float(c) for m, c in zip(poly.monoms(), poly.coeffs()) if sum(m) <= order}


@pytest.fixture(scope="module")
def model():
    return taylor_model(F, G1, G2, STATE, ORDER)


def _check(poly, expr, highest: int):
    exact = _series(expr, highest)
    for exponent in itertools.product(range(highest + 1), repeat=2):
        if sum(exponent) > highest:
            continue
        ours, want = poly.coefficient(exponent), exact.get(exponent, 0.0)
        assert ours == pytest.approx(want, rel=1e-12, abs=1e-14), (str(expr), exponent)


def test_drift_matches_sympy_series_to_order_6(model):
    for i, expr in enumerate(F):
        _check(model.f[i], expr, ORDER)
    # the terms a wrong degree-3 (or 4, 5) expansion would change are really there
    assert model.f[0].coefficient((3, 0)) == pytest.approx(1 / 4)  # x1 e^x1 / 2: x1^3 / 4
    assert model.f[1].coefficient((3, 0)) == pytest.approx(1 / 6)  # -sin x1: +x1^3 / 6
    assert model.f[0].coefficient((0, 5)) == pytest.approx(1 / 120)


def test_input_matrices_match_sympy_series_to_order_5(model):
    for i in range(2):
        _check(model.g1[i][0], G1[i][0], ORDER - 1)
        _check(model.g2[i][0], G2[i][0], ORDER - 1)


def _exact_hji(result, x: np.ndarray) -> np.ndarray:
    """HJI (19) of the truncated storage function against the exact plant."""
    f = sp.lambdify(STATE, sp.Matrix(F), "numpy")
    g1 = sp.lambdify(STATE, sp.Matrix(G1), "numpy")
    g2 = sp.lambdify(STATE, sp.Matrix(G2), "numpy")
    grad = gradient_values(result.storage_function, x)
    out = []
    for xi, vx in zip(x, grad):
        fx = np.asarray(f(*xi), dtype=float).ravel()
        g1x = np.asarray(g1(*xi), dtype=float).reshape(2, 1)
        g2x = np.asarray(g2(*xi), dtype=float).reshape(2, 1)
        u = -0.5 * (g2x.T @ vx)  # chi = 1
        w = 0.5 / GAMMA**2 * (g1x.T @ vx)
        out.append(vx @ fx + xi @ xi - u @ u + GAMMA**2 * w @ w)
    return np.array(out)


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_hji_residual_against_the_exact_plant_falls_like_s_to_the_q_plus_2(model, order):
    result = synthesize(model, GAMMA, order)
    assert np.max(result.closed_loop_eigs.real) < 0
    x_hat = np.array([0.6, -0.8])
    s = np.geomspace(0.02, 0.12, 7)
    residual = np.abs(_exact_hji(result, s[:, None] * x_hat))
    slope = np.polyfit(np.log(s), np.log(residual), 1)[0]
    assert slope == pytest.approx(order + 2, abs=0.3)
