"""Real ground-station client stacks fly a QGroundControl ``.plan`` on the simulated INFANTE,
each starting the mission its own way and waiting until the client itself reports it
finished: MAVSDK (``mission_raw``: import the plan, upload, ``action.arm``,
``mission_raw.start_mission`` -> DO_SET_MODE PX4 AUTO/MISSION; finished when its
``mission_progress`` says current == total) and MAVProxy (``wp load``, ``arm throttle``,
``long MISSION_START 0 0``; finished when it shows the vehicle's "mission complete" and
its ``status MISSION_CURRENT`` shows mission_state COMPLETE). Loopback only, every wait
bounded in wall time; the vehicle runs at 40x.

The plan (QGC ``.plan`` JSON, as QGroundControl writes it: ``doJumpId`` from 1, DO_ items
in ``MAV_FRAME_MISSION``): waypoint 0, DO_CHANGE_SPEED 2.5 m/s, waypoint 2, NAV_LOITER_TIME
60 s, waypoint 4.
"""

from __future__ import annotations

import json
import os
import threading
import time
from contextlib import contextmanager
from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from auvsim.runs.gcs_vehicle import SimulatedVehicle, run_vehicle, vehicle_endpoint
from telemetry.gcs.mission import load_plan, wpl_text
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN, flat_earth_lat_lon
from tests.runs.test_vehicle_mavproxy import mavproxy_ground_station, needs_mavproxy

SPEED_FACTOR = 40.0
PLAN_POINTS = {0: (80.0, 0.0, 6.0), 2: (80.0, 120.0, 10.0), 3: (160.0, 160.0, 10.0),
               4: (200.0, 40.0, 6.0)}  # fmt: skip
LOITER_S = 60.0


def write_plan(path):
    """A QGroundControl plan of the module docstring's five items."""
    items = []
    for seq in range(5):
        if seq == 1:
            command, frame, params = 178, 2, [1, 2.5, -1, 0, 0, 0, 0]
        else:
            north, east, down = PLAN_POINTS[seq]
            lat, lon = flat_earth_lat_lon(north, east, *DEFAULT_ORIGIN)
            command = 19 if seq == 3 else 16
            p1 = LOITER_S if seq == 3 else 0
            params = [p1, 0, 0, None, lat, lon, -down]
            frame = 3
        items.append({"type": "SimpleItem", "command": command, "frame": frame,
                      "autoContinue": True, "doJumpId": seq + 1, "params": params})  # fmt: skip
    plan = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "geoFence": {"circles": [], "polygons": [], "version": 2},
            "rallyPoints": {"points": [], "version": 2},
            "mission": {"version": 2, "firmwareType": 12, "vehicleType": 12,
                        "cruiseSpeed": 2, "hoverSpeed": 2, "items": items,
                        "plannedHomePosition": [*DEFAULT_ORIGIN[:2], 0]}}  # fmt: skip
    path.write_text(json.dumps(plan, indent=2))
    return path


class Flying:
    """The vehicle flying in a thread (disarmed at rest at 5 m, as a user starts it)."""

    def __init__(self, tmp_path, endpoint_kw=None, **vehicle_kw):
        self.vehicle = SimulatedVehicle(start_position_ned_m=(0.0, 0.0, 5.0), armed=False,
                                        **vehicle_kw)  # fmt: skip
        self.endpoint = vehicle_endpoint(
            self.vehicle, "udpin:127.0.0.1:0", tlog_path=tmp_path / "vehicle.tlog",
            **(endpoint_kw or {}),
        )  # fmt: skip
        self.stop = threading.Event()
        self.box = SimpleNamespace(record=None, error=None)
        self.thread = threading.Thread(target=self._fly, daemon=True)
        self.thread.start()

    def _fly(self):
        try:
            self.box.record = run_vehicle(
                self.vehicle, self.endpoint, speed_factor=SPEED_FACTOR, should_stop=self.stop.is_set
            )
        except BaseException as exc:  # surfaced by close()
            self.box.error = exc

    def close(self):
        self.stop.set()
        self.thread.join(30.0)
        self.endpoint.close()
        assert not self.thread.is_alive() and self.box.error is None, self.box.error
        return self.box.record


@contextmanager
def mavsdk_ground_station(mavsdk, port: int, timeout_s: float):
    """A MAVSDK ground station that found the vehicle on ``port``: its system, for the
    block. The client is destroyed when the block ends however it ends (left to the
    garbage collector, MAVSDK's C library aborts the whole test process later)."""
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    with mavsdk.Mavsdk(config) as client:
        client.add_any_connection(f"udpout://127.0.0.1:{port}")
        system = client.first_autopilot(timeout_s)
        assert system is not None, "MAVSDK found no autopilot"
        yield system


def mavproxy_mission_state(mavproxy, tries: int, period_s: float):
    """MAVProxy's ``status MISSION_CURRENT`` asked up to ``tries`` times, ``period_s`` [s]
    apart, until it shows the mission complete (MISSION_CURRENT comes at 1 Hz, some may be
    lost); the last ``mission_state`` match."""
    for _ in range(tries):
        mavproxy.send("status MISSION_CURRENT")
        state = mavproxy.expect(r"mission_state : (\d+)", 20)
        if int(state.group(1)) == M.MISSION_STATE_COMPLETE:
            break
        time.sleep(period_s)
    return state


def check_flight(record, events):
    """What both clients must have produced: every item done in order, the speed change
    flown, the loiter held for 60 s near its point and depth."""
    reached = [e["seq"] for e in events if e["event"] == "reached"]
    assert reached == [0, 1, 2, 3, 4]
    kinds = [e["event"] for e in events]
    assert kinds.index("mission complete") > len(kinds) - 1 - kinds[::-1].index("reached")
    # (a "link failsafe" may follow: the client leaves; FS_GCS_ACTION 0 changes nothing)
    positions = np.column_stack([record["north_m"], record["east_m"], record["down_m"]])
    for seq, point in PLAN_POINTS.items():
        if seq != 3:
            assert np.linalg.norm(positions - point, axis=1).min() < 5.0, seq
    loiter = next(e for e in events if e["event"] == "loiter")
    window = (record["t_s"] >= loiter["t_s"] + 20.0) & (record["t_s"] <= loiter["until_s"])
    centre = np.array(PLAN_POINTS[3][:2])
    radial = np.linalg.norm(positions[window, :2] - centre, axis=1)
    # circling LOITER_RAD_M = 25 m around the point; at 2.5 m/s the NHSF turn settles
    # about 5 m outside it (measured: 29-35 m)
    print(f"loiter radial distance {radial.min():.1f}..{radial.max():.1f} m")
    assert 15.0 < radial.min() and radial.max() < 40.0
    assert np.abs(record["down_m"][window] - 10.0).max() < 0.5
    t_reach_4 = next(e["t_s"] for e in events if e["event"] == "reached" and e["seq"] == 4)
    assert t_reach_4 - loiter["t_s"] >= LOITER_S
    assert record["speed_desired_m_s"][-1] == 2.5
    k = np.searchsorted(record["t_s"], t_reach_4)
    assert record["u_m_s"][k] == pytest.approx(2.5, abs=0.1)


def set_modes_in_tlog(path):
    """(param1, param2, param3) of every DO_SET_MODE the vehicle received (its .tlog)."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path))
    out = []
    while (m := log.recv_match(type="COMMAND_LONG")) is not None:
        if m.command == M.MAV_CMD_DO_SET_MODE and m.get_srcSystem() != 1:
            out.append((m.param1, m.param2, m.param3))
    return out


# ----------------------------------------------------------------------------- MAVSDK
def test_mavsdk_flies_a_qgc_plan_and_reports_it_finished(tmp_path):
    mavsdk = pytest.importorskip("mavsdk", reason="pip install -e '.[test]' (MAVSDK-Python)")
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission_raw import MissionRaw
    from mavsdk.plugins.telemetry import Telemetry

    plan = write_plan(tmp_path / "qgc.plan")
    fly = Flying(tmp_path)
    finished_at = None
    try:
        with mavsdk_ground_station(mavsdk, fly.endpoint.port, 20.0) as system:
            mission, action, telemetry = MissionRaw(system), Action(system), Telemetry(system)
            imported = mission.import_qgroundcontrol_mission(str(plan))
            mission.upload_mission(imported.mission_items)
            assert [i.command for i in fly.vehicle.mission.items] == [16, 178, 16, 19, 16]
            action.arm()
            mission.start_mission()  # MAVSDK on PX4: DO_SET_MODE AUTO / MISSION
            deadline = time.monotonic() + 120.0
            modes = set()
            while time.monotonic() < deadline:
                progress = mission.mission_progress()
                modes.add(telemetry.flight_mode().name)
                if progress.total == 5 and progress.current == progress.total:
                    finished_at = fly.vehicle.state.time_s
                    break
                time.sleep(0.05)
            assert finished_at is not None, f"MAVSDK never saw the mission finish: {progress}"
            landed = telemetry.landed_state().name
            health = telemetry.health()
            battery = telemetry.battery()
            until = time.monotonic() + 10.0  # the next HEARTBEAT (1 Hz) shows the mode after it
            while (final_mode := telemetry.flight_mode().name) != "HOLD":
                if time.monotonic() > until:
                    break
                time.sleep(0.05)
    finally:
        record = fly.close()
    sent = set_modes_in_tlog(tmp_path / "vehicle.tlog")
    print(f"MAVSDK {mavsdk.__version__}: start DO_SET_MODE {sent}, modes seen {sorted(modes)}, "
          f"finished at t = {finished_at:.1f} s sim, landed {landed}, "
          f"battery {battery.remaining_percent:.1f} %, health {health}")  # fmt: skip
    assert sent[0][1:] == (4.0, 4.0)  # PX4 AUTO, MISSION
    assert "MISSION" in modes and final_mode == "HOLD"  # MAVSDK's names of AUTO.MISSION/LOITER
    assert landed == "IN_AIR"
    # ready as MAVSDK sees it; no global-position health: no GPS is claimed underwater
    assert health.is_armable and health.is_local_position_ok and health.is_home_position_ok
    assert health.is_gyrometer_calibration_ok and not health.is_global_position_ok
    assert 0.0 < 100.0 - battery.remaining_percent < 5.0
    check_flight(record, record.metadata["events"])


# ----------------------------------------------------------------------------- MAVProxy
@needs_mavproxy
def test_mavproxy_flies_the_qgc_plan_and_shows_the_mission_complete(tmp_path):
    """MAVProxy reads no ``.plan``: the plan goes through :func:`load_plan` into the
    ``QGC WPL 110`` file ``wp load`` reads (the same five items)."""
    import signal

    plan = write_plan(tmp_path / "qgc.plan")
    wpl = tmp_path / "qgc.waypoints"
    wpl.write_text(wpl_text(load_plan(plan)))
    fly = Flying(tmp_path)
    mavproxy = None
    try:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        mavproxy = mavproxy_ground_station(fly.endpoint.port, tmp_path, env)
        send = mavproxy.send

        mavproxy.expect(r"Detected vehicle 1:1", 60)
        send(f"wp load {wpl}")
        mavproxy.expect(r"MISSION_ACK: TYPE_MISSION: ACCEPTED", 30)
        assert [i.command for i in fly.vehicle.mission.items] == [16, 178, 16, 19, 16]
        send("arm throttle")
        mavproxy.expect(r"COMPONENT_ARM_DISARM: ACCEPTED", 20)
        # MAVProxy 1.8's `mode MISSION` on PX4 passes pymavlink's px4_map tuple where a
        # float goes ("required argument is not a float"): its mission start here is
        # `long MISSION_START` (the command `mode 4` path is in test_vehicle_mavproxy.py)
        send("long MISSION_START 0 0")
        mavproxy.expect(r"MISSION_START: ACCEPTED", 20)
        mavproxy.expect(r"mission complete", 120)  # the vehicle's STATUSTEXT, shown by MAVProxy
        t_seen = fly.vehicle.state.time_s
        state = mavproxy_mission_state(mavproxy, tries=20, period_s=0.25)
        send("status HEARTBEAT")
        hb = mavproxy.expect(r"custom_mode : (\d+)", 20)
        send("exit")
    finally:
        if mavproxy is not None:
            mavproxy.stop(signal.SIGTERM)
        record = fly.close()
    print(
        f"MAVProxy: start MISSION_START 0 0, mission_state {state.group(1)}, "
        f"custom_mode {hb.group(1)}, finished seen at t = {t_seen:.1f} s sim"
    )
    assert int(state.group(1)) == M.MISSION_STATE_COMPLETE
    assert int(hb.group(1)) == 4 << 16 | 3 << 24  # AUTO.LOITER: HOLD
    check_flight(record, record.metadata["events"])
