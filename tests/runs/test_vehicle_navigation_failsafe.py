"""The ground-station vehicle's navigation-lost failsafe (issue 30, item 3): the DVL and
USBL of the world's ``[faults]`` stop aiding it, and after ``FS_NAV_TIMEOUT`` s below the
surface it takes ``FS_NAV_ACTION`` (every action: 0 none, 1 HOLD, 2 SURFACE, 3 RTL) with a
STATUSTEXT; a DVL in range keeps it aided; at the surface the failsafe clears."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvsim.runs.compose import compose_vehicle
from auvsim.scenarios.scenario import parse_scenario
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import item_from_ned_m
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN

#: Quiet water, the start 10 m deep; the USBL gives no fix from 30 s on.
SCENARIO = """
[run]
duration_s = 100.0
[reference]
yaw_deg = [0.0]
[disturbance.process]
kind = "none"
[disturbance.measurement]
kind = "none"
[start]
position_ned_m = [0.0, 0.0, 10.0]
[ocean.seafloor]
depth_m = {floor}
contact = false
[faults.dvl]
dropouts_s = {dvl_dropouts}
[faults.usbl]
dropouts_s = [[30.0, 1e9]]
"""
MISSION = [item_from_ned_m(k, p, DEFAULT_ORIGIN)
           for k, p in enumerate([(400.0, 0.0, 10.0), (400.0, 400.0, 10.0)])]  # fmt: skip


def _fly(floor_m=100.0, dvl_dropouts="[]", duration_s=70.0, **params):
    scenario = parse_scenario(SCENARIO.format(floor=floor_m, dvl_dropouts=dvl_dropouts), "nav")
    composition = compose_vehicle(
        scenario, mission_items=MISSION, params=tuple(params.items()), speed_factor=math.inf,
        duration_s=duration_s,
    )  # fmt: skip
    record = composition.run(resume=True)
    vehicle = composition.source
    texts = [m.text for m in vehicle.drain_messages() if m.get_type() == "STATUSTEXT"]
    events = [e for e in record.metadata["events"] if e["event"].startswith("navigation")]
    return record, vehicle, texts, events


@pytest.mark.parametrize(
    ("action", "mode"),
    [(0, ident.MODE_MISSION), (1, ident.MODE_HOLD), (2, ident.MODE_SURFACE), (3, ident.MODE_RTL)],
)
def test_navigation_lost_takes_each_action_with_a_statustext(action, mode):
    """100 m of water: the DVL (50 m range) never locks, so the USBL alone aids; its fixes
    stop at 30 s (the last one, of the 29 s ping, came at 29.2 s): lost at 39.2 s + 10 s."""
    record, vehicle, texts, events = _fly(FS_NAV_ACTION=action, FS_NAV_TIMEOUT=10)
    (event,) = events
    assert event["event"] == "navigation failsafe"
    assert event["t_s"] == pytest.approx(29.2 + 10.0, abs=0.11)
    name = "no action" if action == 0 else ident.MODE_NAMES[mode]
    assert f"nav lost 10 s: no DVL lock/USBL fix: {name}" in texts
    k = int(np.searchsorted(record["t_s"], event["t_s"]))
    assert record["mode"][k - 2] == ident.MODE_MISSION and record["mode"][k + 2] == mode
    assert np.all(record["dvl_locked"] == 0.0)
    assert record["usbl_fix_age_s"][k] > 10.0


def test_a_dvl_in_range_keeps_the_vehicle_aided_without_usbl():
    record, vehicle, texts, events = _fly(floor_m=40.0)  # 30 m above it: bottom lock
    assert events == [] and not any("nav lost" in t for t in texts)
    assert np.all(record["dvl_locked"] == 1.0)
    assert record["mode"][-1] == ident.MODE_MISSION


def test_a_dvl_dropout_with_the_usbl_gone_loses_navigation_and_surfacing_clears_it():
    record, vehicle, texts, events = _fly(floor_m=40.0, dvl_dropouts="[[40.0, 1e9]]",
                                          duration_s=100.0)  # fmt: skip
    lost, cleared = events[0], events[1:]
    assert lost["t_s"] == pytest.approx(40.0 + 10.0, abs=0.11) and lost["action"] == "SURFACE"
    assert record["depth_desired_m"][-1] == 0.0
    assert record["down_m"][-1] < 0.3  # surfaced, where GPS is
    assert "navigation failsafe cleared" in texts and not cleared  # a notice, no event
