"""Analysis metrics against closed forms and independent computations.

Golden numbers: paper §4 (F_s, G_s2, G_s1, eq. 29a), docs/design.md §4 (first-order gains for
W_su = 2, 5, 10 and the bandwidths 0.234, 0.163, 0.085, 0.046 rad/s).
"""

import math

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import solve_continuous_are

from auvsim.errors import ConfigError
from auvsim.experiments.analysis import (
    bandwidth_rad_s,
    closed_loop_yaw_response,
    fit_sinusoid,
    sine_gain_phase,
)

# paper §4, linear model at u0 = 2 m/s, x = [v, r, psi - psi_d]
F_S = np.array([[-0.1790, -0.9091, 0.0], [-0.4070, -0.8526, 0.0], [0.0, 1.0, 0.0]])
G_S2 = np.array([0.1187, -0.3178, 0.0])
G_S1 = np.array([0.2532e-3, 0.2985e-3, 0.0])

# u = K x (paper sign): W_su = 1 from eq. (29a), 2, 5, 10 from docs/design.md §4
GAINS = {
    1: [-1.35, 1.95, 1.0],
    2: [-1.1367, 1.3944, 0.5],
    5: [-1.0015, 1.0439, 0.2],
    10: [-0.9531, 0.9212, 0.1],
}
BANDWIDTH = {1: 0.234, 2: 0.163, 5: 0.085, 10: 0.046}  # docs/design.md §4 [rad/s]


# --- frequency response and bandwidth ------------------------------------------------------


def test_game_riccati_gains_match_design_notes():
    # independent: solve eq. (28) as an ARE with the indefinite weight diag(W², -γ²)
    for wsu in (2, 5, 10):
        theta = solve_continuous_are(
            F_S, np.column_stack([G_S2, G_S1]), np.eye(3), np.diag([wsu**2, -1.0])
        )
        k = -(G_S2 @ theta) / wsu**2  # u[1] = -χ⁻¹ G_s2ᵀ Θ x
        np.testing.assert_allclose(k, GAINS[wsu], atol=1e-4)


@pytest.mark.parametrize("wsu", [1, 2, 5, 10])
def test_bandwidth_matches_design_notes(wsu):
    bw = bandwidth_rad_s(F_S, G_S2, GAINS[wsu])
    assert round(bw, 3) == BANDWIDTH[wsu]
    # it is the −3 dB point of the response, DC gain 1
    h0, hb = closed_loop_yaw_response(F_S, G_S2, GAINS[wsu], [0.0, bw])
    assert abs(h0) == pytest.approx(1.0, abs=1e-12)
    assert 20 * math.log10(abs(hb)) == pytest.approx(-3.0, abs=1e-9)


def test_frequency_response_matches_modal_expansion():
    k = np.array(GAINS[1])
    a_cl = F_S + np.outer(G_S2, k)
    # independent route: modal expansion H(s) = Σ c_i b_i / (s − λ_i) from A_cl = V Λ V⁻¹
    lam, v = np.linalg.eig(a_cl)
    b_modal = np.linalg.solve(v, -G_S2 * k[2])
    c_modal = v[2]
    w = np.geomspace(1e-3, 10, 50)
    h_ref = (c_modal * b_modal / (1j * w[:, None] - lam)).sum(axis=1)
    np.testing.assert_allclose(closed_loop_yaw_response(F_S, G_S2, k, w), h_ref, rtol=1e-10)


def test_bandwidth_refuses_unstable_loop():
    with pytest.raises(ConfigError, match="not stable"):
        bandwidth_rad_s(F_S, G_S2, [0.0, 0.0, 0.0])  # open loop: eigenvalue +0.1795
    with pytest.raises(ConfigError, match=r"A \(3, 3\)"):
        bandwidth_rad_s(np.eye(2), G_S2, GAINS[1])


# --- sine fits -------------------------------------------------------------------------


def test_fit_sinusoid_recovers_parameters():
    rng = np.random.default_rng(3)
    t = np.arange(0, 200, 0.1)
    omega = 0.37
    y = 0.3 + 0.01 * t + 2.0 * np.sin(omega * t + 0.7) + 0.05 * rng.standard_normal(t.size)
    fit = fit_sinusoid(t, y, omega, trend=True)
    assert fit.amplitude == pytest.approx(2.0, rel=2e-3)
    assert fit.phase_rad == pytest.approx(0.7, abs=2e-3)
    assert fit.offset == pytest.approx(0.3, abs=0.01)
    assert fit.slope == pytest.approx(0.01, abs=1e-4)
    assert fit.rms_residual == pytest.approx(0.05, rel=0.1)


@pytest.mark.parametrize("omega", [0.05, 0.234, 0.6])
def test_sine_gain_phase_of_simulated_linear_loop(omega):
    # simulate the linear closed loop (scipy lsim), fit after the transient, compare to H(jω)
    k = np.array(GAINS[1])
    a_cl = F_S + np.outer(G_S2, k)
    sys = signal.StateSpace(a_cl, (-G_S2 * k[2])[:, None], [[0, 0, 1]], [[0]])
    period = 2 * math.pi / omega
    t = np.linspace(0, 10 * period, 20_001)
    u = np.radians(10.0) * np.sin(omega * t)
    _, y, _ = signal.lsim(sys, u, t)
    keep = t >= 4 * period  # slowest pole −0.215 1/s: transient < 1e-4 after 4 periods
    gain, phase = sine_gain_phase(t[keep], u[keep], y[keep], omega)
    h = closed_loop_yaw_response(F_S, G_S2, k, omega)
    assert gain == pytest.approx(abs(h), rel=1e-3)
    assert phase == pytest.approx(np.angle(h), abs=1e-3)
