"""auvsim installs like a package: a wheel built from the tree, installed into a fresh
virtual environment, runs ``auvsim run steering`` from an unrelated directory, with every
data file (model, scenarios, campaign specs, C source, autopilot files) found through
:mod:`importlib.resources` and nothing written into the installed package.

The wheel is built by pip (``pip wheel --no-deps``, PEP 517 with build isolation: pip
fetches setuptools from its cache or PyPI). The new environment gets auvsim only from the
wheel; its dependencies come from this test's own environment (its site-packages folders
appended through a ``.pth`` file), so that they need no download.
"""

from __future__ import annotations

import os
import re
import shutil
import site
import subprocess
import sys
import sysconfig
import zipfile
from importlib import resources
from pathlib import Path

import pytest

from auvsim.physics import native_hydro
from auvsim.physics.vehicle import DEFAULT_MODEL, MODEL_DIR
from telemetry.record import RunRecord

REPO = Path(__file__).resolve().parents[1]
#: What a build needs from the tree (a new top-level input must be added here).
BUILD_INPUTS = ("pyproject.toml", "setup.py", "README.md", "model", "auvsim", "controllers",
                "telemetry")  # fmt: skip
PACKAGES = ("auvsim", "controllers", "telemetry")


def _no_caches(folder, names):
    return [n for n in names if n == "__pycache__" or n.endswith((".pyc", ".egg-info"))]


def _tree_files() -> set[str]:
    """Every file of the packages, as its path inside the wheel (model/ -> auvsim/model/)."""
    files = set()
    for top in (*PACKAGES, "model"):
        for path in (REPO / top).rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                relative = path.relative_to(REPO).as_posix()
                files.add("auvsim/" + relative if top == "model" else relative)
    return files


def _run(command, **kwargs) -> subprocess.CompletedProcess:
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, **kwargs)
    assert done.returncode == 0, f"{command}\nstdout:\n{done.stdout}\nstderr:\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built by pip from a copy of the build inputs (the tree stays clean)."""
    root = tmp_path_factory.mktemp("wheel-build")
    source = root / "src"
    source.mkdir()
    for name in BUILD_INPUTS:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, source / name, ignore=_no_caches)
        else:
            shutil.copy2(REPO / name, source / name)
    env = {**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "--wheel-dir",
          str(root / "dist"), str(source)], env=env)  # fmt: skip
    (built,) = (root / "dist").glob("auvsim-*.whl")
    return built


def test_model_and_native_source_are_found_through_importlib_resources():
    assert MODEL_DIR == resources.files("auvsim.model")
    assert DEFAULT_MODEL.is_file() and DEFAULT_MODEL.name == "infante.xml"
    assert (MODEL_DIR / "scene.xml").is_file()
    assert native_hydro.SOURCE == resources.files("auvsim.physics") / "native" / "hydro.c"
    assert native_hydro.SOURCE.is_file()


def test_no_module_finds_files_relative_to_the_repository():
    """``Path(__file__).parents[k]`` reaches outside the package: it works only in a source
    tree. Data files are package data (importlib.resources)."""
    offenders = [
        f"{path.relative_to(REPO)}:{n}"
        for top in PACKAGES
        for path in (REPO / top).rglob("*.py")
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if re.search(r"parents\[\d+\]|parent\.parent", line)
    ]
    assert offenders == []


def test_an_unwritable_cache_is_reported_not_written_beside_the_package(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("AUVSIM_CACHE_DIR", str(blocker / "cache"))  # unwritable, even as root
    native_hydro.load_library.cache_clear()
    try:
        with pytest.raises(native_hydro.NativeUnavailable, match="AUVSIM_CACHE_DIR"):
            native_hydro.load_library()
    finally:
        native_hydro.load_library.cache_clear()


@pytest.mark.slow
def test_wheel_carries_every_package_file_and_the_model(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = sorted(_tree_files() - names)
    assert missing == [], f"not in {wheel.name}: {missing}"
    for data in ("auvsim/model/infante.xml", "auvsim/model/scene.xml", "auvsim/model/README.md",
                 "auvsim/physics/native/hydro.c", "auvsim/scenarios/steering.toml",
                 "auvsim/scenarios/campaigns/robustness.toml",
                 "auvsim/scenarios/autopilot/px4_infante.toml",
                 "telemetry/autopilots/px4/22001_auvsim_infante",
                 "telemetry/autopilots/ardusub/infante.parm"):  # fmt: skip
        assert data in names
    assert not any(n.startswith(("tests/", "model/")) for n in names)


@pytest.mark.slow
def test_installed_wheel_runs_steering_from_any_directory(wheel, tmp_path):
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)])
    python = venv / "bin" / "python"
    purelib = Path(
        _run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"])
        .stdout.strip()
    )  # fmt: skip
    # The dependencies: this environment's own site-packages, after the venv's (a .pth line
    # is appended to sys.path; the .pth files in those folders, e.g. an editable auvsim's
    # finder, are not run).
    outer = [
        p for p in (*site.getsitepackages(), sysconfig.get_path("purelib")) if Path(p).is_dir()
    ]
    (purelib / "zz_test_dependencies.pth").write_text("\n".join(dict.fromkeys(outer)) + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AUVSIM_CACHE_DIR")}
    env.update(HOME=str(tmp_path / "home"), PIP_DISABLE_PIP_VERSION_CHECK="1")
    _run([str(python), "-m", "pip", "install", "-q", "--no-deps", str(wheel)], env=env)
    installed = sorted(p for p in purelib.rglob("*") if "__pycache__" not in p.parts)

    work = tmp_path / "somewhere" / "else"
    work.mkdir(parents=True)
    probe = (
        "import auvsim, tomllib; from importlib import resources; "
        "from auvsim.physics.vehicle import DEFAULT_MODEL; "
        "from auvsim.physics.native_hydro import SOURCE; "
        "print(auvsim.__file__); print(DEFAULT_MODEL); print(SOURCE); "
        "tomllib.loads((resources.files('auvsim.scenarios') / 'campaigns' / "
        "'robustness.toml').read_text()); "
        "print(all((resources.files('telemetry.autopilots') / p).is_file() for p in "
        "('px4/22001_auvsim_infante', 'ardusub/infante.parm')))"
    )
    lines = _run([str(python), "-c", probe], cwd=work, env=env).stdout.split()
    package_file, model, c_source, autopilot_files = lines
    for path in (package_file, model, c_source):
        assert Path(path).is_relative_to(purelib), path  # the wheel's copy, not the tree
    assert autopilot_files == "True"

    listed = _run([str(venv / "bin" / "auvsim"), "run", "--list"], cwd=work, env=env).stdout
    assert {"steering", "path_circle", "robust_case1"} <= set(listed.split())
    done = _run([str(venv / "bin" / "auvsim"), "run", "steering", "--duration", "5"],
                cwd=work, env=env)  # fmt: skip
    assert "steering: 51 samples over 5.0 s simulated" in done.stdout
    record = RunRecord.load(work / "runs" / "steering.npz")
    assert len(record) == 51  # t = 0, 0.1, ..., 5.0 s (control period 0.1 s)
    assert record["t_s"][-1] == pytest.approx(5.0) and record.metadata["outcome"] == "completed"
    assert record.metadata["controller"] == "nhsf"
    # The C source was compiled into the user's cache, and the package was left as installed.
    cache = tmp_path / "home" / ".cache" / "auvsim"
    assert list(cache.glob("libauvsim_hydro_*.so")), sorted(cache.rglob("*"))
    assert "native hydrodynamics unavailable" not in done.stderr
    assert sorted(p for p in purelib.rglob("*") if "__pycache__" not in p.parts) == installed
    # gymnasium.make from the wheel, on a scenario shipped for the environments
    made = (
        "import gymnasium, auvsim.envs; env = gymnasium.make('auvsim/Depth-v0', "
        "episode_s=1.0); print(env.reset(seed=0)[0].shape, env.unwrapped.scenario.source)"
    )
    shape, source = _run([str(python), "-c", made], cwd=work, env=env).stdout.split()
    assert shape == "(4,)" and Path(source).is_relative_to(purelib)
