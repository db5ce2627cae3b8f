"""`auvsim reproduce`: the report's numbers are the measured ones, files are written."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from auvsim.cli.main import main
from auvsim.cli.reproduce import EXPERIMENT_NAMES
from auvsim.errors import ConfigError
from auvsim.experiments.reproduce import EXPERIMENTS, PAPER_THETA, reproduce
from auvsim.runs import metrics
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
        assert abs(float(re.match(r"([+-][\d.]+) %", note).group(1))) < 0.1  # docs/design.md §4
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
        mse = metrics.yaw_mse(record["yaw_rad"], record["yaw_desired_rad"])
        assert paper == paper_mse and float(ours) == pytest.approx(mse, rel=1e-3)
        assert (tmp_path / "rrd" / f"{name}.rrd").stat().st_size > 10_000
        # rudder activity in steady state, recomputed from the record over the stated windows
        sec = f"Robustness case {case} (Fig. 12)"
        note = rows[(sec, r"rudder, 99th pct. of \|δ_r\| in steady state [deg]")][2]
        windows = [(float(a), float(b)) for a, b in re.findall(r"([\d.]+)–([\d.]+) s", note)]
        assert len(windows) == 3 and all(20 < b - a < 200 for a, b in windows)
        t, d = record["t_s"], np.degrees(record["rudder_rad"])
        # from the settling row to the last row before the next step's (rows 0.1 s apart)
        segs = [d[(t >= a - 0.05) & (t < b - 0.05)] for a, b in windows]
        swept = rows[(sec, "rudder range swept in steady state between steps, ± half "
                      "peak-to-peak [deg]")][1]  # fmt: skip
        assert swept == " / ".join(f"±{np.ptp(g) / 2:.2f}" for g in segs)
        pooled = np.sqrt(sum(np.sum((g - g.mean()) ** 2) for g in segs) / sum(map(len, segs)))
        std = rows[(sec, "rudder standard deviation in steady state [deg]")][1]
        assert float(std) == pytest.approx(pooled, abs=0.01)
    for figure in ("fig11_noise.png", "fig12_robustness.png"):
        png = (tmp_path / figure).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    # case II's measurement noise has the paper's skewness (0.5) in the saved run
    w2 = record["w2_rad"]
    skew = np.mean((w2 - w2.mean()) ** 3) / w2.std() ** 3
    assert skew == pytest.approx(0.5, abs=0.25)


def test_unknown_experiment_names_the_valid_ones(tmp_path):
    with pytest.raises(ConfigError, match="synthesis, steering"):
        reproduce(tmp_path, only=("bogus",))


def test_steering_rows_use_each_runs_own_wsu(tmp_path):
    """max R_a (eq. 32) per W_su from the saved record with that W_su in p (eq. 8)."""
    from auvsim.experiments.reproduce import WSU_SCENARIOS

    rows = _rows(reproduce(tmp_path, only=("steering",), rerun=False).read_text())
    for wsu, name in WSU_SCENARIOS.items():
        rec = RunRecord.load(tmp_path / "runs" / f"{name}.npz")
        t = rec["t_s"]
        e = np.angle(np.exp(1j * (rec["yaw_rad"] - rec["yaw_desired_rad"])))
        p2 = rec["v_m_s"] ** 2 + rec["r_rad_s"] ** 2 + e**2
        w2 = rec["w1_n"] ** 2 + rec["w2_rad"] ** 2

        def running(p2, t=t, w2=w2):
            num = np.concatenate([[0], np.cumsum(np.diff(t) * 0.5 * (p2[1:] + p2[:-1]))])
            den = np.concatenate([[0], np.cumsum(np.diff(t) * 0.5 * (w2[1:] + w2[:-1]))])
            return np.max(num[1:] / den[1:])

        expected = running(p2 + wsu**2 * rec["rudder_rad"] ** 2)
        section = f"Yaw steps, W_su = {wsu:g} (Fig. {6 + list(WSU_SCENARIOS).index(wsu)})"
        ours = float(rows[(section, "max R_a(t) of eq. (32) over the run")][1])
        assert ours == pytest.approx(expected, rel=1e-3), wsu
        if wsu >= 5:  # the rudder term matters: W_su = 1 in p would be visibly off
            assert abs(running(p2 + rec["rudder_rad"] ** 2) / expected - 1) > 0.01


def test_bandwidth_rows_are_those_of_each_wsu_design(tmp_path):
    """docs/design.md §4: −3 dB bandwidths 0.234, 0.163, 0.085, 0.046 rad/s for W_su 1, 2, 5, 10."""
    rows = _rows(reproduce(tmp_path, only=("frequency",), rerun=False).read_text())
    for wsu, golden in ((1, 0.234), (2, 0.163), (5, 0.085), (10, 0.046)):
        key = ("Frequency response (Fig. 10)", f"−3 dB bandwidth ψ_d→ψ, W_su = {wsu} [rad/s]")
        assert float(rows[key][1]) == pytest.approx(golden, abs=1.5e-3), wsu


def test_the_default_run_is_the_papers_sections_and_beyond_is_asked_for():
    from auvsim.experiments.reproduce import PAPER_SECTIONS

    assert "beyond" in EXPERIMENTS and "beyond" not in PAPER_SECTIONS
    assert PAPER_SECTIONS == ("synthesis", "steering", "frequency", "robustness", "paths", "gain")


def _summed_clock(rows: int) -> np.ndarray:
    """Record times [s] of ``rows`` rows after 0: 10 ms steps, 10 per record row, summed as
    MuJoCo sums its time (so a row lands a little early on a whole second)."""
    t, times = 0.0, [0.0]
    for _ in range(rows):
        for _ in range(10):
            t += 0.01
        times.append(t)
    return np.array(times)


def test_a_steps_first_row_is_where_the_schedule_switched_on_an_accumulated_clock():
    from auvsim.experiments.reproduce import _segment_index

    times = _summed_clock(6000)
    assert times[4000] < 400.0  # the row of the 400 s step comes a little early
    index = _segment_index(times, 200.0)
    assert [int(np.flatnonzero(index == i)[0]) for i in range(3)] == [0, 2000, 4000]


def test_a_window_that_ends_at_a_step_leaves_out_the_steps_first_command():
    """Steady-state windows end at the next step (k T): on MuJoCo's summed clock the step's
    first row comes a little early, and its command (the step's first, large one) must not
    count as the window's steady-state rudder activity."""
    from auvsim.experiments.reproduce import _schedule_time

    times = _summed_clock(3000)
    assert times[2000] < 200.0  # the step's row, early
    command = np.zeros(times.size)
    command[2000] = 0.5  # the step's first command [rad]
    command[1500:2000] = np.resize([-0.01, 0.01], 500)  # steady-state activity
    sweep = metrics.rudder_sweep(_schedule_time(times, 200.0), command, [(20.5, 200.0)])
    assert sweep.half_ranges_rad == (pytest.approx(0.01),)
    later = metrics.rudder_sweep(_schedule_time(times, 200.0), command, [(200.0, 300.0)])
    assert later.half_ranges_rad == (pytest.approx(0.25),)  # it opens the next window


def _independent_verdict(measured: float, sense: str, bound: float, tolerance: float) -> str:
    """The report's rule written again (docs/reproduce.md): distance to the bound on the
    claimed side; within the tolerance it is noise."""
    on_claimed_side = measured < bound if sense == "<=" else measured > bound
    if abs(measured - bound) <= tolerance:
        return "within noise"
    return "holds" if on_claimed_side else "does not hold"


def _verdict_table(report: str) -> list[list[str]]:
    """Rows of the report's first table (the paper's verdicts), as cells."""
    lines = report.split("## Verdicts: the paper's claims", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in lines.splitlines() if line.startswith("| ") and "---" not in line]
    return [[c.strip() for c in re.split(r"(?<!\\)\|", r)[1:-1]] for r in rows[1:]]


def test_the_report_opens_with_verdicts_each_a_function_of_its_number(tmp_path):
    import json

    report = reproduce(tmp_path, only=("synthesis", "frequency"), rerun=False).read_text()
    first_section = report.split("\n## ", 2)[1]
    assert first_section.startswith("Verdicts: the paper's claims")
    claims = json.loads((tmp_path / "verdicts.json").read_text())
    table = _verdict_table(report)
    assert len(table) == len(claims) == 4
    for cells, c in zip(table, claims, strict=True):
        want = _independent_verdict(c["measured"], c["sense"], c["bound"], c["tolerance"])
        assert c["verdict"] == want and cells[5] == f"**{want}**"
        assert cells[1] == c["claim"] and cells[2] == c["where"]
        # the printed number and criterion are the ones in the json
        assert float(cells[3].split()[0]) == pytest.approx(c["measured"], rel=1e-3)  # 4 digits
        sign, bound, tol = re.match(r"([≤≥]) (\S+) \(noise ±(\S+)\)", cells[4]).groups()
        assert (sign == "≤") == (c["sense"] == "<=") and float(bound) == c["bound"]
        assert float(tol) == c["tolerance"]
        assert "does not hold (within noise" not in report
    # the measured numbers are those of the details: Θ_s (docs/design.md §4) and bandwidths
    rows = _rows(report)
    theta = max(abs(float(rows[("Synthesis (W_su = 1, γ = 1)", f"Θ_s[{i + 1},{j + 1}]")][1])
                    - PAPER_THETA[i, j]) / abs(PAPER_THETA[i, j])
                for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)))  # fmt: skip
    assert claims[0]["measured"] == pytest.approx(100 * theta, abs=2e-3)  # 4-digit cells
    assert claims[0]["verdict"] == "holds"  # 0.03 % against the paper's 0.1 % rounding
    widest = max(float(rows[("Frequency response (Fig. 10)",
                             f"−3 dB bandwidth ψ_d→ψ, W_su = {w} [rad/s]")][1])
                 for w in (1, 2, 5, 10))  # fmt: skip
    assert claims[3]["measured"] == pytest.approx(widest, abs=5e-4)
    assert claims[3]["verdict"] == "does not hold"  # 0.234 rad/s (docs/design.md §4)


@pytest.mark.parametrize(
    ("measured", "sense", "bound", "tolerance", "want"),
    [(0.5, "<=", 1.0, 0.02, "holds"), (0.99, "<=", 1.0, 0.02, "within noise"),
     (1.03, "<=", 1.0, 0.02, "does not hold"), (-0.05, ">=", 0.0, 0.02, "does not hold"),
     (0.02, ">=", 0.0, 0.02, "within noise"), (0.3, ">=", 0.0, 0.02, "holds"),
     (0.1, "<=", 0.1, 0.0, "within noise")],
)  # fmt: skip
def test_judge_is_the_documented_rule(measured, sense, bound, tolerance, want):
    from auvsim.experiments.report import judge

    assert judge(measured, sense, bound, tolerance) == want
    assert _independent_verdict(measured, sense, bound, tolerance) == want


def test_path_verdicts_are_recomputed_from_the_saved_records(tmp_path):
    """Each §5.2 MSE claim: the relative difference of the two controllers' MSEs over the
    stated window, from the records, and its verdict by the documented rule (2 % noise)."""
    import json

    reproduce(tmp_path, only=("paths",), rerun=False)
    claims = [c for c in json.loads((tmp_path / "verdicts.json").read_text())
              if "MSE" in c["claim"]]  # fmt: skip
    assert len(claims) == 3
    channels = {"straight": ("y_error_m",), "spline": ("x_error_m", "y_error_m"),
                "circle": ("x_error_m", "y_error_m", "z_error_m")}  # fmt: skip
    lower = {"straight": "afpid", "spline": "nhsf", "circle": "nhsf"}  # the paper's text
    for c in claims:
        path = c["claim"].split()[0].lower()
        end = float(re.search(r"over 0–([\d.]+) s", c["why"]).group(1))
        mse = {}
        for kind in ("nhsf", "afpid"):
            rec = RunRecord.load(tmp_path / "runs" / f"path_{path}_{kind}.npz")
            keep = rec["t_s"] <= end + 1e-9
            mse[kind] = sum(np.mean(rec[ch][keep] ** 2) for ch in channels[path])
        a = mse[lower[path]]
        b = mse["afpid" if lower[path] == "nhsf" else "nhsf"]
        rel = (b - a) / max(a, b)
        assert c["measured"] == pytest.approx(rel, rel=1e-9, abs=1e-12), path
        assert c["verdict"] == _independent_verdict(rel, ">=", 0.0, 0.02), path


@pytest.mark.parametrize("measured", [math.nan, math.inf, -math.inf])
def test_judge_refuses_a_measurement_that_is_not_a_number(measured):
    from auvsim.experiments.report import judge

    with pytest.raises(ValueError, match="expected a finite measurement"):
        judge(measured, "<=", 1.0, 0.02)
