"""The dependency direction of docs/design.md §1, checked on the sources (lazy imports too).

controllers/ and telemetry/ import nothing from auvsim/; inside auvsim/ each sub-package
imports only those below it: physics < scenarios < runs < envs < experiments < cli (bench
may use all but cli). One rotation library: no hand-written rotation, quaternion, Euler or
angle-wrap helper outside the one angle wrap (controllers.angles) and the free-joint
conversions (auvsim/physics/frames.py).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: Sub-packages of auvsim/, lowest first, and what each may not import.
FORBIDDEN = {
    "physics": ("scenarios", "runs", "envs", "experiments", "cli", "bench"),
    "scenarios": ("runs", "envs", "experiments", "cli", "bench"),
    "runs": ("envs", "experiments", "cli", "bench"),
    "envs": ("experiments", "cli", "bench"),
    "experiments": ("cli", "bench"),
    "bench": ("cli",),
}
#: The only places allowed to define rotation/angle helpers; ``telemetry/attitude.py`` holds
#: the attitude of a state row for the sinks and the lockstep bridges (telemetry imports
#: nothing from auvsim), scipy's ``from_euler`` / ``as_matrix`` redone in Python floats and
#: checked bit for bit against scipy (``tests/telemetry/test_lockstep_fast_paths.py``).
ROTATION_HOMES = {"controllers/angles.py", "auvsim/physics/frames.py", "telemetry/attitude.py"}
ROTATION_NAME = re.compile(r"(rotation|quat|euler|wrap|angle_diff)", re.IGNORECASE)


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names = set()
    for node in ast.walk(tree):  # also the lazy imports inside functions
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _sources(folder: str):
    return sorted((ROOT / folder).rglob("*.py"))


@pytest.mark.parametrize("package", ["controllers", "telemetry"])
def test_library_packages_do_not_import_auvsim(package):
    offenders = {
        f"{path.relative_to(ROOT)}: {name}"
        for path in _sources(package)
        for name in _imported_modules(path)
        if name == "auvsim" or name.startswith("auvsim.")
    }
    assert not offenders, f"{package}/ must not import auvsim: {sorted(offenders)}"


@pytest.mark.parametrize("sub", sorted(FORBIDDEN))
def test_auvsim_subpackages_import_only_downwards(sub):
    banned = tuple(f"auvsim.{name}" for name in FORBIDDEN[sub])
    offenders = {
        f"{path.relative_to(ROOT)}: {name}"
        for path in _sources(f"auvsim/{sub}")
        for name in _imported_modules(path)
        if name.startswith(banned)
    }
    assert not offenders, f"auvsim/{sub} imports upwards: {sorted(offenders)}"


def test_auvsim_is_only_subpackages():
    loose = sorted(
        p.name for p in (ROOT / "auvsim").glob("*.py")
        if p.name not in ("__init__.py", "__main__.py", "errors.py")
    )  # fmt: skip
    assert not loose, f"auvsim/ modules outside a sub-package: {loose}"


def test_no_rotation_helper_outside_its_home():
    offenders = []
    for package in ("auvsim", "controllers", "telemetry"):
        for path in _sources(package):
            rel = path.relative_to(ROOT).as_posix()
            if rel in ROTATION_HOMES:
                continue
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if (
                    isinstance(node, ast.FunctionDef)
                    and ROTATION_NAME.search(node.name)
                    and not node.name.endswith(
                        "_fields"
                    )  # a message named so, e.g. HIL_STATE_QUATERNION
                ):
                    offenders.append(f"{rel}: {node.name}")
    assert not offenders, f"use scipy.spatial.transform.Rotation instead: {offenders}"


def test_the_checks_see_a_violation(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from auvsim.experiments import reproduce\n")
    assert "auvsim.experiments" in _imported_modules(bad)
    assert ROTATION_NAME.search("quat_multiply") and ROTATION_NAME.search("wrap_pi")


#: Where MuJoCo is stepped: the physics adapters, the one stepping core of a single vehicle,
#: its vectorised twin (the fleet) and the benchmarks (which time bare ``mj_step`` on purpose).
STEPPING_HOMES = ("auvsim/physics/", "auvsim/runs/core.py", "auvsim/runs/fleet.py", "auvsim/bench/")


def _stepping_calls(path: Path, root: Path = ROOT) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
            continue
        receiver = ast.unparse(node.func.value)
        if node.func.attr in ("mj_step", "mj_step1", "mj_step2", "rollout") or (
            node.func.attr == "step" and re.search(r"sim|fleet", receiver, re.IGNORECASE)
        ):
            found.append(f"{path.relative_to(root)}:{node.lineno}: {receiver}.{node.func.attr}")
    return found


def test_one_place_steps_a_single_vehicle():
    offenders = [
        call
        for folder in ("auvsim", "controllers", "telemetry")
        for path in _sources(folder)
        if not str(path.relative_to(ROOT)).startswith(STEPPING_HOMES)
        for call in _stepping_calls(path)
    ]
    assert not offenders, f"MuJoCo stepped outside auvsim/runs/core.py: {offenders}"


def test_stepping_check_sees_a_stepping_call(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("def f(self):\n    self.sim.step(4)\n    mujoco.mj_step(m, d)\n")
    assert len(_stepping_calls(probe, tmp_path)) == 2


def test_runs_do_not_speak_mavlink():
    offenders = {
        f"{path.relative_to(ROOT)}: {name}"
        for path in _sources("auvsim/runs")
        for name in _imported_modules(path)
        if name.split(".")[0] == "pymavlink"
    }
    assert not offenders, f"auvsim/runs/ must leave MAVLink to telemetry/: {sorted(offenders)}"


#: The only homes of socket code (issue 16): the MAVLink wire layer, and the ArduPilot JSON
#: backend's own UDP socket (its protocol is not MAVLink).
SOCKET_HOMES = ("telemetry/mavlink/", "telemetry/autopilots/ardupilot_json.py")
#: Imports that are socket code: the socket modules, and pymavlink's own connections.
SOCKET_MODULES = ("socket", "socketserver", "selectors", "asyncio", "pymavlink.mavutil")


def _socket_imports(path: Path) -> set[str]:
    names = _imported_modules(path)
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):  # ``from pymavlink import mavutil``
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return {n for n in names if any(n == m or n.startswith(f"{m}.") for m in SOCKET_MODULES)}


def test_no_socket_code_outside_the_wire_layer(tmp_path):
    offenders = {
        f"{path.relative_to(ROOT).as_posix()}: {name}"
        for package in ("auvsim", "controllers", "telemetry")
        for path in _sources(package)
        if not path.relative_to(ROOT).as_posix().startswith(SOCKET_HOMES)
        for name in _socket_imports(path)
    }
    assert not offenders, f"socket code belongs in telemetry/mavlink/: {sorted(offenders)}"
    # the check sees a violation, lazy or not, and the homes hold the sockets
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    import socket\n    from pymavlink import mavutil\n")
    assert _socket_imports(bad) == {"socket", "pymavlink.mavutil"}
    assert "socket" in _socket_imports(ROOT / "telemetry/mavlink/transport.py")
