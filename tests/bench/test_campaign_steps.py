"""``auvsim bench --campaign-steps``: the robustness study's metrics at 10 and 50 ms.

The convergence study (``auvsim bench --convergence``, docs/performance.md) puts RK4 at
50 ms within 2.6e-6 m and 4.2e-4 deg of RK4 at 1 ms over the 600 s steering run, and at
10 ms within 1.0e-8 m and 2.4e-6 deg: the two steps differ by about 1e-5 rad in yaw, 1e-4
of the yaw error's size here (degrees), so a metric that is a smooth function of the
trajectory moves by about that relative amount. The tolerances below leave a factor ~10
over what the first chunk of the 10⁴ study showed (docs/performance.md); the settling time, read at
control instants, may only move by whole control periods. No timing is asserted.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from auvsim.bench.campaign_steps import chunk_at_steps, compare
from auvsim.errors import ConfigError
from auvsim.runs.metrics import METRICS

SPEC = (
    Path(__file__).resolve().parents[2]
    / "auvsim"
    / "scenarios"
    / "campaigns"
    / "robustness_10k.toml"
)
#: Largest relative difference allowed per metric between 10 and 50 ms (see above).
RELATIVE = {"yaw_mse_rad2": 1e-3, "rudder_max_deg": 1e-3, "rudder_p99_deg": 1e-3,
            "saturation_time_s": 0.0, "attenuation_max": 1e-3}  # fmt: skip


@pytest.fixture(scope="module")
def results():
    return chunk_at_steps(SPEC, (0.01, 0.05), runs=4, duration_s=60.0)


def test_the_studys_metrics_agree_at_10_and_50_ms(results):
    fine, coarse = results[0.01], results[0.05]
    assert [r["run"] for r in fine] == [r["run"] for r in coarse] == [0, 1, 2, 3]
    assert not any(r["diverged"] for r in fine + coarse)
    diff = compare(fine, coarse)
    assert set(diff) == set(METRICS)
    for name, limit in RELATIVE.items():
        assert diff[name]["max_rel"] <= limit, (name, diff[name])
    assert diff["diverged"]["changed"] == 0
    for a, b in zip(fine, coarse, strict=True):  # settling: whole control periods or none
        if a["settling_time_s"] != b["settling_time_s"]:
            steps = (a["settling_time_s"] - b["settling_time_s"]) / 0.1
            assert math.isclose(steps, round(steps), abs_tol=1e-6)
    # the comparison sees a change: the trajectories differ, if by little
    assert diff["yaw_mse_rad2"]["max_abs"] > 0


def test_compare_counts_what_changed():
    a = [{name: 1.0 for name in METRICS} for _ in range(2)]
    b = [dict(a[0]), {**a[1], "yaw_mse_rad2": 1.5, "settling_time_s": math.inf}]
    diff = compare(a, b)
    assert diff["yaw_mse_rad2"] == {"max_abs": 0.5, "max_rel": 0.5, "changed": 1,
                                    "changed_to_or_from_inf": 0}  # fmt: skip
    assert diff["settling_time_s"]["changed_to_or_from_inf"] == 1
    assert diff["rudder_max_deg"]["changed"] == 0


def test_a_step_off_the_control_period_is_refused():
    with pytest.raises(ConfigError, match="step 0.03: control_period_s = 0.1 is not an integer"):
        chunk_at_steps(SPEC, (0.03,), runs=1, duration_s=1.0)
