"""Model hygiene, sign conventions, bad input, callback handling and divergence."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pytest

from auvsim.errors import ConfigError, ModelError, SimulationDiverged
from auvsim.physics import hydrodynamics
from auvsim.physics.simulator import Simulator, control_substeps, passive_callback
from auvsim.physics.vehicle import DEFAULT_MODEL, MODEL_DIR, Vehicle, load_vehicle
from auvsim.runs.loop import run_steering
from controllers.base import LinearStateFeedback
from telemetry.record import RunRecord

MODEL_TEXT = DEFAULT_MODEL.read_text()


def write_model(tmp_path, text, name="bad.xml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ---------------------------------------------------------------- hygiene
@pytest.mark.parametrize("name", ["infante.xml", "scene.xml"])
def test_model_files_compile_without_warnings(name):
    model = mujoco.MjModel.from_xml_path(str(MODEL_DIR / name))
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning)


def test_ten_seconds_of_seeded_random_controls_raise_no_warning():
    rng = np.random.default_rng(1234)
    sim = Simulator(control_period_s=0.5)
    sim.reset(nu=(2, 0, 0, 0, 0, 0), thrust_n=400)
    low, high = sim.model.actuator_ctrlrange.T
    for _ in range(20):
        sim.set_command(*rng.uniform(low, high))
        sim.step()
    assert sim.state().time_s == pytest.approx(10.0)
    assert all(w.number == 0 for w in sim.data.warning)
    assert np.all(np.isfinite(sim.data.qvel))


def test_ctrl_range_of_rudder_is_45_degrees():
    model = load_vehicle().model
    rudder = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "rudder")
    np.testing.assert_allclose(model.actuator_ctrlrange[rudder], [-math.pi / 4, math.pi / 4])


# ---------------------------------------------------------------- signs
def test_rudder_sign_convention():
    """Positive rudder -> positive sway force, negative yaw moment (paper, docs/design.md §2)."""
    params = load_vehicle().params
    wrench = hydrodynamics.hydrodynamic_wrench(params, (2.0, 0, 0, 0, 0, 0), 0.1, 0.0)
    assert wrench[1] > 0 and wrench[5] < 0
    sim = Simulator()
    sim.reset(nu=(2, 0, 0, 0, 0, 0), thrust_n=400, rudder_rad=0.1)
    sim.set_command(0.1, 0.0, 400)
    sim.step(10)
    state = sim.state()
    assert state.nu[1] > 0 and state.nu[5] < 0


def test_stern_plane_sign_convention():
    """Positive stern plane -> positive (downward) heave force and nose-up pitch moment."""
    params = load_vehicle().params
    wrench = hydrodynamics.hydrodynamic_wrench(params, (2.0, 0, 0, 0, 0, 0), 0.0, 0.1)
    assert wrench[2] > 0 and wrench[4] > 0


def test_imu_reads_gravity_reaction_and_body_rates():
    sim = Simulator()
    sim.reset(nu=(2, 0, 0, 0, 0, 0.05), thrust_n=400)
    # FRD accelerometer at rest-like attitude reads -g on z (specific force, z down).
    assert sim.sensor("accelerometer")[2] == pytest.approx(-sim.params.gravity_m_s2, abs=0.05)
    np.testing.assert_allclose(sim.sensor("gyro"), sim.state().nu[3:], atol=1e-12)


# ---------------------------------------------------------------- bad input
def test_missing_file_names_it(tmp_path):
    with pytest.raises(ModelError, match=r"nope\.xml.*not found"):
        load_vehicle(tmp_path / "nope.xml")


def test_malformed_xml_names_file_and_line(tmp_path):
    path = write_model(tmp_path, MODEL_TEXT.replace("</custom>", "</custm>"))
    with pytest.raises(ModelError, match=r"bad\.xml: malformed XML .*line"):
        load_vehicle(path)


def test_missing_coefficient_is_named(tmp_path):
    text = re.sub(r'\s*<numeric name="C_Nr" data="[^"]*"/>', "", MODEL_TEXT)
    with pytest.raises(ModelError, match=r"bad\.xml: missing coefficient .*'C_Nr'"):
        load_vehicle(write_model(tmp_path, text))


@pytest.mark.parametrize("value", ["nan", "inf"])
def test_non_finite_coefficient_is_named(tmp_path, value):
    text = re.sub(r'(<numeric name="C_Yv" data=")[^"]*"', rf'\g<1>{value}"', MODEL_TEXT)
    with pytest.raises(ModelError, match=r"'C_Yv'.*not finite"):
        load_vehicle(write_model(tmp_path, text))


def test_wrong_length_coefficient_is_named(tmp_path):
    text = MODEL_TEXT.replace('name="r_cb_m" data="0 0 -0.05"', 'name="r_cb_m" data="0 -0.05"')
    with pytest.raises(ModelError, match=r"'r_cb_m'.*2 value.*expected 3"):
        load_vehicle(write_model(tmp_path, text))


@pytest.mark.parametrize("mass", ["0", "-5", "heavy"])
def test_non_positive_mass_is_refused(tmp_path, mass):
    text = MODEL_TEXT.replace('mass="2000"', f'mass="{mass}"')
    with pytest.raises(ModelError, match=r"bad\.xml: <inertial mass=.*expected"):
        load_vehicle(write_model(tmp_path, text))


def test_mass_above_total_sway_inertia_is_refused(tmp_path):
    text = MODEL_TEXT.replace('mass="2000"', 'mass="4500"')
    with pytest.raises(ModelError, match=r"m_minus_Y_vdot_kg.*added mass must be >= 0"):
        load_vehicle(write_model(tmp_path, text))


def test_non_ned_gravity_is_refused(tmp_path):
    text = MODEL_TEXT.replace('gravity="0 0 9.81"', 'gravity="0 0 -9.81"')
    with pytest.raises(ModelError, match=r"gravity.*expected NED"):
        load_vehicle(write_model(tmp_path, text))


@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan")])
def test_non_positive_timestep_is_refused(dt):
    with pytest.raises(ConfigError, match=r"timestep_s = .*expected a finite value > 0"):
        Simulator(timestep_s=dt)


def test_non_integer_control_ratio_is_refused():
    with pytest.raises(ConfigError, match=r"not an integer multiple .*timestep_s = 0.01"):
        Simulator(control_period_s=0.015)
    assert control_substeps(0.1, 0.01) == 10
    assert control_substeps(0.3, 0.1) == 3  # float noise in 0.3 / 0.1 is tolerated


# ---------------------------------------------------------------- callbacks
def sentinel_callback(model, data):
    raise AssertionError("the sentinel callback must never run")


def test_passive_callback_is_restored_after_an_exception():
    mujoco.set_mjcb_passive(sentinel_callback)
    try:
        with pytest.raises(RuntimeError, match="inside"), passive_callback(lambda m, d: None):
            assert mujoco.get_mjcb_passive() is not sentinel_callback
            raise RuntimeError("inside")
        assert mujoco.get_mjcb_passive() is sentinel_callback
    finally:
        mujoco.set_mjcb_passive(None)


def unstable_vehicle():
    base = load_vehicle()
    # C_Nr > 0: the yaw rate grows at about 12 /s, so the run diverges within seconds.
    return Vehicle(base.model, base.params.with_coefficients(C_Nr=2e4), base.path)


def test_divergence_raises_with_time_and_state_and_restores_callback():
    sim = Simulator(unstable_vehicle())
    sim.reset(nu=(2, 0, 0, 0, 0, 0.01), thrust_n=400)
    mujoco.set_mjcb_passive(None)
    with pytest.raises(SimulationDiverged, match=r"diverged at t = .* s") as info:
        for _ in range(100):
            sim.step()
    assert mujoco.get_mjcb_passive() is None
    assert 0 < info.value.time_s < 10
    assert np.all(np.isfinite(info.value.qvel))


def test_diverging_run_keeps_its_record(tmp_path):
    path = tmp_path / "diverged.npz"
    controller = LinearStateFeedback([0, 0, -1.0], math.pi / 4)  # any rudder starts a turn
    with pytest.raises(SimulationDiverged) as info:
        run_steering(
            controller, lambda t: 0.1, 100.0, sim=Simulator(unstable_vehicle()), record_path=path
        )
    saved = RunRecord.load(path)
    assert saved.metadata["outcome"].startswith("SimulationDiverged")
    assert len(saved) == len(info.value.record) > 0
    assert saved["t_s"][-1] < 100.0
