"""The machinery of ``auvsim bench --convergence`` (no timing is asserted): errors fall at
each integrator's order, the reference equals itself, the printed-number comparison sees a
change, and the peer's RK4 reference converges (skipped with the reason without it)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from auvsim.bench import convergence, peer
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs.controller_factory import scenario_controllers
from auvsim.scenarios.scenario import load_scenario
from telemetry.record import RunRecord


@pytest.fixture(scope="module")
def setup():
    vehicle = load_vehicle()
    scenario = load_scenario("steering")
    scenario = replace(scenario, run=replace(scenario.run, duration_s=20.0))
    controller, _ = scenario_controllers(scenario, vehicle.params)
    return scenario, vehicle, controller


def _case(setup, integrator, h):
    scenario, vehicle, controller = setup
    return convergence.run_case(scenario, vehicle, controller, integrator, h)


def test_errors_fall_at_the_integrators_order(setup):
    reference = _case(setup, "RK4", 0.001)
    order = {}
    for integrator, (h, coarse) in {"RK4": (0.01, 0.02), "EULER": (0.005, 0.01)}.items():
        fine_error = convergence.trajectory_error(
            _case(setup, integrator, h).record, reference.record
        )["position_max_m"]
        coarse_error = convergence.trajectory_error(_case(setup, integrator, coarse).record,
                                                    reference.record)["position_max_m"]  # fmt: skip
        order[integrator] = math.log2(coarse_error / fine_error)
    # Euler: first order. RK4: measured 3.2 on this loop (10 -> 20 ms), above 2 and far
    # above Euler's; an integrator setting that did not take effect gives the same order.
    assert 0.8 < order["EULER"] < 1.2, order
    assert 2.8 < order["RK4"] < 4.5, order


def test_the_reference_equals_itself_and_its_numbers_are_kept(setup):
    a, b = _case(setup, "RK4", 0.01), _case(setup, "RK4", 0.01)
    error = convergence.trajectory_error(a.record, b.record)
    assert error == {"position_max_m": 0.0, "position_rms_m": 0.0, "yaw_max_deg": 0.0,
                     "yaw_rms_deg": 0.0}  # fmt: skip
    numbers = convergence.printed_numbers(a.record, setup[0])
    assert "yaw MSE [rad²]" in numbers and "max |δ_r| [deg]" in numbers
    assert convergence.changed_numbers(convergence.printed_numbers(b.record, setup[0]),
                                       numbers) == []  # fmt: skip


def test_a_changed_trajectory_changes_the_error_and_the_printed_numbers(setup):
    record = _case(setup, "RK4", 0.01).record
    channels = {name: record[name].copy() for name in record.channels}
    channels["yaw_rad"] = channels["yaw_rad"] + math.radians(0.5)
    channels["east_m"] = channels["east_m"] + 3.0
    shifted = RunRecord(channels, dict(record.metadata))
    error = convergence.trajectory_error(shifted, record)
    assert error["position_max_m"] == pytest.approx(3.0)
    assert error["yaw_max_deg"] == pytest.approx(0.5)
    numbers = convergence.printed_numbers(record, setup[0])
    changed = convergence.changed_numbers(convergence.printed_numbers(shifted, setup[0]), numbers)
    assert "yaw MSE [rad²]" in changed
    assert convergence.trajectory_error(shifted, record, until_s=0.0)["position_max_m"] == 3.0


def test_records_on_different_control_periods_are_refused(setup):
    record = _case(setup, "RK4", 0.01).record
    channels = {name: record[name] * (2.0 if name == "t_s" else 1.0) for name in record.channels}
    with pytest.raises(ValueError, match="different time bases"):
        convergence.trajectory_error(RunRecord(channels, {}), record)


def test_a_peer_folder_named_wrongly_is_an_error_naming_the_variable(monkeypatch, tmp_path):
    from auvsim.errors import ConfigError

    monkeypatch.setenv(peer.ENV, str(tmp_path))
    with pytest.raises(ConfigError, match=peer.ENV):
        peer.find_folder()


def test_the_peers_euler_is_first_order_against_its_rk4():
    folder, reason = peer.find_folder()
    if folder is None:
        pytest.skip(reason)
    pvs = peer.load(folder)
    horizon = 4.0
    fine = peer.rk4_run(pvs, horizon, substeps=2)
    coarse = peer.rk4_run(pvs, horizon, substeps=1)
    euler, _ = peer.shipped_run(pvs, horizon)
    rk4_error = peer.eta_error(coarse, fine)["position_max_m"]
    euler_error = peer.eta_error(euler, fine)["position_max_m"]
    assert np.isfinite(euler_error) and euler_error > 0
    assert rk4_error < 1e-3 * euler_error  # the reference is far finer than what it judges
