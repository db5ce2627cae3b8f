"""``auvsim synth``: the JSON object's keys and values, the readable summary, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvsim.cli.main import main


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AUVSIM_CACHE_DIR", str(tmp_path / "cache"))


KEYS = {"theta", "u", "w", "gamma", "gamma_min", "order", "hji_residual", "closed_loop_eigs"}


def run_json(capsys, *args):
    assert main(["synth", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_steering_paper_case(capsys):
    data = run_json(capsys)
    assert KEYS <= set(data)
    assert data["state"] == ["v", "r", "psi_e"] and data["order"] == 2 and data["gamma"] == 1.0
    np.testing.assert_allclose(data["theta"][0], [3.9818, -2.7643, 0.2115], rtol=1e-3)
    u = {tuple(t["exponents"]): t["coef"] for t in data["u"]}
    assert u[(1, 0, 0)] == pytest.approx(-1.35, rel=0.01)  # paper eq. 29a
    assert u[(2, 0, 0)] == pytest.approx(0.736, rel=0.01)  # paper eq. 31a
    assert len(data["w"]) == 1
    w = {tuple(t["exponents"]): t["coef"] for t in data["w"][0]}
    assert w[(0, 1, 0)] == pytest.approx(8.21e-4, rel=0.01)  # paper eq. 29b
    assert 0 < data["gamma_min"] < 1
    eigs = np.array(data["closed_loop_eigs"])
    assert eigs.shape == (3, 2) and np.all(eigs[:, 0] < 0)


def test_json_options_reach_the_synthesis(capsys):
    data = run_json(capsys, "--wsu", "2", "--order", "1", "--speed", "2")
    u = {tuple(t["exponents"]): t["coef"] for t in data["u"]}
    assert u[(0, 0, 1)] == pytest.approx(0.5, rel=1e-4)  # docs/design.md §4: W_su = 2
    assert all(sum(t["exponents"]) == 1 for t in data["u"])
    diving = run_json(capsys, "--plane", "diving", "--order", "3", "--gamma", "0.5")
    assert diving["state"] == ["w", "q", "theta", "z_e"]
    assert np.array(diving["theta"]).shape == (4, 4)
    assert max(sum(t["exponents"]) for t in diving["u"]) == 3
    assert diving["gamma"] == 0.5


def test_summary_is_readable(capsys):
    assert main(["synth", "--order", "3"]) == 0
    out = capsys.readouterr().out
    assert "Theta" in out and "u(x) =" in out and "gamma_min" in out and "HJI" in out


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--gamma", "1e-4"], "gamma_min ="),
        (["--order", "0"], "order q = 0"),
        (["--wsu", "-1"], "wsu"),
    ],
)
def test_bad_input_is_a_one_line_error(capsys, args, needle):
    assert main(["synth", *args]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1
