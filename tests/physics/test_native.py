"""The compiled hydrodynamics callback equals the Python one; backend selection."""

from __future__ import annotations

import numpy as np
import pytest

from auvsim.errors import ConfigError
from auvsim.physics import hydrodynamics, native_hydro
from auvsim.physics.simulator import Simulator


def test_native_solver_wrench_equals_python_on_random_states():
    sim = Simulator(backend="native")
    sim._native.activate([0.0] * 6)
    params = sim.params
    rng = np.random.default_rng(7)
    for _ in range(200):
        nu = rng.normal(0, [2, 0.5, 0.5, 0.3, 0.3, 0.3]).tolist()
        angles = rng.uniform(-1, 1, 3)
        down = sim_down_axis(angles)
        rudder, stern = rng.uniform(-0.8, 0.8, 2).tolist()
        thrust = float(rng.uniform(-500, 1500))
        current = rng.normal(0, 0.3, 3).tolist()
        external = rng.normal(0, 100, 6).tolist()
        expected = hydrodynamics.solver_wrench_from_state(
            params, nu, down, rudder, stern, thrust, current, external
        )
        actual = native_hydro.solver_wrench(nu, down, rudder, stern, thrust, current, external)
        np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-9)


def sim_down_axis(angles):
    from tests.oracles import fossen_rotation

    return fossen_rotation(*angles)[2].tolist()


def test_native_and_python_simulators_agree_with_disturbance_and_current():
    finals = []
    for backend in ("native", "python"):
        sim = Simulator(backend=backend, current_ned_m_s=(0.3, -0.2, 0.05))
        sim.reset(nu=(2, 0, 0, 0, 0, 0), thrust_n=400)
        sim.set_command(0.2, -0.1, 500)
        sim.set_external_wrench([10, 50, -20, 5, -10, 30])
        sim.step(300)
        state = sim.state()
        finals.append(np.concatenate([state.position_ned_m, state.euler_rad, state.nu]))
    np.testing.assert_allclose(finals[0], finals[1], rtol=1e-9, atol=1e-10)


def test_unknown_backend_is_refused():
    with pytest.raises(ConfigError, match=r"backend = 'fortran'.*'auto', 'native' or 'python'"):
        Simulator(backend="fortran")


def test_missing_compiler_falls_back_with_a_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("AUVSIM_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    native_hydro.load_library.cache_clear()
    try:
        with pytest.raises(native_hydro.NativeUnavailable):
            Simulator(backend="native")
        with pytest.warns(UserWarning, match="native hydrodynamics unavailable"):
            sim = Simulator(backend="auto")
        assert sim.backend == "python"
    finally:
        native_hydro.load_library.cache_clear()
