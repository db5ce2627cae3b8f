"""MAVProxy, started non-interactively (commands on its stdin, hard timeouts), against
``auvsim vehicle``: detects a submarine, downloads the parameters, uploads a three-waypoint
mission with ``wp load``, arms, starts it with ``mode 4`` (the AUTO base-mode flag); the
vehicle, stopped with SIGTERM, saves a record that passes within ``WP_RADIUS_M`` (5 m) of
every waypoint.
Loopback only; the vehicle runs at 80x real time."""

from __future__ import annotations

import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from auvsim.runs.vehicle_params import PARAM_SPECS
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import item_from_ned_m, wpl_text
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
from telemetry.record import RunRecord

MAVPROXY = shutil.which("mavproxy.py") or shutil.which("mavproxy")
WAYPOINTS_NED_M = [(100.0, 0.0, 6.0), (100.0, 100.0, 10.0), (0.0, 100.0, 6.0)]
WP_RADIUS_M = 5.0  # the vehicle's default acceptance radius (parameter WP_RADIUS_M)

needs_mavproxy = pytest.mark.skipif(
    MAVPROXY is None, reason="MAVProxy is not installed (pip install -e '.[test]')"
)


class Lines:
    """A subprocess whose stdout lines are read by a thread (never blocks the test)."""

    def __init__(self, argv, **kw):
        self.proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1, **kw
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def expect(self, pattern, timeout_s):
        """The first line (from now) matching ``pattern``; fails after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self.lines.get(timeout=left)
            except queue.Empty:
                break
            self.seen.append(line)
            if found := re.search(pattern, line):
                return found
        tail = "\n".join(self.seen[-30:])
        raise AssertionError(f"no line matching {pattern!r} within {timeout_s} s:\n{tail}")

    def send(self, line: str):
        """Write ``line`` to the process's stdin (started with ``stdin=subprocess.PIPE``)."""
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def stop(self, sig=signal.SIGTERM, timeout_s=20.0):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        return self.proc.returncode


def mavproxy_ground_station(port: int, state_dir, env) -> Lines:
    """MAVProxy, non-interactive (commands through :meth:`Lines.send`), as the ground station
    of a vehicle listening on UDP ``port`` of loopback; its state files in ``state_dir``."""
    argv = [MAVPROXY, f"--master=udpout:127.0.0.1:{port}", f"--state-basedir={state_dir}",
            "--aircraft=infante", "--nowait"]  # fmt: skip
    return Lines(argv, stdin=subprocess.PIPE, cwd=state_dir, env=env)


@needs_mavproxy
def test_mavproxy_flies_a_three_waypoint_mission(tmp_path):
    mission = tmp_path / "square.waypoints"
    items = [item_from_ned_m(k, p, DEFAULT_ORIGIN) for k, p in enumerate(WAYPOINTS_NED_M)]
    mission.write_text(wpl_text(items))
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    vehicle = Lines(
        [sys.executable, "-m", "auvsim", "vehicle", "--gcs", "udpin:127.0.0.1:0",
         "--speed-factor", "80", "--disarmed", "--depth", "6", "--out", str(tmp_path / "out")],
        env=env,
    )  # fmt: skip
    mavproxy = None
    try:
        port = int(vehicle.expect(r"MAVLink udpin:127\.0\.0\.1:(\d+)", 60).group(1))
        mavproxy = mavproxy_ground_station(port, tmp_path, env)
        send = mavproxy.send

        mavproxy.expect(r"Detected vehicle 1:1", 60)
        send("status HEARTBEAT")
        mavproxy.expect(r"HEARTBEAT \{type : 12,", 20)  # MAV_TYPE_SUBMARINE
        send("param fetch")
        mavproxy.expect(rf"Received {len(PARAM_SPECS)} parameters", 30)  # every one
        send("param show NHSF_GAMMA")
        mavproxy.expect(r"NHSF_GAMMA\s+1\.0", 10)
        send(f"wp load {mission}")
        mavproxy.expect(r"MISSION_ACK: TYPE_MISSION: ACCEPTED", 30)
        send("arm throttle")
        mavproxy.expect(r"COMPONENT_ARM_DISARM: ACCEPTED", 20)
        # a PX4 vehicle: MAVProxy 1.8's `mode MISSION` fails on PX4 (it hands pymavlink's
        # px4_map tuple to set_mode_px4); `mode 4` sends DO_SET_MODE with base mode 4 =
        # MAV_MODE_FLAG_AUTO_ENABLED, which the vehicle flies as MISSION
        send("mode 4")
        mavproxy.expect(r"DO_SET_MODE: ACCEPTED", 20)
        mavproxy.expect(r"mission complete", 60)  # the vehicle's STATUSTEXT
        send("exit")
    finally:
        if mavproxy is not None:
            mavproxy.stop(signal.SIGTERM)
        # 128 + 15: every command's exit status for SIGTERM (docs/faults.md)
        assert vehicle.stop(signal.SIGTERM) == 143, "\n".join(vehicle.seen[-20:])
    vehicle.expect(r"stopped \(SIGTERM\)", 10)
    record = RunRecord.load(tmp_path / "out" / "vehicle.npz")
    assert record.metadata["outcome"] == "completed"
    positions = np.column_stack([record["north_m"], record["east_m"], record["down_m"]])
    closest = [float(np.linalg.norm(positions - p, axis=1).min()) for p in WAYPOINTS_NED_M]
    print("closest approach to each waypoint [m]:", [f"{d:.2f}" for d in closest])
    assert max(closest) < WP_RADIUS_M
    reached = [e["seq"] for e in record.metadata["events"] if e["event"] == "reached"]
    assert reached == [0, 1, 2]
    modes = set(record["mode"].tolist())
    assert {ident.MODE_MISSION, ident.MODE_HOLD} <= modes and record["mode"][-1] == ident.MODE_HOLD
    assert (tmp_path / "out" / "vehicle.tlog").stat().st_size > 0


def test_ctrl_c_stops_the_vehicle_and_saves_its_record(tmp_path):
    out = tmp_path / "out"
    vehicle = Lines(
        [sys.executable, "-m", "auvsim", "vehicle", "--gcs", "udpin:127.0.0.1:0",
         "--speed-factor", "20", "--out", str(out)],
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    try:
        vehicle.expect(r"Ctrl-C to stop", 60)
        time.sleep(1.0)  # let it fly ~20 s of simulated time
    finally:
        code = vehicle.stop(signal.SIGINT)
    assert code == 130  # 128 + 2: Ctrl-C, as run and campaign give (docs/faults.md)
    vehicle.expect(r"stopped \(SIGINT\) after", 10)
    record = RunRecord.load(out / "vehicle.npz")
    assert record.metadata["outcome"] == "completed" and record.metadata["stopped"] == "signal"
    assert record["t_s"][-1] > 1.0 and (out / "vehicle.tlog").exists()
