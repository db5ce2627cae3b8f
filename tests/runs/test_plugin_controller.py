"""A user's controller plugged in by import path (``[controller] kind = "python"``,
``auvsim run --controller MODULE:FUNCTION``): the README's PID steers the MuJoCo vehicle
from a folder outside the package, and every bad reference is one clear error."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auvsim.cli.main import main
from auvsim.errors import ConfigError
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs.compose import run_scenario
from auvsim.runs.controller_factory import (
    controllers_for,
    load_factory,
    scenario_controllers,
    with_controller_factory,
)
from auvsim.scenarios.scenario import load_scenario, parse_scenario
from controllers.angles import wrap_angle
from controllers.base import Controller
from telemetry.record import RunRecord

README = Path(__file__).resolve().parents[2] / "README.md"
#: The README's PID gains (make_pid): kp, ki [1/s], kd [s] on the yaw error and yaw rate.
KP, KI, KD = 1.0, 0.02, 2.0


def readme_pid() -> str:
    """The README's ``my_pid.py`` code block, verbatim."""
    blocks = re.findall(r"```python\n(# my_pid\.py.*?)```", README.read_text(), re.S)
    assert len(blocks) == 1, "README: expected one ```python block starting '# my_pid.py'"
    return blocks[0]


def pid_rudder(record: RunRecord, period_s: float, limit_rad: float) -> np.ndarray:
    """The PID formula of the README applied to the recorded rows, written independently:
    e_k = wrap(psi_m,k - psi_d,k), I_k = T sum_{j<=k} e_j, rudder_k = sat(kp e_k + ki I_k +
    kd r_k)."""
    error = np.array(
        [wrap_angle(m - d) for m, d in zip(record["yaw_measured_rad"], record["yaw_desired_rad"])]
    )
    integral = np.cumsum(error * period_s)
    return np.clip(KP * error + KI * integral + KD * record["r_rad_s"], -limit_rad, limit_rad)


def user_module(folder: Path, name: str, source: str, monkeypatch) -> str:
    """Write ``name.py`` into ``folder`` and put ``folder`` on sys.path (for this test)."""
    (folder / f"{name}.py").write_text(source)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.delitem(sys.modules, name, raising=False)
    return name


def python_scenario(tmp_path: Path, factory: str, extra: str = "") -> Path:
    path = tmp_path / "mine.toml"
    path.write_text(
        f'[run]\nduration_s = 30.0\n[controller]\nkind = "python"\nfactory = "{factory}"\n' + extra
    )
    return path


def test_readme_pid_is_at_most_twenty_lines_of_code():
    code = readme_pid()
    assert len([line for line in code.splitlines() if line.strip()]) <= 20
    assert "import auvsim" not in code and "from auvsim" not in code  # controllers/ only


@pytest.mark.slow
def test_readme_pid_steers_through_auvsim_run_from_outside_the_package(tmp_path):
    laws, work = tmp_path / "laws", tmp_path / "work"
    laws.mkdir()
    work.mkdir()
    (laws / "my_pid.py").write_text(readme_pid())
    env = {**os.environ, "PYTHONPATH": str(laws)}
    command = [sys.executable, "-m", "auvsim", "run", "steering", "--duration", "120",
               "--controller", "my_pid:make_pid", "--out", str(work / "out")]  # fmt: skip
    done = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    record = RunRecord.load(work / "out" / "steering.npz")
    assert record.metadata["controller"] == "python"
    assert record.metadata["outcome"] == "completed" and len(record) == 1201
    scenario = load_scenario("steering")
    # The recorded rudder command is the PID of the recorded state, row by row (with the
    # shipped scenario's measurement noise in psi_m): the user's law, and only it, steered.
    expected = pid_rudder(record, scenario.run.control_period_s, scenario.controller.fin_limit_rad)
    np.testing.assert_allclose(record["rudder_cmd_rad"], expected, rtol=0, atol=1e-12)
    # It steered: from 30° off at t = 0 to within 1° of psi_d = 30° over the last minute
    # (measured: max 0.52° over 60-120 s; the same law without kd r: 15.8°).
    error = np.degrees(record["yaw_rad"] - record["yaw_desired_rad"])
    assert abs(error[0]) == pytest.approx(30.0)
    assert np.abs(error[record["t_s"] >= 60.0]).max() < 1.0


def test_toml_kind_python_runs_the_factory_with_params_and_scenario(tmp_path, monkeypatch):
    name = user_module(tmp_path, "pid_toml", readme_pid() + (
        "\n\nSEEN = []\n\n\ndef recording_factory(params, scenario):\n"
        "    SEEN.append((params, scenario))\n    return make_pid(params, scenario)\n"
    ), monkeypatch)  # fmt: skip
    path = python_scenario(tmp_path, f"{name}:recording_factory", "fin_limit_deg = 10.0\n")
    scenario = load_scenario(path)
    assert scenario.controller.kind == "python"
    vehicle = load_vehicle()
    record = run_scenario(scenario, vehicle=vehicle)
    module = sys.modules[name]
    (params, seen), = module.SEEN  # fmt: skip
    assert params is not None and params.coefficients == vehicle.params.coefficients
    assert seen is scenario
    limit = math.radians(10.0)
    expected = pid_rudder(record, scenario.run.control_period_s, limit)
    np.testing.assert_allclose(record["rudder_cmd_rad"], expected, rtol=0, atol=1e-12)
    assert np.abs(record["rudder_cmd_rad"]).max() == pytest.approx(limit)  # 30° step saturates


def test_the_factory_may_return_steering_and_depth(tmp_path, monkeypatch):
    name = user_module(tmp_path, "pair_laws", readme_pid() + (
        "\n\ndef pair(params, scenario):\n"
        "    return make_pid(params, scenario), make_pid(params, scenario)\n"
        "\n\ndef steering_only(params, scenario):\n    return make_pid(params, scenario)\n"
    ), monkeypatch)  # fmt: skip
    helix = load_scenario("path_helix")  # leaves depth 0: needs a depth law
    steering, depth = scenario_controllers(with_controller_factory(helix, f"{name}:pair"), None)
    assert isinstance(steering, Controller) and isinstance(depth, Controller)
    assert steering is not depth
    with pytest.raises(ConfigError, match=r"--controller = 'pair_laws:steering_only'.*depth"):
        scenario_controllers(with_controller_factory(helix, f"{name}:steering_only"), None)
    # A yaw-schedule scenario has no depth reference: a returned depth law is not used.
    flat = with_controller_factory(load_scenario("steering"), f"{name}:pair")
    assert scenario_controllers(flat, None)[1] is None


# ---------------------------------------------------------------------------------------
# bad references: one error each, naming the key (TOML) or the option (command line)


def test_reference_without_colon_names_the_key_and_the_option(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"mine\.toml: \[controller\] factory = 'my_pid\.make"):
        load_scenario(python_scenario(tmp_path, "my_pid.make_pid"))
    assert main(["run", "steering", "--controller", "my_pid.make_pid", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--controller = 'my_pid.make_pid': no ':'" in err and "package.module:function" in err
    assert "Traceback" not in err
    for bad in (":make", "my_pid:", "my-pid:make", "my_pid:make pid"):
        with pytest.raises(ConfigError, match="is not a dotted Python name"):
            load_factory(bad, "--controller")


def test_module_not_found_names_it_and_the_search_path(tmp_path, capsys):
    scenario = load_scenario(python_scenario(tmp_path, "no_such_laws.pid:make"))
    with pytest.raises(ConfigError) as caught:
        scenario_controllers(scenario, None)
    message = str(caught.value)
    assert "mine.toml: [controller] factory = 'no_such_laws.pid:make'" in message
    assert "no module named 'no_such_laws'" in message and "PYTHONPATH" in message
    assert (
        main(["run", "steering", "--controller", "no_such_laws:make", "--out", str(tmp_path)]) == 2
    )
    assert "--controller = 'no_such_laws:make': no module named" in capsys.readouterr().err


def test_a_missing_import_inside_the_user_module_is_named_as_such(tmp_path, monkeypatch):
    name = user_module(tmp_path, "needs_dep", "import not_installed_dep_xyz\n", monkeypatch)
    with pytest.raises(ConfigError, match="imports 'not_installed_dep_xyz', which cannot be found"):
        load_factory(f"{name}:make", "--controller")


def test_missing_attribute_suggests_the_nearest(tmp_path, monkeypatch, capsys):
    name = user_module(tmp_path, "pid_attr", readme_pid(), monkeypatch)
    with pytest.raises(ConfigError) as caught:
        scenario_controllers(load_scenario(python_scenario(tmp_path, f"{name}:make_pdi")), None)
    message = str(caught.value)
    assert "[controller] factory = 'pid_attr:make_pdi'" in message
    assert "has no attribute 'make_pdi'; did you mean 'make_pid'?" in message
    assert str(tmp_path / "pid_attr.py") in message
    with pytest.raises(ConfigError, match="'pid_attr:YawPID' .* has no attribute 'build'"):
        load_factory(f"{name}:YawPID.build", "--controller")


def test_attribute_that_is_not_callable(tmp_path, monkeypatch, capsys):
    name = user_module(tmp_path, "pid_gain", "GAIN = 2.0\n", monkeypatch)
    assert main(["run", "steering", "--controller", f"{name}:GAIN", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--controller = 'pid_gain:GAIN': 'GAIN' is a float, not callable" in err
    assert "factory(params, scenario) -> Controller" in err


@pytest.mark.parametrize(
    ("returned", "complaint"),
    [
        ("3.0", "steering law is a float"),
        ("lambda t_s, x: 0.0", "steering law is a function"),  # callable, but no reset()
        ("(make_pid(params, scenario),) * 3", "returned 3 items"),
        ("(make_pid(params, scenario), 'depth')", "depth law is a str"),
        ("None", "returned no steering law"),
    ],
)
def test_factory_returning_something_else_than_a_controller(
    tmp_path, monkeypatch, returned, complaint
):
    name = user_module(tmp_path, f"bad_{tmp_path.name}", readme_pid() + (
        f"\n\ndef factory(params, scenario):\n    return {returned}\n"
    ), monkeypatch)  # fmt: skip
    scenario = load_scenario(python_scenario(tmp_path, f"{name}:factory"))
    with pytest.raises(ConfigError) as caught:
        scenario_controllers(scenario, None)
    message = str(caught.value)
    assert f"mine.toml: [controller] factory = '{name}:factory'" in message
    assert complaint in message and "controllers.base" in message


def test_factory_key_and_kind_must_agree():
    with pytest.raises(ConfigError, match=r"\[controller\] factory: required for kind 'python'"):
        parse_scenario('[controller]\nkind = "python"\n', source="a.toml")
    with pytest.raises(ConfigError, match=r"factory: only for kind 'python'.*'nhsf'"):
        parse_scenario('[controller]\nfactory = "m:f"\n', source="a.toml")
    with pytest.raises(ConfigError, match=r"factory = 3: expected 'package.module:function'"):
        parse_scenario('[controller]\nkind = "python"\nfactory = 3\n', source="a.toml")


def test_controllers_for_a_python_kind_needs_the_scenario():
    scenario = with_controller_factory(load_scenario("steering"), "controllers.base:saturate")
    with pytest.raises(ConfigError, match="needs the scenario"):
        controllers_for(scenario.controller, None, 2.0, follows_path=False, depth=False)
