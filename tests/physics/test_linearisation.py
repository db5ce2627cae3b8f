"""The MuJoCo step, linearised numerically, equals the paper's linear model (paper §4)."""

from __future__ import annotations

import numpy as np
import pytest

from auvsim.physics.linearize import straight_flight
from auvsim.physics.simulator import Simulator

# Paper §4, at u0 = 2 m/s: F_s over x = [v, r, psi], G_s2 the rudder column.
PAPER_F_S = np.array([[-0.1790, -0.9091, 0.0], [-0.4070, -0.8526, 0.0], [0.0, 1.0, 0.0]])
PAPER_G_S2 = np.array([0.1187, -0.3178, 0.0])
STEERING = ["v", "r", "yaw"]


def linear_model_at(speed_m_s: float):
    lin = straight_flight(speed_m_s=speed_m_s)
    return lin.block(STEERING), lin.block(STEERING, ["rudder"]).ravel(), lin


def assert_within_one_percent(actual, expected):
    scale = np.abs(expected).max()
    nonzero = expected != 0
    np.testing.assert_allclose(actual[nonzero], expected[nonzero], rtol=0.01)
    assert np.all(np.abs(actual[~nonzero]) < 1e-4 * scale), actual


def test_steering_block_equals_paper_at_2_m_s():
    f_s, g_s2, _ = linear_model_at(2.0)
    assert_within_one_percent(f_s, PAPER_F_S)
    assert_within_one_percent(g_s2, PAPER_G_S2)


def test_open_loop_sway_yaw_is_directionally_unstable():
    f_s, _, _ = linear_model_at(2.0)
    # docs/design.md §3: eigenvalues +0.1795, -1.2111 of the paper's sway/yaw block.
    np.testing.assert_allclose(
        sorted(np.linalg.eigvals(f_s[:2, :2]).real), [-1.2111, 0.1795], atol=2e-3
    )


@pytest.mark.parametrize("speed_m_s", [1.5, 3.0])
def test_linear_model_scales_with_speed(speed_m_s):
    """F is proportional to u and G_u to u² (docs/design.md §3)."""
    f_s, g_s2, _ = linear_model_at(speed_m_s)
    ratio = speed_m_s / 2.0
    expected_f = PAPER_F_S.copy()
    expected_f[:2, :2] *= ratio
    assert_within_one_percent(f_s, expected_f)
    assert_within_one_percent(g_s2, PAPER_G_S2 * ratio**2)


def test_servo_lag_and_input_columns():
    """Rudder act follows its command as a first-order lag with the model's time constant."""
    sim = Simulator()
    tau_s = float(sim.model.actuator_dynprm[0, 0])
    _, _, lin = linear_model_at(2.0)
    rudder = lin.INDEX["rudder"]
    assert lin.a[rudder, rudder] == pytest.approx(-1 / tau_s, rel=1e-6)
    assert lin.b[rudder, 0] == pytest.approx(1 / tau_s, rel=1e-6)
    # The command itself acts only through the servo, never directly on the hull.
    assert np.all(np.abs(lin.b[: lin.INDEX["rudder"], :]) < 1e-6)
