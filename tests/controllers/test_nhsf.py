"""The NHSF runtime controller, its disk cache, and closed loops in MuJoCo."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from auvsim.physics.simulator import Simulator
from auvsim.physics.trim import trim_thrust_n
from auvsim.runs.loop import run_steering
from controllers import synthesis_cache
from controllers.angles import wrap_angle
from controllers.base import LinearStateFeedback
from controllers.hinf_synthesis import SynthesisError
from controllers.nhsf import NHSFController, diving_controller, steering_controller
from controllers.polynomial import Polynomial
from controllers.speed import SpeedHold

LIMIT = math.radians(45)


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AUVSIM_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / "synthesis"


# ----------------------------------------------------------------------------- runtime


@pytest.mark.parametrize("as_array", [False, True])
def test_wrap_angle_half_open_interval_scalar_and_array(as_array):
    def wrap(a):
        return float(wrap_angle(np.array([a]))[0]) if as_array else wrap_angle(a)

    assert wrap(math.pi) == pytest.approx(math.pi)
    assert wrap(-math.pi) == pytest.approx(math.pi)
    assert wrap(2 * math.pi + 0.1) == pytest.approx(0.1)
    assert wrap(-3 * math.pi + 0.2) == pytest.approx(-math.pi + 0.2)


def test_controller_evaluates_wraps_and_saturates():
    law = Polynomial([[0, 0, 1], [1, 0, 0], [0, 2, 0]], [1.0, -1.0, 0.5])  # psi_e - v + r^2/2
    controller = NHSFController(law, limit_rad=0.3, yaw_index=2)
    x = np.array([0.01, 0.2, 0.1])
    assert controller(0.0, x) == pytest.approx(0.1 - 0.01 + 0.02)
    assert controller(0.0, x + [0, 0, 2 * math.pi]) == pytest.approx(controller(0.0, x))
    assert controller(0.0, [0.0, 0.0, 3.0]) == pytest.approx(0.3)
    assert controller(0.0, [0.0, 0.0, -3.0]) == pytest.approx(-0.3)
    unwrapped = NHSFController(law, limit_rad=10.0, yaw_index=None)
    assert unwrapped(0.0, [0.0, 0.0, 4.0]) == pytest.approx(4.0)
    controller.reset()
    assert x[2] == 0.1  # the caller's state is not modified


def test_controller_rejects_bad_limit():
    law = Polynomial([[1]], [1.0])
    with pytest.raises(SynthesisError, match="limit_rad"):
        NHSFController(law, 0.0, yaw_index=None)


def test_order_one_law_is_the_linear_state_feedback(params):
    """Same call signature and value as LinearStateFeedback with K = -linear_gain."""
    nhsf = steering_controller(params, order=1, cache=False)
    linear = LinearStateFeedback(-nhsf.synthesis.linear_gain, LIMIT)
    rng = np.random.default_rng(1)
    for x in rng.uniform(-0.3, 0.3, size=(20, 3)):
        assert nhsf(0.0, x) == pytest.approx(linear(0.0, x), abs=1e-12)


def test_synthesis_attributes(params):
    s = steering_controller(params, cache=False).synthesis
    assert s.theta.shape == (3, 3) and s.order == 2 and s.gamma == 1.0
    assert 0 < s.gamma_min < 1
    assert len(s.terms) == 2 and s.terms[0].degree == 2 and s.terms[1].degree == 3
    assert s.hji_residual < 1e-3
    assert np.max(s.closed_loop_eigs.real) < 0
    x = np.array([0.05, -0.01, 0.2])
    assert s.u[0].homogeneous(1)(x) == pytest.approx(s.linear_gain @ x)


# ----------------------------------------------------------------------------- cache


def test_cache_miss_then_hit_gives_the_same_law(params, private_cache):
    first = steering_controller(params)
    assert first.synthesis.info["cache"] == "miss"
    assert len(list(private_cache.glob("nhsf_*.json"))) == 1
    second = steering_controller(params)
    assert second.synthesis.info["cache"] == "hit"
    assert second.law == first.law
    np.testing.assert_array_equal(second.synthesis.theta, first.synthesis.theta)
    x = np.array([0.1, 0.02, -0.3])
    assert second(0.0, x) == first(0.0, x)


def test_changed_model_or_setting_resynthesises(params, private_cache):
    base = steering_controller(params)
    changed = steering_controller(params.with_coefficients(C_Ndr=params["C_Ndr"] * 1.1))
    assert changed.synthesis.info["cache"] == "miss"
    assert not np.allclose(changed.synthesis.linear_gain, base.synthesis.linear_gain)
    assert steering_controller(params, order=3).synthesis.info["cache"] == "miss"
    assert steering_controller(params, gamma=0.5).synthesis.info["cache"] == "miss"
    assert len(list(private_cache.glob("nhsf_*.json"))) == 4


def test_changed_synthesis_code_does_not_serve_the_old_cache_entry(
    params, private_cache, tmp_path, monkeypatch
):
    first = steering_controller(params)
    assert steering_controller(params).synthesis.info["cache"] == "hit"
    # the same synthesis code with one line changed, in a temporary copy
    copies = []
    for source in synthesis_cache.SYNTHESIS_SOURCES:
        copy = tmp_path / "src" / source.name
        copy.parent.mkdir(exist_ok=True)
        text = source.read_text(encoding="utf-8")
        if source.name == "hinf_synthesis.py":
            text += "\n# a changed line of the synthesis\n"
        copy.write_text(text, encoding="utf-8")
        copies.append(copy)
    monkeypatch.setattr(synthesis_cache, "SYNTHESIS_SOURCES", tuple(copies))
    again = steering_controller(params)
    assert again.synthesis.info["cache"] == "miss"
    assert again.synthesis.info["key"] != first.synthesis.info["key"]
    assert len(list(private_cache.glob("nhsf_*.json"))) == 2


@pytest.mark.parametrize("garbage", ["{not json", '{"key": "x", "result": {}}', "[]"])
def test_corrupt_cache_file_warns_and_resynthesises(params, private_cache, garbage):
    good = steering_controller(params)
    (path,) = private_cache.glob("nhsf_*.json")
    if garbage.startswith('{"key"'):
        garbage = json.dumps({"key": path.stem[5:], "result": {"theta": 1}})
    path.write_text(garbage)
    with pytest.warns(UserWarning, match="re-synthesising"):
        again = steering_controller(params)
    assert again.synthesis.info["cache"] == "miss"
    assert again.law == good.law
    assert synthesis_cache.load(path.stem[5:]) is not None  # rewritten


def test_bad_inputs_are_refused_before_caching(params, private_cache):
    with pytest.raises(SynthesisError, match="gamma_min"):
        steering_controller(params, gamma=1e-4)
    with pytest.raises(SynthesisError, match="order q"):
        steering_controller(params, order=0)
    with pytest.raises(SynthesisError, match="wsu"):
        steering_controller(params, wsu=0.0)
    assert not list(private_cache.glob("nhsf_*.json"))


# ----------------------------------------------------------------------------- MuJoCo


@pytest.fixture(scope="module")
def sim():
    return Simulator()


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("step_deg", [30.0, -30.0])
def test_yaw_step_settles_without_steady_state_error(params, sim, order, step_deg):
    """30 deg yaw steps at 2 m/s: inside the 2 % band for good, rudder inside +-45 deg."""
    controller = steering_controller(params, order=order, cache=False)
    reference = math.radians(step_deg)
    record = run_steering(controller, lambda t: reference, 50.0, sim=sim)
    error = record["yaw_rad"] - reference
    outside = np.flatnonzero(np.abs(error) > 0.02 * abs(reference))
    settle_s = record["t_s"][outside[-1] + 1]
    assert settle_s < 30.0  # measured about 17-21 s
    assert abs(error[-1]) < 1e-4 * abs(reference)  # no steady-state error
    assert np.max(np.abs(record["rudder_rad"])) <= LIMIT + 1e-9
    assert np.max(np.abs(record["rudder_cmd_rad"])) <= LIMIT + 1e-12


def test_depth_step_settles(params, sim):
    """Diving controller: 5 m depth step at 2 m/s in MuJoCo, x = [w, q, theta, z - z_d]."""
    controller = diving_controller(params, order=2, cache=False)
    trim = trim_thrust_n(params, 2.0)
    hold = SpeedHold(2.0, trim)
    state = sim.reset(nu=(2.0, 0, 0, 0, 0, 0), thrust_n=trim)
    depth_d, depth, stern = 5.0, [], []
    for _ in range(300):  # 30 s
        x = [state.nu[2], state.nu[4], state.euler_rad[1], state.position_ned_m[2] - depth_d]
        command = controller(state.time_s, np.array(x))
        sim.set_command(0.0, command, hold(state.time_s, state.nu[0]))
        sim.step()
        state = sim.state()
        depth.append(state.depth_m)
        stern.append(state.stern_rad)
    error = np.array(depth) - depth_d
    outside = np.flatnonzero(np.abs(error) > 0.02 * depth_d)
    assert (outside[-1] + 1) * sim.control_period_s < 20.0  # measured about 11 s
    assert abs(error[-1]) < 1e-3
    assert np.max(np.abs(stern)) <= LIMIT + 1e-9
    assert abs(state.euler_rad[1]) < 1e-3  # level again


def test_unwritable_cache_warns_and_still_synthesises(params, tmp_path, monkeypatch):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("a file where the cache directory should be")
    monkeypatch.setenv("AUVSIM_CACHE_DIR", str(blocker))
    with pytest.warns(UserWarning, match="synthesis cache not written"):
        law = steering_controller(params, order=1, wsu=3.0)
    assert law.synthesis.linear_gain[2] == pytest.approx(1 / 3.0, rel=1e-4)  # x3 gain ~1/W_su
