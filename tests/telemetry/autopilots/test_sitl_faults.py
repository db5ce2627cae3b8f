"""The real autopilots under navigation faults (issue 30, item 3), with the binaries of the
``ardusub_sitl`` and ``px4_sitl`` fixtures (skipped without them): the shipped scenarios with
a ``[faults]`` table (:mod:`auvsim.scenarios.faults_table`) — the DVL loses bottom lock and
a fifth of the USBL fixes are 20 m off — flown by ArduSub's mission engine and PX4's
navigation. Each test checks the faults reached the autopilot (what it was sent) and writes
its navigation error and outcome to ``summary.json`` (the numbers of docs/faults.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvsim.experiments import missions
from auvsim.scenarios.tomlconfig import shipped_dir
from telemetry.record import RunRecord
from tests.telemetry.autopilots import sitl_helpers as h
from tests.telemetry.autopilots.sitl_helpers import MISSION_NED_M
from tests.telemetry.autopilots.test_ardusub_sitl import MAV, SUB_ALT_HOLD, _save_mission_flight

FAULTS = """
[faults]
seed = 3
[faults.dvl]
dropouts_s = [[{dvl_from}, 1e9]]
[faults.usbl]
outlier_probability = 0.2
outlier_m = 20.0
"""


def _with_faults(tmp_path, name: str, dvl_from_s: float):
    text = (shipped_dir() / "autopilot" / f"{name}.toml").read_text(encoding="utf-8")
    path = tmp_path / f"{name}_faults.toml"
    path.write_text(text + FAULTS.format(dvl_from=dvl_from_s), encoding="utf-8")
    return str(path)


def _write(tmp_path, summary: dict) -> None:
    (tmp_path / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    print(json.dumps(summary, indent=1, default=str))


@pytest.mark.slow
def test_ardusub_mission_under_dvl_loss_and_usbl_outliers(boot_ardusub, tmp_path):
    """The shipped mission (AUTO at about 27 s), the DVL gone from 120 s (the first leg)."""
    from telemetry.autopilots import ARDUSUB_MISSION_PARAMS

    scenario = _with_faults(tmp_path, "ardusub_mission", 120.0)
    with boot_ardusub(scenario, mode=SUB_ALT_HOLD, params=[ARDUSUB_MISSION_PARAMS]) as run:
        gcs = run.gcs
        auto_s = h.start_shipped_mission(gcs)
        try:
            gcs.wait_for(lambda: len(gcs.reached) >= 3, 400, "MISSION_ITEM_REACHED 1..3")
        except AssertionError:
            pass  # an outcome to measure (written below), not this test's failure
        run.autopilot.stop()
        assert run.sim.wait(60.0) is not None, run.sim.output()
    record = RunRecord.load(run.record_path)
    flight = _save_mission_flight(tmp_path, record, gcs, auto_s)
    counts, nav, t = record.metadata["fault_counts"], record.metadata["navigation"], record["t_s"]
    _write(tmp_path, {
        "reached_s": [(seq, ms / 1000.0) for ms, seq in gcs.reached], "auto_at_s": auto_s,
        "navigation_rms_m": missions.flight_metrics(flight, MISSION_NED_M)["navigation_rms_m"],
        "closest_approaches": missions.closest_approaches(flight, MISSION_NED_M),
        "fault_counts": counts, "navigation": nav,
    })  # fmt: skip
    # the faults reached ArduSub: no bottom lock from 120 s, a fifth of the fixes 20 m off
    assert np.all(record["dvl_locked"][t >= 120.0] == 0.0)
    assert counts["dvl_unlocked_samples"] > 5 * (t[-1] - 125.0)
    assert 0.1 * nav["usbl_fixes"] < counts["usbl_outliers"] < 0.3 * nav["usbl_fixes"]


@pytest.mark.slow
def test_px4_navigation_under_dvl_loss_and_usbl_outliers(boot_px4, tmp_path):
    """6 m deep, heading east at 2 m/s and coasting (no GPS below the surface): the DVL gone
    from 40 s."""
    scenario = _with_faults(tmp_path, "px4_infante", 40.0)
    argv = ["--duration", "90", "--depth", "6", "--yaw", "90", "--no-at-rest", "--speed", "2"]
    with boot_px4(argv, scenario=scenario) as run:
        run.gcs.set_interval(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
        record = run.finished(150.0)
    meta = record.metadata
    errors = h.navigation_errors(run.gcs, record, 1.0, 30.0)

    def rms(rows):
        return [float(x) for x in np.sqrt(np.mean(rows[:, 1:] ** 2, axis=0))] if len(rows) else []

    _write(tmp_path, {
        "rms_north_east_m_vn_ve_m_s_30_40_s": rms(errors[errors[:, 0] < 40.0]),
        "rms_after_50_s": rms(errors[errors[:, 0] >= 50.0]),
        "fault_counts": meta["fault_counts"], "odometry_messages": meta["odometry_messages"],
        "usbl_messages": meta["usbl_messages"],
    })  # fmt: skip
    assert meta["odometry_messages"] < 8 * 41  # no ODOMETRY after 40 s (8 Hz before)
    assert meta["fault_counts"]["usbl_outliers"] > 0 and len(errors) > 50
