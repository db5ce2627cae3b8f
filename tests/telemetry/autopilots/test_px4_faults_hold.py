"""PX4 (the binary of the ``px4_sitl`` fixture; skipped without it) holding INFANTE's heading
in STABILIZED under each vehicle fault of docs/faults.md's table (issue 30, "must show"):
6 m deep at 2 m/s, sticks centred, the fault from :data:`ONSET_S`, to :data:`DURATION_S`.
Written to ``summary.json``: the true heading's departure from the one held before the
fault, PX4's heading estimate minus the truth, the depth and the speed (the numbers of
docs/faults.md §2). Checked: the fault reached PX4 as configured (what the vehicle did)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from auvsim.scenarios.tomlconfig import shipped_dir
from tests.telemetry.autopilots.test_px4_sitl import (
    _arm_stabilized_at_cruise,
    _px4_heading_estimate,
    _wait_sim,
)

ONSET_S = 90.0
DURATION_S = 180.0
FAULTS = {
    "none": "",
    "compass_bias": "[faults.compass]\nsteps = [[{onset}, 10.0]]",
    "rudder_stuck": '[faults.stuck_fin]\nfin = "rudder"\nonset_s = {onset}\nangle_deg = 5.0',
    "rudder_effectiveness": '[faults.fin_effectiveness]\nfin = "rudder"\nfactor = 0.3\n'
    "onset_s = {onset}",
    "stern_stuck": '[faults.stuck_fin]\nfin = "stern"\nonset_s = {onset}\nangle_deg = 5.0',
    "thrust_loss": "[faults.thrust_loss]\nfraction = 0.5\nonset_s = {onset}",
    "depth_drift": "[faults.depth]\ndrift_m_s = 0.02\nonset_s = {onset}",
}


def _scenario(tmp_path, fault: str) -> str:
    text = (shipped_dir() / "autopilot" / "px4_infante.toml").read_text(encoding="utf-8")
    table = FAULTS[fault].format(onset=ONSET_S)
    path = tmp_path / f"px4_{fault}.toml"
    path.write_text(text + ("\n[faults]\nseed = 1\n" + table if table else ""), encoding="utf-8")
    return str(path)


def _metrics(record, gcs) -> dict:
    t = record["t_s"]
    yaw = np.degrees(np.unwrap(record["yaw_rad"]))
    before = (t > ONSET_S - 20.0) & (t <= ONSET_S)
    after = t > ONSET_S
    held = float(yaw[before].mean())
    estimate, t_est = _px4_heading_estimate(gcs)
    truth_at = np.interp(t_est, t, yaw)
    err = (estimate - truth_at + 180.0) % 360.0 - 180.0
    late = t_est > DURATION_S - 30.0
    depth = record["down_m"]
    return {
        "held_heading_deg": held,
        "max_heading_departure_deg": float(np.abs(yaw[after] - held).max()),
        "heading_departure_at_end_deg": float(yaw[-1] - held),
        "px4_heading_minus_truth_last_30_s_deg": float(err[late].mean()),
        "px4_heading_minus_truth_before_deg": float(
            err[(t_est > ONSET_S - 20.0) & (t_est <= ONSET_S)].mean()
        ),
        "depth_at_onset_m": float(np.interp(ONSET_S, t, depth)),
        "max_depth_change_m": float(np.abs(depth[after] - np.interp(ONSET_S, t, depth)).max()),
        "depth_at_end_m": float(depth[-1]),
        "mean_surge_last_30_s_m_s": float(record["u_m_s"][t > DURATION_S - 30.0].mean()),
        "max_rudder_after_deg": float(np.degrees(np.abs(record["rudder_cmd_rad"][after])).max()),
    }


@pytest.mark.slow
@pytest.mark.parametrize("fault", list(FAULTS))
def test_px4_heading_hold_under_a_vehicle_fault(boot_px4, tmp_path, fault):
    argv = ["--duration", str(DURATION_S), "--depth", "6", "--no-at-rest", "--speed", "2",
            "--speed-factor", "8"]  # fmt: skip
    marks = {}
    with boot_px4(argv, scenario=_scenario(tmp_path, fault)) as run:
        _arm_stabilized_at_cruise(run.gcs, marks)
        assert marks["armed"] < ONSET_S - 25.0, marks  # a held heading before the fault
        _wait_sim(run.gcs, DURATION_S - 1.0, "the hold")
        record = run.finished(240.0)
    m = {"fault": fault, "armed_s": marks["armed"], **_metrics(record, run.gcs)}
    if "fault_counts" in record.metadata:
        m["fault_counts"] = record.metadata["fault_counts"]
    (tmp_path / "summary.json").write_text(json.dumps(m, indent=1))
    print(json.dumps(m, indent=1))
    t = record["t_s"]
    if fault == "rudder_stuck":
        k = t > ONSET_S + 0.5
        assert np.allclose(record["rudder_applied_rad"][k], math.radians(5.0))
    if fault == "thrust_loss":
        k = t > ONSET_S + 0.5
        assert np.allclose(record["thrust_applied_n"][k], 0.5 * record["thrust_cmd_n"][k])
    if fault == "compass_bias":
        assert record["compass_bias_rad"][-1] == pytest.approx(math.radians(10.0))
