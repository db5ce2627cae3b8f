"""The hull's hydrodynamic forms at low and reverse relative surge (issue 29, item 5):
the paper's forward-speed numbers unchanged, dissipation in either direction, no axial
push from heaving or pitching at rest, and a floating hull that drifts with the waves
whichever end they come from."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from auvsim.physics.hydrodynamics import hydrodynamic_wrench
from auvsim.physics.vehicle import load_vehicle
from tests.physics.ocean_models import HULL_CENTRE, hull_semi_axes, vehicle_with_buoyancy
from tests.physics.test_ocean_motion import regular_wave_sim

PARAMS = load_vehicle().params


def paper_forms(p, nu, rudder, stern):
    """The paper's forward-speed forms (eqs. 1, 3, 5 and the assumed planes of
    model/README.md §3-5), as test_reference.py writes them."""
    c, m = p.coefficients, p.mass_kg
    u, v, w, p_, q, r = nu
    return (
        c["C_Xuu"] * u * abs(u) + c["C_Xvv"] * v * v + c["C_Xww"] * w * w + c["C_Xrr"] * r * r
        + c["C_Xqq"] * q * q + u * u * (c["C_Xdrdr"] * rudder**2 + c["C_Xdsds"] * stern**2),
        c["C_Yv"] * u * v + (c["C_Yr"] + m) * u * r + c["C_Yvv"] * v * abs(v)
        + c["C_Yrr"] * r * abs(r) + c["C_Ydr"] * u * u * rudder,
        c["C_Zw"] * u * w + (c["C_Zq"] - m) * u * q + c["C_Zww"] * w * abs(w)
        + c["C_Zqq"] * q * abs(q) + c["C_Zds"] * u * u * stern,
        c["C_Kp"] * u * p_ + c["C_Kpp"] * p_ * abs(p_),
        c["C_Mw"] * u * w + c["C_Mq"] * u * q + c["C_Mww"] * w * abs(w)
        + c["C_Mqq"] * q * abs(q) + c["C_Mds"] * u * u * stern,
        c["C_Nv"] * u * v + c["C_Nr"] * u * r + c["C_Nvv"] * v * abs(v)
        + c["C_Nrr"] * r * abs(r) + c["C_Ndr"] * u * u * rudder,
    )  # fmt: skip


def test_forward_flight_forms_are_the_papers():
    """u > 0 and incidence below 45 deg: the same numbers as the paper's forms."""
    rng = np.random.default_rng(4)
    for _ in range(500):
        u = rng.uniform(0.3, 3.0)
        v, w = rng.uniform(-0.3, 0.3, 2) * u
        p, q, r = rng.uniform(-0.2, 0.2, 3) * u
        fins = rng.uniform(-0.7, 0.7, 2)
        nu = (u, v, w, p, q, r)
        ours = hydrodynamic_wrench(PARAMS, nu, *fins)
        np.testing.assert_allclose(ours, paper_forms(PARAMS, nu, *fins), rtol=1e-14, atol=1e-12)


def test_at_rest_heaving_or_pitching_pushes_no_surge_and_damping_dissipates_astern():
    rng = np.random.default_rng(5)
    for _ in range(500):
        v, w, p, q, r = rng.uniform(-0.5, 0.5, 5)
        fins = rng.uniform(-0.7, 0.7, 2)
        assert hydrodynamic_wrench(PARAMS, (0.0, v, w, p, q, r), *fins)[0] == 0.0
        u = -rng.uniform(0.05, 2.0)
        # the damping terms alone (C_Yv, C_Zw, C_Kp, C_Mq, C_Nr: the rest zeroed)
        only_damping = PARAMS.with_coefficients(**{
            k: 0.0 for k in PARAMS.coefficients
            if k.startswith("C_") and k not in ("C_Yv", "C_Zw", "C_Kp", "C_Mq", "C_Nr")
        })  # fmt: skip
        nu = np.array([u, v, w, p, q, r])
        tau = np.array(hydrodynamic_wrench(only_damping, nu, 0.0, 0.0))
        tau[1] -= PARAMS.mass_kg * u * r  # (C_Yr + m) u r with C_Yr zeroed
        tau[2] += PARAMS.mass_kg * u * q  # (C_Zq - m) u q
        assert tau[1:] @ nu[1:] <= 0.0  # dissipated power, moving astern
        # the incidence drag opposes the axial flow, ahead or astern
        drag = hydrodynamic_wrench(PARAMS.with_coefficients(C_Xuu=0.0), nu, 0.0, 0.0)[0]
        assert drag >= 0.0  # astern: pushed ahead
        assert hydrodynamic_wrench(PARAMS.with_coefficients(C_Xuu=0.0), -nu, 0.0, 0.0)[0] <= 0.0


@pytest.mark.slow
def test_floating_hull_drifts_with_the_waves_alike_from_ahead_or_astern(tmp_path):
    """A hull 1 % positively buoyant floating in a 1 m / 6 s wave, released with the
    water's velocity: at rest relative to the water the hull's forces are fore-aft
    symmetric, so it drifts downwave at the same speed whether the waves come from ahead or
    from astern (within 1 %; the surge drag C_Xww w^2 of the forward-speed form pushed it
    astern: 42.4 against 39.5 m in 300 s), and it does not pitch over (< 5 deg)."""
    ratio = 1.01
    vehicle = vehicle_with_buoyancy(tmp_path, ratio)
    t = brentq(lambda t: (2 + 3 * t - t**3) / 4 - 1 / ratio, -1, 1)
    depth = t * hull_semi_axes(ratio)[2] - HULL_CENTRE[2]
    drift = []
    for direction in (math.pi, 0.0):  # towards south (head waves: the bow points north), north
        sim, _, _ = regular_wave_sim(1.0, 6.0, direction, vehicle, free_surface=True)
        water = sim.ocean.water([0.0, 0.0, 0.0], 0.0)[0]
        sim.reset(position_ned_m=(0.0, 0.0, depth), nu=(water[0], 0, water[2], 0, 0, 0))
        pitch = 0.0
        for _ in range(3000):
            sim.step()
            pitch = max(pitch, abs(sim.state().euler_rad[1]))
        assert math.degrees(pitch) < 5.0
        drift.append(sim.state().position_ned_m[0])
    assert drift[0] < -20.0 and drift[1] > 20.0  # downwave
    assert -drift[0] == pytest.approx(drift[1], rel=0.01)
