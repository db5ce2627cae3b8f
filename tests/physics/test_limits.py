"""Analytic limits of the physics: rest, steady surge, pure restoring."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import Vehicle, load_vehicle


def test_neutrally_buoyant_vehicle_at_rest_stays_put():
    sim = Simulator(control_period_s=1.0)
    sim.reset(position_ned_m=(0, 0, 10))
    sim.step(round(100.0 / sim.timestep_s))
    state = sim.state()
    assert np.abs(state.position_ned_m - [0, 0, 10]).max() < 1e-6
    assert np.abs(state.euler_rad).max() < 1e-9


@pytest.mark.parametrize("thrust_n", [250.0, 600.0])
def test_steady_surge_speed_solves_paper_eq_1(thrust_n):
    """Constant thrust: u settles where eq. 1's right-hand side vanishes (v = r = delta = 0)."""
    sim = Simulator(control_period_s=1.0)
    sim.reset(nu=(2.0, 0, 0, 0, 0, 0), thrust_n=thrust_n)
    sim.set_command(0.0, 0.0, thrust_n)
    sim.step(round(150.0 / sim.timestep_s))
    c_xuu = sim.params["C_Xuu"]
    expected = brentq(lambda u: c_xuu * u * abs(u) + thrust_n, 0.0, 10.0)
    assert sim.state().nu[0] == pytest.approx(expected, abs=1e-6)
    assert np.abs(sim.state().nu[1:]).max() < 1e-9


def test_heavy_vehicle_sinks_positive_depth_is_down():
    base = load_vehicle()
    heavy = Vehicle(base.model, base.params.with_coefficients(buoyancy_to_weight=0.99), base.path)
    sim = Simulator(heavy)
    sim.reset()
    sim.step(round(5.0 / sim.timestep_s))
    state = sim.state()
    assert state.depth_m > 0.0
    assert sim.sensor("pressure_position")[2] == pytest.approx(state.depth_m)
    # Early on, drag is negligible: z = ½ a t² with a = (W - B) / (m - Z_wdot).
    sim.reset()
    sim.step(round(0.5 / sim.timestep_s))
    params = heavy.params
    accel = (params.weight_n - params.buoyancy_n) / params["m_minus_Z_wdot_kg"]
    assert sim.state().depth_m == pytest.approx(0.5 * accel * 0.5**2, rel=1e-3)


def test_metacentric_roll_period():
    """Small roll oscillation at rest: omega² = z_BG B / (I_x - K_pdot) (no damping at u=0)."""
    sim = Simulator()
    roll0 = math.radians(1.0)
    sim.reset(euler_rad=(roll0, 0, 0))
    params = sim.params
    omega = math.sqrt(-params.r_cb_m[2] * params.buoyancy_n / params["Ix_minus_K_pdot_kg_m2"])
    quarter_period_steps = round((math.pi / 2 / omega) / sim.timestep_s)
    sim.step(quarter_period_steps * 2)  # half a period: roll -> -roll0 (quadratic damping tiny)
    assert sim.state().euler_rad[0] == pytest.approx(-roll0, rel=2e-2)
