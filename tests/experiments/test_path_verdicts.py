"""Path comparisons: same duration for both controllers, two windows, three verdicts."""

from __future__ import annotations

import numpy as np
import pytest

from auvsim.experiments.paths import (
    NOISE_MARGIN,
    comparison_windows,
    path_metrics,
    table4_rows,
    verdict,
)
from telemetry.record import RunRecord


def _record(duration_s: float, y_error) -> RunRecord:
    t = np.arange(0.0, duration_s + 1e-9, 0.1)
    y = np.asarray(y_error(t), dtype=float)
    zero = np.zeros_like(t)
    return RunRecord(
        {"t_s": t, "x_error_m": zero, "y_error_m": y, "z_error_m": zero,
         "rudder_rad": zero, "stern_rad": zero},
        {"outcome": "completed"},
    )  # fmt: skip


def test_verdict_has_three_outcomes_and_a_stated_margin():
    assert NOISE_MARGIN == 0.02
    assert verdict(0.9, 1.0) == ("holds", pytest.approx(0.1))
    assert verdict(1.0, 0.9)[0] == "does not hold"
    assert verdict(0.99, 1.0)[0] == "within noise"
    assert verdict(1.0, 0.99)[0] == "within noise"
    assert verdict(10.0, None)[0] == "holds" and verdict(None, 10.0)[0] == "does not hold"


def _straight(afpid_scale: float, nhsf_extra_s: float = 0.0):
    # y error decays from 30 m; AFPID's is afpid_scale times NHSF's at every instant. The
    # NHSF run is longer by nhsf_extra_s (zero error there): a fair comparison ignores it.
    decay = {"nhsf": 1.0, "afpid": afpid_scale}
    return {
        ("straight", kind): _record(
            100.0 + (nhsf_extra_s if kind == "nhsf" else 0.0),
            lambda t, s=s: np.where(t <= 100.0, s * 30.0 * np.exp(-t / 10.0), 0.0),
        )
        for kind, s in decay.items()
    }


def _claims(rows):
    return {r.quantity: r for r in rows
            if getattr(r, "section", None) == "Path following: paper's comparison"}  # fmt: skip


def test_straight_path_claim_afpid_lower_holds_when_afpid_is_lower():
    claims = _claims(table4_rows(_straight(0.8)))
    row = claims["straight: MSE of y_b/r lower for AFPID than NHSF (§5.2.1), whole run"]
    assert row.ours == "holds" and "Table 4 sense" in row.note
    claims = _claims(table4_rows(_straight(1.25)))
    row = claims["straight: MSE of y_b/r lower for AFPID than NHSF (§5.2.1), whole run"]
    assert row.ours == "does not hold"
    claims = _claims(table4_rows(_straight(1.005)))
    row = claims["straight: MSE of y_b/r lower for AFPID than NHSF (§5.2.1), whole run"]
    assert row.ours == "within noise"


def test_both_controllers_are_compared_over_the_same_duration():
    # 60 s of zero error appended to the NHSF run would cut its mean square by 37 % and
    # flip the verdict; over the common 100 s AFPID (0.9x) is lower
    results = _straight(0.9, nhsf_extra_s=60.0)
    end, start = comparison_windows({k: r for (_, k), r in results.items()})
    assert end == pytest.approx(100.0)
    # convergence (< 0.5 m for good): 30 e^{-t/10} = 0.5 at t = 10 ln 60 = 40.9 s (NHSF)
    assert start == pytest.approx(10 * np.log(60.0), abs=0.11)
    claims = _claims(table4_rows(results))
    assert claims["straight: MSE of y_b/r lower for AFPID than NHSF (§5.2.1), whole run"].ours == (
        "holds"
    )
    unfair = path_metrics(results[("straight", "nhsf")])["mse_y_m2"]
    fair = path_metrics(results[("straight", "nhsf")], t_end_s=100.0)["mse_y_m2"]
    assert unfair < 0.9**2 * fair  # the unfair window would have reversed it


def test_after_convergence_window_starts_when_both_have_converged():
    results = _straight(0.8)
    claims = _claims(table4_rows(results))
    row = claims["straight: MSE of y_b/r lower for AFPID than NHSF (§5.2.1), after convergence"]
    assert row.ours == "holds"
    start = np.ceil(100 * np.log(60.0)) / 10  # NHSF (the later), first sample on 0.1 s
    assert f"window {start:.1f}–100.0 s" in row.note
    # the faster claim: NHSF converges later than AFPID (0.8x) here
    faster = claims["straight: errors approach zero faster with NHSF (§5.2.1, Fig. 13c-d), "
                    "whole run"]  # fmt: skip
    assert faster.ours == "does not hold"


def test_numerically_zero_mse_prints_as_zero():
    rows = table4_rows(_straight(0.8))
    z = [r for r in rows if r.quantity.startswith("MSE z")]
    assert z and all(r.ours == "0" for r in z)


def test_the_verdict_tables_claim_is_the_whole_runs_relative_difference():
    """AFPID's error 0.8x NHSF's at every instant: MSEs 0.64 : 1, so (NHSF − AFPID) / NHSF
    = 0.36 > 2 %: holds; 1.005x: (1 − 1.005²) / 1.005² = −0.99 %: within noise."""
    from auvsim.experiments.report import Claim

    for scale, verdict_text in ((0.8, "holds"), (1.005, "within noise")):
        claims = [c for c in table4_rows(_straight(scale)) if isinstance(c, Claim)]
        mse = [c for c in claims if "MSE" in c.claim]
        assert len(mse) == 1 and mse[0].claim.startswith("Straight path")
        rel = (1.0 - scale**2) / max(1.0, scale**2)  # MSEs 1 : scale² (NHSF : AFPID)
        assert mse[0].measured == pytest.approx(rel, rel=1e-3)
        assert mse[0].verdict == verdict_text
