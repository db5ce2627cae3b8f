"""The ground-station link under 5 % loss and 50 ms of jitter each way (issue 30, item 2):
MAVSDK and MAVProxy still upload the QGroundControl plan of ``test_vehicle_clients`` and
the vehicle flies it through. MAVSDK retries its commands itself; MAVProxy does not (a lost
COMMAND_ACK is a command MAVProxy never repeats), so its steps are repeated here until the
vehicle shows their effect, as a user at the console would. Loopback only, bounded waits."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from telemetry.gcs.mission import MissionState, load_plan, wpl_text
from telemetry.mavlink.impairment import parse_impairment
from tests.runs.test_vehicle_clients import (
    Flying,
    check_flight,
    mavproxy_mission_state,
    mavsdk_ground_station,
    write_plan,
)
from tests.runs.test_vehicle_mavproxy import MAVPROXY, Lines, needs_mavproxy

IMPAIRED = "loss=0.05,jitter_ms=50"
PLAN_COMMANDS = [16, 178, 16, 19, 16]


def _impaired(tmp_path, seed):
    return Flying(tmp_path, endpoint_kw={"impairment": parse_impairment(f"{IMPAIRED},seed={seed}")})


def _until(condition, timeout_s: float, every=None, period_s: float = 1.0) -> bool:
    """Wait for ``condition()`` up to ``timeout_s`` [s]; call ``every()`` each ``period_s``."""
    deadline = time.monotonic() + timeout_s
    last = -1e9
    while time.monotonic() < deadline:
        if condition():
            return True
        if every is not None and time.monotonic() - last >= period_s:
            every()
            last = time.monotonic()
        time.sleep(0.05)
    return condition()


def _check_impaired(record):
    counts = record.metadata["link"]["impairment"]
    assert counts["out"]["lost"] > 0 and counts["in"]["lost"] > 0, counts
    print(f"impairment {IMPAIRED}: {counts}")


@pytest.mark.xfail(
    strict=False,
    reason="MAVSDK 4.1's upload_mission times out ('retries exceeded') under 5 % loss and "
    "50 ms jitter in some runs (2 of 2 full CI runs, 1 of 5 alone, 2026-12-22); the vehicle "
    "re-requests duplicates and lost items, the cause is not found yet (issue 30 note)",
)
def test_mavsdk_uploads_and_flies_the_plan_through_loss_and_jitter(tmp_path):
    mavsdk = pytest.importorskip("mavsdk", reason="pip install -e '.[test]' (MAVSDK-Python)")
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission_raw import MissionRaw

    plan = write_plan(tmp_path / "qgc.plan")
    fly = _impaired(tmp_path, seed=1)
    try:
        with mavsdk_ground_station(mavsdk, fly.endpoint.port, 30.0) as system:
            mission, action = MissionRaw(system), Action(system)
            imported = mission.import_qgroundcontrol_mission(str(plan))
            mission.upload_mission(imported.mission_items)
            assert [i.command for i in fly.vehicle.mission.items] == PLAN_COMMANDS
            action.arm()
            mission.start_mission()
            done = _until(lambda: fly.vehicle.mission_state == MissionState.COMPLETE, 180.0)
    finally:
        record = fly.close()
    assert done, "the mission did not complete"
    check_flight(record, record.metadata["events"])
    _check_impaired(record)


@needs_mavproxy
def test_mavproxy_uploads_and_flies_the_plan_through_loss_and_jitter(tmp_path):
    plan = write_plan(tmp_path / "qgc.plan")
    wpl = tmp_path / "qgc.waypoints"
    wpl.write_text(wpl_text(load_plan(plan)))
    fly = _impaired(tmp_path, seed=2)
    mavproxy = None
    try:
        mavproxy = Lines(
            [MAVPROXY, f"--master=udpout:127.0.0.1:{fly.endpoint.port}",
             f"--state-basedir={tmp_path}", "--aircraft=infante", "--nowait"],
            stdin=subprocess.PIPE, cwd=tmp_path, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip

        def send(command):
            mavproxy.proc.stdin.write(command + "\n")
            mavproxy.proc.stdin.flush()

        mavproxy.expect(r"Detected vehicle 1:1", 60)
        vehicle = fly.vehicle
        uploaded = _until(
            lambda: [i.command for i in vehicle.mission.items] == PLAN_COMMANDS, 90.0,
            lambda: send(f"wp load {wpl}"), period_s=15.0,
        )  # fmt: skip
        assert uploaded, "the plan never reached the vehicle"
        assert _until(lambda: vehicle.armed, 30.0, lambda: send("arm throttle"), 2.0)
        assert _until(lambda: vehicle.mission_state == MissionState.ACTIVE, 30.0,
                      lambda: send("long MISSION_START 0 0"), 2.0)  # fmt: skip
        assert _until(lambda: vehicle.mission_state == MissionState.COMPLETE, 180.0)
        seen = mavproxy_mission_state(mavproxy, tries=30, period_s=0.5)  # MAVProxy sees it too
        send("exit")
    finally:
        if mavproxy is not None:
            mavproxy.stop(signal.SIGTERM)
        record = fly.close()
    assert int(seen.group(1)) == MissionState.COMPLETE
    check_flight(record, record.metadata["events"])
    _check_impaired(record)
