"""The metrics of a steering run (auvsim.runs.metrics): closed forms, and the fleet's
incremental form against the record form on the same run."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from auvsim.errors import ConfigError
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs.compose import run_scenario
from auvsim.runs.controller_factory import controllers_for
from auvsim.runs.fleet import VehicleSetup, run_fleet
from auvsim.runs.metrics import (
    VALUE_METRICS,
    SteeringMetrics,
    attenuation_ratio,
    final_attenuation_ratio,
    rudder_amplitude,
    saturation_time_s,
    steering_metrics,
    steering_penalty,
    step_metrics,
    worst_settling_time_s,
    yaw_mse,
)
from auvsim.scenarios.scenario import load_scenario, with_duration
from controllers.angles import wrap_angle

# --- attenuation ratio, eq. (32) -----------------------------------------------------------


def test_attenuation_ratio_constant_signals():
    t = np.linspace(0.0, 10.0, 101)
    w = np.full((t.size, 2), [1.0, -2.0])  # ‖w‖² = 5
    p = np.full((t.size, 4), 0.5)  # ‖p‖² = 1
    ra = attenuation_ratio(t, p, w)
    assert math.isnan(ra[0])  # 0 / 0 at t0
    np.testing.assert_allclose(ra[1:], 1.0 / 5.0, rtol=1e-14)
    assert final_attenuation_ratio(t, p, w) == pytest.approx(0.2, rel=1e-14)


def test_attenuation_ratio_sine_cosine_closed_form():
    # ∫₀ᵗ cos² / ∫₀ᵗ sin² = (2t + sin 2t) / (2t − sin 2t)
    t = np.linspace(0.0, 20.0, 200_001)
    ra = attenuation_ratio(t, np.cos(t), np.sin(t))
    sel = t >= 0.5
    exact = (2 * t[sel] + np.sin(2 * t[sel])) / (2 * t[sel] - np.sin(2 * t[sel]))
    np.testing.assert_allclose(ra[sel], exact, rtol=1e-6)


def test_attenuation_ratio_vector_norm():
    # p = [sin, cos]: ‖p‖² = 1, w = 1 → R_a = 1 exactly, whatever the grid
    t = np.sort(np.random.default_rng(0).uniform(0, 5, 300))
    ra = attenuation_ratio(t, np.column_stack([np.sin(3 * t), np.cos(3 * t)]), np.ones_like(t))
    np.testing.assert_allclose(ra[1:], 1.0, rtol=1e-3)


def test_steering_penalty_is_eq_8():
    x = np.array([[0.1, -0.2, 0.3], [1.0, 2.0, 3.0]])
    delta = np.array([0.05, -0.5])
    p = steering_penalty(x, delta, wsu=5.0, state_weights=(1.0, 2.0, 3.0))
    h_s1 = np.vstack([np.diag([1.0, 2.0, 3.0]), np.zeros((1, 3))])
    l_s12 = np.array([0.0, 0.0, 0.0, 5.0])
    np.testing.assert_allclose(p, x @ h_s1.T + np.outer(delta, l_s12))


def test_attenuation_ratio_bad_shapes():
    t = np.linspace(0, 1, 10)
    with pytest.raises(ConfigError, match="p: expected shape"):
        attenuation_ratio(t, np.ones(9), np.ones(10))
    with pytest.raises(ConfigError, match="strictly increasing"):
        attenuation_ratio(t[::-1], np.ones(10), np.ones(10))


# --- tracking metrics ---------------------------------------------------------------------


def test_yaw_mse_wraps_the_error():
    psi = np.array([math.pi - 0.1, 0.0, 0.3])
    psi_d = np.array([-math.pi + 0.1, 0.0, 0.0])
    # errors: -0.2 (across ±pi), 0, 0.3
    assert yaw_mse(psi, psi_d) == pytest.approx((0.04 + 0.09) / 3)
    assert yaw_mse(psi, psi_d, wrap=False) == pytest.approx(((2 * math.pi - 0.2) ** 2 + 0.09) / 3)
    np.testing.assert_allclose(
        wrap_angle([math.pi, -math.pi, 3 * math.pi / 2]), [math.pi, math.pi, -math.pi / 2]
    )


def test_rudder_amplitude():
    delta = np.radians(np.concatenate([np.full(99, 2.0), [-10.0]]))  # one spike
    peak, p99 = rudder_amplitude(delta)
    assert peak == pytest.approx(math.radians(10.0))
    assert p99 < math.radians(2.1)


@pytest.mark.parametrize(("y0", "y1"), [(0.0, 0.5), (0.3, -0.2)])
def test_step_metrics_first_order(y0, y1):
    # y = y1 + (y0 - y1) e^{-t/tau}: no overshoot, 2 % settling at tau ln 50
    tau = 7.0
    t = np.linspace(0, 100, 1_000_001)
    y = y1 + (y0 - y1) * np.exp(-t / tau)
    m = step_metrics(t, y, y0, y1)
    assert m.overshoot_pct == 0.0
    assert m.settling_time_s == pytest.approx(tau * math.log(50.0), abs=2e-4)


def test_step_metrics_second_order_overshoot():
    # underdamped: overshoot exp(-pi zeta / sqrt(1 - zeta²)); settles within the envelope bound
    zeta, wn = 0.3, 0.5
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.linspace(0, 200, 400_001)
    y = 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    m = step_metrics(t, 2.0 * y, 0.0, 2.0)
    assert m.overshoot_pct == pytest.approx(
        100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-6
    )
    envelope_bound = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert 0.8 * envelope_bound < m.settling_time_s <= envelope_bound
    assert abs(y[t >= t[0] + m.settling_time_s] - 1).max() <= 0.02


def test_step_metrics_not_settled_is_inf():
    t = np.linspace(0, 1, 11)
    assert step_metrics(t, t * 0.5, 0.0, 1.0).settling_time_s == math.inf
    with pytest.raises(ConfigError, match="no step"):
        step_metrics(t, t, 1.0, 1.0)


# --- the fleet's incremental form against the record form -----------------------------------


@pytest.fixture(scope="module")
def fleet_run():
    scenario = with_duration(load_scenario("robust_case1"), 450.0)  # three reference steps
    scenario = replace(scenario, controller=replace(scenario.controller, fin_limit_deg=6.0))
    vehicle = load_vehicle()
    law = controllers_for(scenario.controller, vehicle.params, 2.0, follows_path=False,
                          depth=False)[0]  # fmt: skip
    setups = [VehicleSetup(vehicle.params, law, 0),
              VehicleSetup(vehicle.params, law, 1, yaw_rad=math.radians(8.0), wsu=2.0)]  # fmt: skip
    return scenario, setups, run_fleet(setups, scenario, vehicle, record=True)


def test_the_incremental_form_is_the_record_form_on_the_same_run(fleet_run):
    scenario, setups, result = fleet_run
    limit = math.radians(6.0)
    for k, record in enumerate(result.records):
        want = steering_metrics(record, wsu=setups[k].wsu, limit_rad=limit, dt_s=0.1,
                                yaw0_rad=setups[k].yaw_rad)  # fmt: skip
        assert want["saturation_time_s"] > 1.0  # the limit is reached: the metric is exercised
        assert math.isfinite(want["settling_time_s"]) and want["settling_time_s"] > 10.0
        for name in VALUE_METRICS:
            assert result.metrics[name][k] == pytest.approx(want[name], rel=1e-12, abs=1e-12), name


def test_the_record_form_of_a_single_run_is_the_fleets(fleet_run):
    # run_scenario (the single loop) of seed 0 against the fleet's vehicle 0
    scenario, setups, result = fleet_run
    record = run_scenario(scenario, seed=0)
    want = steering_metrics(record, wsu=1.0, limit_rad=math.radians(6.0), dt_s=0.1)
    for name in VALUE_METRICS:
        assert result.metrics[name][0] == pytest.approx(want[name], rel=1e-9), name


def test_blocks_of_any_size_give_the_same_metrics(fleet_run):
    scenario, setups, result = fleet_run
    record = result.records[1]
    columns = [record[c] for c in ("yaw_rad", "v_m_s", "r_rad_s", "rudder_rad", "rudder_cmd_rad",
                                   "w1_n", "w2_rad")]  # fmt: skip
    t, ref = record["t_s"], record["yaw_desired_rad"]
    sums = {}
    for block in (1, 7, 333, len(t)):
        acc = SteeringMetrics([setups[1].yaw_rad], [2.0], [math.radians(6.0)], 0.1, 0.05)
        for a in range(0, len(t), block):
            rows = slice(a, a + block)
            acc.add(t[rows], ref[rows], *(c[rows, None] for c in columns))
        sums[block] = acc.result()
    for name in VALUE_METRICS:
        for block in (1, 7, 333):
            assert sums[block][name][0] == pytest.approx(sums[len(t)][name][0], rel=1e-12), name


def test_saturation_and_settling_by_hand():
    assert saturation_time_s([0.0, 0.1, -0.1, 0.05], 0.1, 0.1) == pytest.approx(0.2)
    t = np.arange(8) * 0.5
    ref = np.array([1.0] * 4 + [0.0] * 4)  # steps of +1 (from 0) and -1
    yaw = np.array([0.0, 0.5, 0.99, 1.0, 1.0, 0.5, 0.0, 0.0])
    # step 1: band 0.05, last outside at t = 0.5 -> settled at 0.5 + 0.5 - 0 = 1.0 s;
    # step 2 (from t = 2.0): last outside t = 2.5 -> 2.5 + 0.5 - 2.0 = 1.0 s
    assert worst_settling_time_s(t, yaw, ref, 0.0, 0.5) == pytest.approx(1.0)
    yaw[-1] = 0.2  # outside at the last sample of the last step: never settled
    assert worst_settling_time_s(t, yaw, ref, 0.0, 0.5) == math.inf
