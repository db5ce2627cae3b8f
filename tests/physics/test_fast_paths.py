"""The per-control-step fast paths give, bit for bit, what their general forms give.

The stepping core calls these every control step, so they avoid numpy arrays; each is
checked here against the array form it shortcuts, at the boundaries where rounding
decides (hold-interval and schedule edges).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsim.errors import ConfigError
from auvsim.physics.noise import HeldNoise, band_limited_white_noise
from auvsim.physics.simulator import Simulator
from auvsim.scenarios.scenario import ReferenceConfig


def test_held_noise_scalar_path_equals_the_array_path_at_every_edge():
    noise = HeldNoise(band_limited_white_noise(10.0, 0.1), 0.1, seed=3)
    k = np.arange(0, 9000)
    # t = k * T_s as a loop accumulates it, just below and above each edge
    times = np.concatenate([k * 0.1, np.cumsum(np.full(9000, 0.1)), k * 0.1 - 1e-12,
                            k[1:] * 0.1 + 1e-7])  # fmt: skip
    times = times[times >= 0]
    scalar = np.array([noise(float(t)) for t in times])
    assert np.array_equal(scalar, noise.sample(times))
    with pytest.raises(ConfigError, match="t_s = -1.0"):
        noise(-1.0)
    with pytest.raises(ConfigError, match="t_s = nan"):
        noise(math.nan)


def test_yaw_schedule_scalar_path_equals_the_array_path():
    reference = ReferenceConfig(yaw_deg=(30.0, 10.0, -20.0), switch_period_s=200.0)
    times = np.concatenate([np.arange(0.0, 700.0, 0.1), [199.99999999, 200.0, 400.0, 1e6]])
    scalar = np.array([reference.desired_yaw_rad(float(t)) for t in times])
    assert np.array_equal(scalar, reference.desired_yaw_rad(times))
    assert reference.desired_yaw_rad(200.0) == math.radians(10.0)


def test_a_wrench_set_while_the_callback_stays_installed_acts_as_one_set_before_a_step():
    held, stepped = Simulator(), Simulator()
    for sim in (held, stepped):
        sim.reset(nu=(2.0, 0, 0, 0, 0, 0), thrust_n=200.0)
    wrenches = [(0.0, 40.0 * k, 0.0, 0.0, 0.0, -25.0 * k) for k in range(1, 6)]
    with held.hydrodynamics_installed():  # as the stepping core holds it over a run
        for wrench in wrenches:
            held.set_external_wrench(wrench)
            held.step()
    for wrench in wrenches:
        stepped.set_external_wrench(wrench)
        stepped.step()
    assert np.array_equal(held.data.qpos, stepped.data.qpos)
    assert np.array_equal(held.data.qvel, stepped.data.qvel)
    assert stepped.state().nu[1] > 0.01  # the wrench did act (sway pushed to starboard)


def test_instants_of_an_accumulated_clock_land_in_their_interval():
    # MuJoCo's time is a sum of steps: at 1 ms, t = 400 s arrives 2.5e-9 s early, which a
    # guard of 1e-9 interval missed (one noise sample and, at 10 ms, the 400 s yaw step late).
    reference = ReferenceConfig(yaw_deg=(30.0, 10.0, -20.0), switch_period_s=200.0)
    for step_s in (0.001, 0.0025, 0.01, 0.02):
        noise = HeldNoise(band_limited_white_noise(10.0, 0.1), 0.1, seed=3)
        per_period, t, late = round(0.1 / step_s), 0.0, []
        for k in range(1, 6001):
            for _ in range(per_period):
                t += step_s
            if noise.index(t) != k:
                late.append(k)
            if k in (2000, 4000):
                assert reference.desired_yaw_rad(t) == math.radians((10.0, -20.0)[k // 2000 - 1])
        assert not late, (step_s, late[:3])
