"""What a hull does in the ocean, against analytic references (issue 29): a neutrally
buoyant hull rides the orbits of a regular Airy wave."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsim.physics.ocean import OceanConfig, WavesConfig
from auvsim.physics.simulator import Simulator
from tests.physics.ocean_models import HULL, HULL_CENTRE

G = 9.81  # model/infante.xml <option gravity="0 0 9.81">


def regular_wave_sim(height_m: float, period_s: float, direction_rad: float = 0.0,
                     vehicle=None, **ocean) -> tuple[Simulator, float, float]:  # fmt: skip
    """A simulator in one deep-water regular wave travelling towards ``direction_rad``
    (``[ocean.waves] kind = "regular"``: a crest at the origin at t = 0): (sim, omega, k),
    omega and k from the deep-water dispersion omega^2 = g k."""
    omega = 2 * math.pi / period_s
    waves = WavesConfig(kind="regular", height_m=height_m, period_s=period_s,
                        direction_rad=direction_rad)  # fmt: skip
    sim = Simulator(vehicle, ocean=OceanConfig(waves=waves, **ocean))
    return sim, omega, omega**2 / G


def _airy_velocity(a, omega, k, position, t_s):
    """Deep-water Airy orbital velocity, NED, of a wave travelling north (crest at the
    origin at t = 0): u_n = w a e^{-kd} cos(k n - w t), u_d = -w a e^{-kd} sin(k n - w t)."""
    n, d = position[..., 0], position[..., 2]
    speed = omega * a * np.exp(-k * d)
    phase = k * n - omega * t_s
    return np.stack([speed * np.cos(phase), 0 * n, -speed * np.sin(phase)], -1)


@pytest.mark.slow
def test_neutral_hull_rides_the_orbits_of_a_regular_wave():
    """Zero thrust, 10 m deep, one 1 m / 9 s wave, the hull released with the water's
    velocity: over 300 s its mean depth stays within 0.1 m (no sinking: the convective
    part of the water's acceleration is upward on average) and its velocity is the Airy
    orbital velocity at its position (amplitude within 2 %, phase within 3 deg)."""
    a, period = 0.5, 9.0
    sim, omega, k = regular_wave_sim(2 * a, period)
    start = np.array([0.0, 0.0, 10.0])
    sim.reset(position_ned_m=start, nu=(*_airy_velocity(a, omega, k, start, 0.0), 0, 0, 0))
    t, position, velocity = [], [], []
    for _ in range(3000):
        sim.step()
        t.append(sim.data.time)
        position.append(sim.data.qpos[:3].copy())
        velocity.append(sim.data.qvel[:3].copy())  # world frame
    t, position, velocity = np.array(t), np.array(position), np.array(velocity)
    per = round(period / 0.1)
    means = [position[i : i + per, 2].mean() for i in range(0, 3000 - per, per)]
    assert max(means) - min(means) < 0.1, (min(means), max(means))
    reference = _airy_velocity(a, omega, k, position, t)
    for axis in (0, 2):  # north, down
        hull = np.mean(velocity[:, axis] * np.exp(1j * omega * t))
        airy = np.mean(reference[:, axis] * np.exp(1j * omega * t))
        assert abs(hull) / abs(airy) == pytest.approx(1.0, abs=0.02)
        assert abs(math.degrees(np.angle(hull / airy))) < 3.0


def test_hull_released_in_air_falls_at_g_until_it_meets_the_water():
    """Out of the water there is no buoyancy, no added mass, no damping: released at rest
    3 m above a flat sea (free surface on), the hull falls as z0 + g t^2 / 2 until its
    keel reaches the surface, then the water slows it."""
    sim = Simulator(ocean=OceanConfig(free_surface=True), control_period_s=0.01)
    z0 = -3.0
    sim.reset(position_ned_m=(0.0, 0.0, z0))
    keel = HULL_CENTRE[2] + HULL[2]  # below the centre of gravity
    contact_s = math.sqrt(2 * (-z0 - keel) / G)
    falling = 0
    while sim.data.time < contact_s + 0.3:
        sim.step()
        t, z = sim.data.time, sim.data.qpos[2]
        if t < contact_s - 1e-9:
            falling += 1
            assert z == pytest.approx(z0 + G * t * t / 2, abs=1e-9)
            assert sim.data.qvel[2] == pytest.approx(G * t, abs=1e-9)
    assert falling > 50
    assert sim.submerged_fraction() > 0
    assert sim.data.qvel[2] < G * sim.data.time - 0.05  # in the water: slower than a fall
