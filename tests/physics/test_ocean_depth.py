"""Waves over a seafloor (issue 29, item 6): finite-depth dispersion and kinematics against
Airy's finite-depth theory written here (wavenumbers solved independently with brentq)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from auvsim.physics import native_hydro
from auvsim.physics.ocean import Ocean, OceanConfig, SeafloorConfig, WavesConfig
from auvsim.physics.simulator import Simulator

G = 9.81  # model/infante.xml <option gravity="0 0 9.81">
FLOOR_M = 40.0
SEA = WavesConfig(hs_m=2.0, tp_s=8.0, components=50, spreading=2.0, seed=3)


def airy_finite_depth(a, omega, beta, phase, h, n, e, d, t):
    """Orbital velocity (north, east, down) of one component over a flat bed at depth h."""
    k = brentq(
        lambda k: G * k * math.tanh(k * h) - omega**2,
        1e-9,
        10 * omega**2 / G + 1,
        xtol=1e-15,
        rtol=1e-15,
    )
    theta = k * (n * math.cos(beta) + e * math.sin(beta)) - omega * t + phase
    horizontal = omega * a * math.cosh(k * (h - d)) / math.sinh(k * h) * math.cos(theta)
    up = omega * a * math.sinh(k * (h - d)) / math.sinh(k * h) * math.sin(theta)
    return np.array([horizontal * math.cos(beta), horizontal * math.sin(beta), -up])


def test_every_component_obeys_the_finite_depth_dispersion_over_a_seafloor():
    deep = Ocean(OceanConfig(waves=SEA), G).waves
    shallow = Ocean(OceanConfig(waves=SEA, seafloor=SeafloorConfig(FLOOR_M)), G).waves
    w, k = shallow.omega_rad_s, shallow.wavenumber_rad_m
    np.testing.assert_array_equal(w, deep.omega_rad_s)  # same sea, other water
    np.testing.assert_allclose(w**2, G * k * np.tanh(k * FLOOR_M), rtol=1e-13)
    np.testing.assert_allclose(deep.omega_rad_s**2, G * deep.wavenumber_rad_m, rtol=1e-15)
    assert np.all(k >= deep.wavenumber_rad_m * (1 - 1e-14))  # shorter in shallower water
    assert shallow.wavenumber_rad_m[0] / deep.wavenumber_rad_m[0] > 1.1  # the longest feel it


@pytest.mark.parametrize("backend", ["python", "native"])
def test_orbital_velocity_is_finite_depth_airy_and_vanishes_vertically_at_the_bed(backend):
    """At 10, 30 and 39 m over a 40 m floor the water velocity is the sum of finite-depth
    Airy components (the deep-water one was 22 % low at 30 m, 45 % at 39 m), and its
    vertical part is zero at the bed."""
    sim = Simulator(ocean=OceanConfig(waves=SEA, seafloor=SeafloorConfig(FLOOR_M)),
                    backend=backend)  # fmt: skip
    field = sim.ocean.waves
    rng = np.random.default_rng(8)
    for depth in (10.0, 30.0, 39.0, FLOOR_M):
        for _ in range(5):
            n, e, t = rng.uniform(-200, 200), rng.uniform(-200, 200), rng.uniform(0, 600)
            expected = sum(
                airy_finite_depth(a, w, b, ph, FLOOR_M, n, e, depth, t)
                for a, w, b, ph in zip(
                    field.amplitude_m, field.omega_rad_s, field.direction_rad, field.phase_rad
                )  # fmt: skip
            )
            if backend == "python":
                got = sim.ocean.water([n, e, depth], t)[0]
            else:
                sim._native.activate([0.0] * 6)
                got = native_hydro.ocean_wrench(np.eye(3), [n, e, depth], t, [0] * 6, 0, 0, 0,
                                                [0] * 6)[0]  # fmt: skip
            np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
            if depth == FLOOR_M:
                assert abs(got[2]) < 1e-15
    scale = np.abs(sim.ocean.water([0.0, 0.0, 39.0], 0.0)[0][:2]).max()
    assert scale > 0.01  # the bed still sees the horizontal orbits of the long waves
