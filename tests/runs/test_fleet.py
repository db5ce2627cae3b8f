"""Fleets: N vehicles per step give what N single runs give (issue 13).

The reference is the single-vehicle pipeline (``runs.loop.run_steering`` on a
``physics.simulator.Simulator``), an independent implementation of the loop:
its own model (site-transmission actuators, visual geoms, sensors), its own callback
configuration and scalar (not vectorised) law evaluation.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from auvsim.errors import SimulationDiverged
from auvsim.experiments.steering import attenuation
from auvsim.physics.fleet import FleetSimulator
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import Vehicle, load_vehicle
from auvsim.runs import metrics
from auvsim.runs.controller_factory import controllers_for
from auvsim.runs.fleet import VehicleSetup, nominal_setups, run_fleet
from auvsim.runs.fleet_laws import PolynomialLaws
from auvsim.runs.loop import run_steering
from auvsim.scenarios.scenario import load_scenario, with_duration

CHANNELS = ("north_m", "east_m", "down_m", "yaw_rad", "u_m_s", "v_m_s", "r_rad_s", "rudder_rad",
            "thrust_n", "rudder_cmd_rad", "thrust_cmd_n", "w1_n", "w2_rad")  # fmt: skip
TOL = 1e-9  # float tolerance on a 60 s run (measured differences are ~1e-15)


def _law(config, vehicle):
    return controllers_for(config, vehicle.params, 2.0, follows_path=False, depth=False)[0]


@pytest.fixture(scope="module")
def setting():
    scenario = with_duration(load_scenario("steering"), 60.0)
    vehicle = load_vehicle()
    controller = _law(scenario.controller, vehicle)
    return scenario, vehicle, controller


def _single(scenario, vehicle, controller, seed, params=None, current=(0.0, 0.0, 0.0),
            position=(0.0, 0.0, 0.0), yaw_rad=0.0):  # fmt: skip
    """Today's single run (runner.run_steering on a Simulator) of one vehicle."""
    plant = vehicle if params is None else Vehicle(vehicle.model, params, vehicle.path)
    run, dist = scenario.run, scenario.disturbance
    sim = Simulator(plant, timestep_s=run.timestep_s, control_period_s=run.control_period_s,
                    current_ned_m_s=current)  # fmt: skip
    w1, w2 = dist.make_noises(seed)
    return run_steering(
        controller, scenario.reference.desired_yaw_rad, run.duration_s, sim=sim,
        speed_m_s=run.speed_m_s, process_disturbance=w1, measurement_noise=w2,
        input_coefficients=(dist.c_s1, dist.c_s2, dist.c_s3), start_position_ned_m=position,
        start_yaw_rad=yaw_rad,
    )  # fmt: skip


def _assert_same(record, single):
    assert len(record["t_s"]) == len(single["t_s"])
    np.testing.assert_allclose(record["t_s"], single["t_s"], rtol=0, atol=1e-12)
    for name in CHANNELS:
        np.testing.assert_allclose(record[name], single[name], rtol=0, atol=TOL, err_msg=name)


def test_a_batch_of_one_is_the_single_run(setting):
    scenario, vehicle, controller = setting
    result = run_fleet(nominal_setups(scenario, vehicle, controller, [3]), scenario, vehicle,
                       record=True)  # fmt: skip
    single = _single(scenario, vehicle, controller, 3)
    _assert_same(result.records[0], single)
    # and the metrics are those of the campaign's definitions on the single record
    m = result.metrics
    assert m["yaw_mse_rad2"][0] == pytest.approx(
        metrics.yaw_mse(single["yaw_rad"], single["yaw_desired_rad"]), rel=1e-12
    )
    assert m["rudder_max_deg"][0] == pytest.approx(
        math.degrees(np.abs(single["rudder_rad"]).max()), rel=1e-12
    )
    ratio = attenuation(single, scenario.controller.wsu)
    assert m["attenuation_max"][0] == pytest.approx(np.nanmax(ratio), rel=1e-9)
    assert not m["diverged"][0]


def test_a_batch_of_n_is_n_single_runs_with_their_own_parameters(setting):
    scenario, vehicle, controller = setting
    linear = _law(replace(scenario.controller, kind="linear"), vehicle)
    nominal = vehicle.params
    plants = [
        nominal,
        nominal.with_coefficients(C_Nr=1.2 * nominal["C_Nr"], C_Yv=0.9 * nominal["C_Yv"]),
        nominal.with_coefficients(m_minus_Y_vdot_kg=1.1 * nominal["m_minus_Y_vdot_kg"]),
        nominal.with_coefficients(C_Ndr=0.8 * nominal["C_Ndr"]),
    ]
    plants += [nominal, nominal]
    laws = [controller, controller, linear, controller, controller, controller]
    currents = [(0.0, 0.0, 0.0)] * 4 + [(0.1, 0.25, 0.0), (0.0, 0.0, 0.0)]  # a cross current
    starts = [((0.0, 0.0, 0.0), 0.0)] * 5 + [((3.0, -4.0, 1.0), math.radians(-12.0))]
    setups = [
        VehicleSetup(p, law, seed, current_ned_m_s=current, position_ned_m=pos, yaw_rad=yaw)
        for seed, (p, law, current, (pos, yaw)) in enumerate(zip(plants, laws, currents, starts))
    ]
    result = run_fleet(setups, scenario, vehicle, record=True)
    for k, setup in enumerate(setups):
        single = _single(scenario, vehicle, setup.controller, setup.noise_seed, setup.params,
                         setup.current_ned_m_s, setup.position_ned_m, setup.yaw_rad)  # fmt: skip
        _assert_same(result.records[k], single)
    # the perturbations matter: vehicles 0 and 1 (same law) do differ
    assert abs(result.metrics["yaw_mse_rad2"][0] - result.metrics["yaw_mse_rad2"][1]) > 1e-5


def test_a_diverging_vehicle_is_frozen_and_the_others_go_on(setting):
    scenario, vehicle, controller = setting
    # C_Xuu > 0: "drag" that pushes forward, u' ~ +u², a finite-time blow-up
    bad = vehicle.params.with_coefficients(C_Xuu=300.0)
    with pytest.raises(SimulationDiverged) as single_bad:
        _single(scenario, vehicle, controller, 1, bad)
    setups = [VehicleSetup(vehicle.params, controller, 0), VehicleSetup(bad, controller, 1),
              VehicleSetup(vehicle.params, controller, 2)]  # fmt: skip
    result = run_fleet(setups, scenario, vehicle, record=True, trace_every=5)
    m = result.metrics
    assert m["diverged"].tolist() == [False, True, False]
    trace, trace_t = result.extra["trace_yaw_error_rad"], result.extra["trace_t_s"]
    first = result.records[0]
    np.testing.assert_allclose(trace_t, first["t_s"][::5], atol=1e-12)
    np.testing.assert_allclose(
        trace[0],
        np.angle(np.exp(1j * (first["yaw_rad"] - first["yaw_desired_rad"])))[::5],
        atol=1e-12,
    )
    assert np.all(np.isnan(trace[1][trace_t > m["diverged_at_s"][1]]))
    assert m["diverged_at_s"][1] == pytest.approx(single_bad.value.time_s, abs=1e-9)
    assert math.isnan(m["yaw_mse_rad2"][1]) and not math.isnan(m["yaw_mse_rad2"][2])
    assert result.records[1].metadata["outcome"].startswith("diverged")
    assert result.records[1]["t_s"][-1] == pytest.approx(single_bad.value.time_s, abs=1e-9)
    for k in (0, 2):
        _assert_same(result.records[k], _single(scenario, vehicle, controller, k))


def test_vectorised_laws_equal_each_controller(setting):
    scenario, vehicle, controller = setting
    third = _law(replace(scenario.controller, order=3), vehicle)
    linear = _law(replace(scenario.controller, kind="linear"), vehicle)
    controllers = [controller, third, linear] * 5
    x = np.random.default_rng(0).normal(scale=[0.3, 0.1, 2.5], size=(15, 3))
    x[0, 2] = 7.0  # beyond pi: the NHSF laws wrap it
    x[1] = [5.0, 5.0, 0.0]  # saturates
    got = PolynomialLaws(controllers)(x)
    want = [c(0.0, row) for c, row in zip(controllers, x)]
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)


def _settling_from_record(record, yaw0, fraction, dt):
    """Worst settling time over the reference steps, by a plain loop over the samples."""
    t, ref = record["t_s"], record["yaw_desired_rad"]
    e = np.angle(np.exp(1j * (record["yaw_rad"] - ref)))  # wrapped error
    worst, start, previous = 0.0, 0, yaw0
    bounds = [i for i in range(1, len(t)) if ref[i] != ref[i - 1]] + [len(t)]
    for end in bounds:
        step = abs(np.angle(np.exp(1j * (ref[start] - previous))))
        outside = [i for i in range(start, end) if abs(e[i]) > fraction * step]
        if outside and outside[-1] == end - 1:
            return math.inf
        settle = t[outside[-1]] + dt - t[start] if outside else 0.0
        worst, start, previous = max(worst, settle), end, ref[start]
    return worst


def test_metrics_are_their_definitions_on_the_record(setting, monkeypatch):
    scenario, vehicle, _ = setting
    scenario = with_duration(scenario, 450.0)  # three reference steps
    tight = replace(scenario.controller, fin_limit_deg=6.0)  # saturates on the 30 deg step
    law = _law(tight, vehicle)
    setups = [VehicleSetup(vehicle.params, law, 0), VehicleSetup(vehicle.params, law, 1,
              yaw_rad=math.radians(8.0))]  # fmt: skip
    result = run_fleet(setups, scenario, vehicle, record=True)
    limit = math.radians(6.0)
    for k, record in enumerate(result.records):
        m = {name: values[k] for name, values in result.metrics.items()}
        saturated = np.sum(np.abs(record["rudder_cmd_rad"]) >= limit) * 0.1
        assert saturated > 1.0 and m["saturation_time_s"] == pytest.approx(saturated)
        want = _settling_from_record(record, setups[k].yaw_rad, 0.05, 0.1)
        assert math.isfinite(want) and m["settling_time_s"] == pytest.approx(want, abs=1e-9)
    # blocks of one control step (the incremental form) give the same numbers
    import auvsim.runs.fleet as fleet_module

    monkeypatch.setattr(fleet_module, "BLOCK_VALUES", 1)
    again = run_fleet(setups, scenario, vehicle)
    for name, values in result.metrics.items():
        np.testing.assert_allclose(again.metrics[name], values, rtol=1e-12, err_msg=name)


def test_fleets_of_one_size_share_the_compiled_model_not_the_state(setting):
    scenario, vehicle, controller = setting
    setups = nominal_setups(with_duration(scenario, 5.0), vehicle, controller, [0, 1])
    first = run_fleet(setups, with_duration(scenario, 5.0), vehicle, record=True)
    a = FleetSimulator(vehicle, [vehicle.params] * 2)
    b = FleetSimulator(vehicle, [vehicle.params] * 2)
    assert a.model is b.model and a.data is not b.data  # compiled once per process
    assert FleetSimulator(vehicle, [vehicle.params] * 3).model is not a.model
    a.qvel[:, 0] = 2.0
    b.forward()
    a.step()
    assert np.all(b.qvel == 0.0) and np.all(a.qpos[:, 0] > 0.0)
    # a run on the shared model after all that is the first run again, bit for bit
    again = run_fleet(setups, with_duration(scenario, 5.0), vehicle, record=True)
    for x, y in zip(first.records, again.records, strict=True):
        for name in CHANNELS:
            np.testing.assert_array_equal(x[name], y[name], err_msg=name)
