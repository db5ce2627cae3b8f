"""A floating hull (issue 29): it floats at the draft its shape predicts, and a heave offset
decays as the stated wave-radiation damping predicts (auvsim/physics/hull_shape.py,
model/README.md §8), against references computed here: the closed-form waterline of the
ellipsoid, Haskind's damping by adaptive quadrature (scipy) and a 1-DOF heave solve."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import dblquad, quad, solve_ivp
from scipy.optimize import brentq

from auvsim.physics.hull_shape import HullShape, radiation_damping
from auvsim.physics.ocean import OceanConfig
from auvsim.physics.simulator import Simulator
from tests.physics.ocean_models import HULL_CENTRE, hull_semi_axes, vehicle_with_buoyancy

RATIO = 1.01  # B / W


def _volume_fraction(t: float) -> float:
    """Fraction of an ellipsoid below a plane at t = (centre depth) / c (a ball cut at t)."""
    t = min(1.0, max(-1.0, t))
    return (2 + 3 * t - t**3) / 4


def haskind_heave_damping(a, b, c, rho, g, omega):
    """B_33 of the half ellipsoid in deep water: Haskind-Newman relation with the
    Froude-Krylov force rho g iint e^{-k z_b} e^{i k x.dir} dA over the waterplane, by
    adaptive quadrature."""
    k = omega**2 / g

    def force(beta):
        def part(fn):
            def integrand(y, x):
                z_bottom = c * math.sqrt(max(0.0, 1 - (x / a) ** 2 - (y / b) ** 2))
                return math.exp(-k * z_bottom) * fn(k * (x * math.cos(beta) + y * math.sin(beta)))

            width = lambda x: b * math.sqrt(max(0.0, 1 - (x / a) ** 2))  # noqa: E731
            return dblquad(integrand, -a, a, lambda x: -width(x), width, epsabs=1e-10)[0]

        return rho * g * math.hypot(part(math.cos), part(math.sin))

    integral = 4 * quad(lambda beta: force(beta) ** 2, 0, math.pi / 2, epsabs=1e-6)[0]
    return k / (8 * math.pi * rho * g * (g / (2 * omega))) * integral


def test_stated_radiation_damping_is_haskinds_and_has_the_long_wave_limit():
    """The number the model states (B_33 of model/README.md §8) is the documented
    formula's, evaluated here by adaptive quadrature; for a tiny hull it is the long-wave
    limit rho w^3 A_wp^2 / (2 g)."""
    rho, g = 1025.0, 9.81  # model/infante.xml
    a, b, c = hull_semi_axes()
    shape = HullShape((a, b, c))
    stated = radiation_damping(shape, rho, g, 3500.0, 2780.5)
    omega = stated.heave_omega_rad_s
    assert omega == pytest.approx(math.sqrt(rho * g * math.pi * a * b / 3500.0))
    assert stated.heave_n_s_m == pytest.approx(haskind_heave_damping(a, b, c, rho, g, omega),
                                               rel=1e-9)  # fmt: skip
    # a body small against the wavelength: B_33 -> rho w^3 A_wp^2 / (2 g)
    tiny = radiation_damping(HullShape((0.01 * a, 0.01 * b, 0.01 * c)), rho, g, 3500.0, 2780.5)
    area = math.pi * 1e-4 * a * b
    w = tiny.heave_omega_rad_s
    assert tiny.heave_n_s_m == pytest.approx(rho * w**3 * area**2 / (2 * g), rel=1e-4)


@pytest.mark.slow
def test_positive_hull_floats_at_its_draft_and_a_heave_offset_decays_as_predicted(tmp_path):
    """B = 1.01 W: the ellipsoid floats with its centre at t c below the surface,
    (2 + 3t - t^3)/4 = 1/1.01 (closed form). Released 5 cm deeper, its heave follows the
    1-DOF model of the stated forces: (m + f A33) z'' = W - f B + f C_Zww z'|z'| - B33 e^{-2 k
    h} z' (h: the shape centre's depth), and it has settled within 1 mm in 30 s."""
    vehicle = vehicle_with_buoyancy(tmp_path, RATIO)
    p = vehicle.params
    a, b, c = hull_semi_axes(RATIO)
    t_float = brentq(lambda t: _volume_fraction(t) - 1 / RATIO, -1, 1)
    draft_m = c * (1 + t_float)  # keel below the surface
    depth_float = t_float * c - HULL_CENTRE[2]  # of the centre of gravity
    sim = Simulator(vehicle, ocean=OceanConfig(free_surface=True))
    sim.reset(position_ned_m=(0, 0, depth_float))
    assert abs(sim.data.qacc[2]) < 1e-9  # the net vertical force is zero there
    # the dry cap above the waterline: pi a b c (1 - t)^2 (2 + t) / 3, 1 % of the volume
    freeboard = 2 * c - draft_m
    cap = math.pi * a * b * freeboard**2 * (3 * c - freeboard) / (3 * c**2)
    assert cap / (4 / 3 * math.pi * a * b * c) == pytest.approx(1 - 1 / RATIO, rel=1e-9)

    m, weight, buoyancy = p.mass_kg, p.weight_n, p.buoyancy_n
    added = p["m_minus_Z_wdot_kg"] - m
    rad = radiation_damping(sim.ocean.hull, p["rho_kg_m3"], p.gravity_m_s2,
                            m + added / 2, p.inertia_kg_m2[1] +
                            (p["Iy_minus_M_qdot_kg_m2"] - p.inertia_kg_m2[1]) / 2)  # fmt: skip
    b33 = haskind_heave_damping(a, b, c, p["rho_kg_m3"], p.gravity_m_s2, rad.heave_omega_rad_s)

    def heave(_t, y):
        z, w = y
        centre = z + HULL_CENTRE[2]
        f = _volume_fraction(centre / c)
        damping = b33 * math.exp(-2 * rad.heave_wavenumber_rad_m * max(centre, 0.0))
        force = weight - f * buoyancy + f * p["C_Zww"] * w * abs(w) - damping * w
        return [w, force / (m + f * added)]

    sim.reset(position_ned_m=(0, 0, depth_float + 0.05))
    times = np.arange(1, 301) * 0.1
    reference = solve_ivp(heave, (0, 30.0), [depth_float + 0.05, 0.0], t_eval=times,
                          method="DOP853", rtol=1e-11, atol=1e-12).y[0]  # fmt: skip
    depth = []
    for _ in times:
        sim.step()
        depth.append(sim.state().depth_m)
    depth = np.array(depth)
    np.testing.assert_allclose(depth, reference, atol=2e-4)
    assert abs(depth[-50:] - depth_float).max() < 1e-3
    # it decays in a few cycles (the linear damping ratio is about 0.1)
    period = 2 * math.pi / rad.heave_omega_rad_s
    assert abs(depth[times > 4 * period] - depth_float).max() < 0.1 * 0.05
