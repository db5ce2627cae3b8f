"""Closed-loop runs: where the disturbance and the measurement noise enter (paper eqs. 7, 9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsim.physics.simulator import Simulator
from auvsim.runs.loop import run_steering
from controllers.base import LinearStateFeedback

GAIN = np.array([1.35, -1.95, -1.0])  # paper eq. 29a as u = -K x
# Paper §4: F_s, G_s1 (w1 column), G_s2 at u0 = 2 m/s, x = [v, r, psi - psi_d].
F_S = np.array([[-0.1790, -0.9091, 0.0], [-0.4070, -0.8526, 0.0], [0.0, 1.0, 0.0]])
G_S1 = np.array([0.2532e-3, 0.2985e-3, 0.0])
G_S2 = np.array([0.1187, -0.3178, 0.0])


def test_constant_process_disturbance_gives_the_linear_steady_state():
    """x_ss = -(F - G K)^-1 G_s1 w1 for a small constant w1 (C_s1 = C_s2 = 1)."""
    w1 = 10.0  # N and N m: small enough for the linear model (v_ss ~ 1 cm/s)
    record = run_steering(
        LinearStateFeedback(GAIN, math.pi / 4),
        lambda t: 0.0,
        120.0,
        sim=Simulator(),
        process_disturbance=lambda t: w1,
    )
    expected = -np.linalg.solve(F_S - np.outer(G_S2, GAIN), G_S1 * w1)
    final = [record["v_m_s"][-1], record["r_rad_s"][-1], record["yaw_rad"][-1]]
    np.testing.assert_allclose(final, expected, rtol=0.02, atol=1e-6)
    assert abs(expected[2]) > 1e-3  # the disturbance really moves the heading


def test_constant_measurement_noise_biases_the_heading():
    """psi_m = psi + C_s3 w2 is regulated to psi_d, so psi settles at psi_d - C_s3 w2."""
    w2 = 0.5
    record = run_steering(
        LinearStateFeedback(GAIN, math.pi / 4),
        lambda t: math.radians(10),
        150.0,
        measurement_noise=lambda t: w2,
        input_coefficients=(1.0, 1.0, 0.1),
    )
    assert record["yaw_rad"][-1] == pytest.approx(math.radians(10) - 0.1 * w2, abs=1e-5)
    assert record["yaw_measured_rad"][-1] == pytest.approx(math.radians(10), abs=1e-5)
    np.testing.assert_array_equal(record["w2_rad"], np.full(len(record), w2))
