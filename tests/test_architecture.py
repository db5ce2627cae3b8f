"""The dependency direction of DESIGN.md §1: controllers/ and telemetry/ import nothing
from auvsim/ (auvsim composes them, never the other way round)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names = set()
    for node in ast.walk(tree):  # also the lazy imports inside functions
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize("package", ["controllers", "telemetry"])
def test_library_packages_do_not_import_auvsim(package):
    offenders = {
        f"{path.relative_to(ROOT)}: {name}"
        for path in sorted((ROOT / package).glob("*.py"))
        for name in _imported_modules(path)
        if name == "auvsim" or name.startswith("auvsim.")
    }
    assert not offenders, f"{package}/ must not import auvsim: {sorted(offenders)}"


def test_the_check_sees_a_violation(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from auvsim.physics.frames import wrap_angle\n")
    assert "auvsim.physics.frames" in _imported_modules(bad)
