"""Scenario runs and the frequency-response check of the nonlinear MuJoCo loop."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from auvsim.experiments import analysis
from auvsim.experiments import steering as experiments
from auvsim.physics.linearize import straight_flight
from auvsim.runs.compose import run_scenario
from auvsim.scenarios.scenario import load_scenario
from controllers.base import LinearStateFeedback

#: Paper eq. (29a), u[1] = -1.35 v + 1.95 r + 1.0 (psi - psi_d), in the paper's sign.
PAPER_U1 = np.array([-1.35, 1.95, 1.0])


def _paper_linear_law():
    return LinearStateFeedback(-PAPER_U1, math.radians(45))


@pytest.mark.parametrize("omega", [0.1, 0.3])
def test_mujoco_sine_sweep_matches_the_linearised_loop(vehicle, omega):
    # Independent: the loop's frequency response from the linearised MuJoCo step (with the
    # fin servo state), against a sine fit of the full nonlinear simulation at +-2 deg.
    gain, phase = experiments.sine_sweep_point(
        _paper_linear_law(), vehicle, omega, math.radians(2.0)
    )
    h = experiments.servo_loop_response(straight_flight(vehicle), PAPER_U1, [omega])[0]
    assert gain == pytest.approx(abs(h), rel=5e-3)
    assert math.degrees(phase) == pytest.approx(math.degrees(np.angle(h)), abs=0.5)
    # the fin servo matters: the paper's 3-state loop (no servo) is 3 % off at 0.3 rad/s
    if omega == 0.3:
        lin = straight_flight(vehicle)
        a = np.zeros((3, 3))
        a[:2, :2], a[2, 1] = lin.block(["v", "r"]), 1.0
        b = np.append(lin.block(["v", "r"], ["rudder"]).ravel(), 0.0)
        no_servo = analysis.closed_loop_yaw_response(a, b, PAPER_U1, omega)
        assert abs(gain - abs(no_servo)) > 0.02


def _short(name: str, seconds: float = 60.0):
    scenario = load_scenario(name)
    return replace(scenario, run=replace(scenario.run, duration_s=seconds))


def test_same_seed_same_record_other_seed_other_noise_same_statistics(vehicle):
    scenario = _short("robust_case2")
    first = run_scenario(scenario, vehicle=vehicle, controllers=(_paper_linear_law(), None))
    again = run_scenario(scenario, vehicle=vehicle, controllers=(_paper_linear_law(), None))
    other = run_scenario(scenario, seed=7, vehicle=vehicle, controllers=(_paper_linear_law(), None))
    for name in first.channels:
        np.testing.assert_array_equal(first[name], again[name], err_msg=name)
    assert not np.array_equal(first["w2_rad"], other["w2_rad"])
    assert other.metadata["seed"] == 7
    # held samples (T_s = 0.1 s = control period): one value per row; case II w2 has
    # mean 0.1, variance 0.2 (paper §5.1); 600 samples -> standard error of the mean 0.018
    for rec in (first, other):
        assert np.mean(rec["w2_rad"]) == pytest.approx(0.1, abs=0.06)
        assert np.var(rec["w2_rad"]) == pytest.approx(0.2, rel=0.25)


def test_attenuation_is_eq_32_of_the_recorded_signals(vehicle):
    record = run_scenario(
        _short("steering", 30.0), vehicle=vehicle, controllers=(_paper_linear_law(), None)
    )
    ratio = experiments.attenuation(record, wsu=1.0)
    x = experiments.steering_error_state(record)
    p2 = np.sum(x**2, axis=1) + record["rudder_rad"] ** 2
    w2 = record["w1_n"] ** 2 + record["w2_rad"] ** 2
    t = record["t_s"]
    manual = np.trapezoid(p2, t) / np.trapezoid(w2, t)
    assert ratio[-1] == pytest.approx(manual, rel=1e-12)


@pytest.mark.parametrize("name", ["steering", "steering_wsu2", "steering_wsu5",
                                  "steering_wsu10", "robust_case1", "robust_case2"])  # fmt: skip
def test_every_shipped_steering_scenario_turns_toward_its_first_heading(vehicle, name):
    # the scenario's own NHSF law (synthesised for its W_su), noise and all, for 30 s
    record = run_scenario(_short(name, 30.0), vehicle=vehicle)
    assert record.metadata["outcome"] == "completed" and record.metadata["scenario"] == name
    first = math.radians(load_scenario(name).reference.yaw_deg[0])
    assert abs(record["yaw_rad"][-1] - first) < 0.5 * abs(first)  # more than half-way there
    assert np.abs(record["rudder_rad"]).max() <= math.radians(45) + 1e-9
