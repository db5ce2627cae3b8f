"""`auvsim reproduce`: the report's numbers are the measured ones, files are written."""

from __future__ import annotations

import re

import numpy as np
import pytest

from auvsim.cli.main import main
from auvsim.cli.reproduce import EXPERIMENT_NAMES
from auvsim.errors import ConfigError
from auvsim.experiments import analysis
from auvsim.experiments.reproduce import EXPERIMENTS, PAPER_THETA, reproduce
from telemetry.record import RunRecord


def _rows(report: str) -> dict[tuple[str, str], list[str]]:
    """``{(section, quantity): [paper, ours, note]}`` of a rendered report."""
    out, section = {}, ""
    for line in report.splitlines():
        if line.startswith("## "):
            section = line[3:]
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        if line.startswith("| ") and len(cells) == 4 and cells[0] != "quantity":
            out[(section, cells[0])] = cells[1:]
    return out


def test_cli_choices_are_the_experiments():
    assert EXPERIMENT_NAMES == tuple(EXPERIMENTS)


def test_synthesis_rows_hold_the_paper_and_our_theta(tmp_path):
    report = reproduce(tmp_path, only=("synthesis",), rerun=False).read_text()
    rows = _rows(report)
    for i, j in ((0, 0), (0, 1), (1, 2), (2, 2)):
        paper, ours, note = rows[("Synthesis (W_su = 1, γ = 1)", f"Θ_s[{i + 1},{j + 1}]")]
        assert float(paper) == PAPER_THETA[i, j]
        assert abs(float(re.match(r"([+-][\d.]+) %", note).group(1))) < 0.1  # DESIGN §4
        assert float(ours) == pytest.approx(PAPER_THETA[i, j], rel=1e-3)
    assert ("Synthesis (W_su = 1, γ = 1)", "u[2] coefficient of x3²") in rows


def test_robustness_report_matches_its_saved_records(tmp_path, capsys):
    assert main(["reproduce", "--only", "robustness", "--out", str(tmp_path)]) == 0
    assert "report:" in capsys.readouterr().out
    rows = _rows((tmp_path / "report.md").read_text())
    for case, name, paper_mse in (
        ("I", "robust_case1", "0.0038"),
        ("II", "robust_case2", "0.0129"),
    ):
        record = RunRecord.load(tmp_path / "runs" / f"{name}.npz")
        assert record.metadata["outcome"] == "completed"
        assert record["t_s"][-1] == pytest.approx(600.0)
        paper, ours, _ = rows[(f"Robustness case {case} (Fig. 12)", "yaw MSE [rad²]")]
        mse = analysis.yaw_mse(record["yaw_rad"], record["yaw_desired_rad"])
        assert paper == paper_mse and float(ours) == pytest.approx(mse, rel=1e-3)
        assert (tmp_path / "rrd" / f"{name}.rrd").stat().st_size > 10_000
    for figure in ("fig11_noise.png", "fig12_robustness.png"):
        png = (tmp_path / figure).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    # case II's measurement noise has the paper's skewness (0.5) in the saved run
    w2 = record["w2"]
    skew = np.mean((w2 - w2.mean()) ** 3) / w2.std() ** 3
    assert skew == pytest.approx(0.5, abs=0.25)


def test_unknown_experiment_names_the_valid_ones(tmp_path):
    with pytest.raises(ConfigError, match="synthesis, steering"):
        reproduce(tmp_path, only=("bogus",))
