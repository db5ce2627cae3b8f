"""The simulated INFANTE as a MAVLink vehicle, through pymavlink ground stations on loopback.

The vehicle flies in a thread at ``SPEED_FACTOR`` x real time (bounded waits in wall
time; every check of an effect reads the vehicle's own record after it stopped).
"""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from auvsim.runs.gcs_vehicle import SimulatedVehicle, run_vehicle, vehicle_endpoint
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import item_from_ned_m
from telemetry.gcs.vehicle_endpoint import signing_key_from_passphrase
from telemetry.mavlink.geodesy import water_pressure_pa
from telemetry.record import RunRecord

M = mavlink
SPEED_FACTOR = 40.0
WAIT_S = 5.0  # longest wall-clock wait for one reply
CUSTOM = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


@contextmanager
def flying(tmp_path=None, speed_factor=SPEED_FACTOR, vehicle_kw=None, url="udpin:127.0.0.1:0",
           **endpoint_kw):  # fmt: skip
    """A vehicle flying in a thread; yields a namespace with ``port``, ``vehicle``,
    ``endpoint`` and, after the block, ``record``."""
    vehicle = SimulatedVehicle(start_position_ned_m=(0.0, 0.0, 10.0), **(vehicle_kw or {}))
    if tmp_path is not None:
        endpoint_kw.setdefault("tlog_path", tmp_path / "vehicle.tlog")
    endpoint = vehicle_endpoint(vehicle, url, **endpoint_kw)
    stop = threading.Event()
    box = SimpleNamespace(vehicle=vehicle, endpoint=endpoint, port=endpoint.port, record=None)

    def fly():
        try:
            box.record = run_vehicle(vehicle, endpoint, speed_factor=speed_factor,
                                     should_stop=stop.is_set)  # fmt: skip
        except BaseException as exc:  # surfaced in the test thread below
            box.error = exc

    thread = threading.Thread(target=fly, daemon=True)
    thread.start()
    try:
        yield box
    finally:
        stop.set()
        thread.join(20.0)
        endpoint.close()
    assert not thread.is_alive(), "the vehicle did not stop"
    assert getattr(box, "error", None) is None, box.error
    assert box.record.metadata["outcome"] == "completed"


class Gcs:
    """A pymavlink ground station talking to the vehicle's UDP port."""

    def __init__(self, port, system_id=255, key=None, scheme="udpout"):
        self.conn = mavutil.mavlink_connection(
            f"{scheme}:127.0.0.1:{port}", source_system=system_id, source_component=190
        )
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.mav = self.conn.mav
        self.heartbeat()

    def heartbeat(self):
        self.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def wait(self, kind, cond=lambda m: True, timeout_s=WAIT_S):
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=left)
            if msg is not None and cond(msg):
                return msg
        return None

    def command(self, command, *params, use_int=False, timeout_s=WAIT_S):
        """COMMAND_LONG (or COMMAND_INT) -> the COMMAND_ACK's result (None: no answer)."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        if use_int:
            self.mav.command_int_send(1, 1, 0, command, 0, 0, *p[:4], int(p[4]), int(p[5]), p[6])
        else:
            self.mav.command_long_send(1, 1, command, 0, *p)
        ack = self.wait("COMMAND_ACK", lambda m: m.command == command, timeout_s)
        return None if ack is None else ack.result

    def close(self):
        self.conn.close()


def wait_sim(box, t_s, timeout_s=30.0):
    """Wait until the vehicle's simulated time reaches ``t_s`` (bounded in wall time)."""
    deadline = time.monotonic() + timeout_s
    while box.vehicle.state.time_s < t_s:
        assert time.monotonic() < deadline, f"vehicle stuck at {box.vehicle.state.time_s} s"
        time.sleep(0.02)


def at(record, t_s):
    return int(np.searchsorted(record["t_s"], t_s))


# ----------------------------------------------------------------------------- identity
def test_identity_messages_and_water_pressure_at_depth():
    with flying() as box:
        gcs = Gcs(box.port)
        hb = gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
        assert hb.type == M.MAV_TYPE_SUBMARINE and hb.custom_mode == ident.MODE_HOLD
        assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
        version = gcs.wait("AUTOPILOT_VERSION")
        assert version.capabilities == ident.CAPABILITIES
        assert gcs.command(M.MAV_CMD_GET_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
        home = gcs.wait("HOME_POSITION")
        assert (home.latitude, home.longitude) == (386916000, -92160000)
        status = gcs.wait("SYS_STATUS")
        assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        # one sequence number per frame: a ground station counts no link loss on loopback
        seqs = [gcs.wait("ATTITUDE").get_seq()]
        while len(seqs) < 60:
            msg = gcs.conn.recv_match(blocking=True, timeout=WAIT_S)
            if msg is not None and msg.get_srcSystem() == 1:
                seqs.append(msg.get_seq())
        assert np.all(np.diff(seqs) % 256 == 1), seqs
        pressure = gcs.wait("SCALED_PRESSURE")
        depth = gcs.wait("LOCAL_POSITION_NED").z
        assert pressure.press_abs == pytest.approx(
            water_pressure_pa(depth, 1025.0, 9.81) / 100, abs=0.05
        )
        assert pressure.press_abs == pytest.approx(1013.25 + 1025 * 9.81 * 10 / 100, abs=0.5)
        gcs.close()


# ----------------------------------------------------------------------------- commands
def test_heading_and_depth_commands_are_flown_and_refusals_change_nothing():
    with flying() as box:
        gcs = Gcs(box.port)
        # refused: nothing changes
        assert gcs.command(M.MAV_CMD_CONDITION_YAW, 400) == M.MAV_RESULT_DENIED
        assert gcs.wait("STATUSTEXT", lambda m: "0..360" in m.text) is not None
        assert gcs.command(M.MAV_CMD_DO_CHANGE_ALTITUDE, -500, 3) == M.MAV_RESULT_DENIED
        assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 0, 9.0) == M.MAV_RESULT_DENIED
        assert gcs.command(M.MAV_CMD_NAV_TAKEOFF, use_int=True) == M.MAV_RESULT_UNSUPPORTED
        assert gcs.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_DENIED  # no mission
        t_refused = box.vehicle.state.time_s
        # accepted: heading 90 deg by COMMAND_LONG, depth 15 m by position target (z only)
        assert gcs.command(M.MAV_CMD_CONDITION_YAW, 90, 0, 0, 0) == M.MAV_RESULT_ACCEPTED
        gcs.mav.set_position_target_local_ned_send(
            0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b0000_1101_1111_1011, 0, 0, 15.0, 0, 0, 0, 0, 0, 0,
            0, 0,
        )  # fmt: skip
        hb = gcs.wait("HEARTBEAT", lambda m: m.custom_mode == ident.MODE_HEADING_DEPTH)
        assert hb is not None
        t_cmd = box.vehicle.state.time_s
        wait_sim(box, t_cmd + 120.0)
        # relative turn by COMMAND_INT: 45 deg counter-clockwise -> 45 deg
        assert gcs.command(M.MAV_CMD_CONDITION_YAW, 45, 0, -1, 1, use_int=True) == 0
        t_turn = box.vehicle.state.time_s
        wait_sim(box, t_turn + 90.0)
        gcs.close()
    r = box.record
    k = at(r, t_refused)
    assert r["yaw_desired_rad"][k] == 0.0 and r["depth_desired_m"][k] == 10.0
    assert r["speed_desired_m_s"][k] == 2.0
    # the step before the relative turn took effect (the ack arrives later in sim time)
    k = int(np.argmax(np.isclose(r["yaw_desired_rad"], math.radians(45.0)))) - 1
    assert at(r, t_cmd) + 1000 < k <= at(r, t_turn)
    assert math.degrees(r["yaw_rad"][k]) == pytest.approx(90.0, abs=1.0)
    assert r["down_m"][k] == pytest.approx(15.0, abs=0.3)
    window = slice(at(r, t_turn - 30.0), k)
    assert np.ptp(r["down_m"][window]) < 0.2  # held, not passing through
    assert math.degrees(r["yaw_rad"][-1]) == pytest.approx(45.0, abs=1.0)
    assert r["down_m"][-1] == pytest.approx(15.0, abs=0.3)


def test_arm_disarm_mode_speed_and_message_interval():
    with flying() as box:
        gcs = Gcs(box.port)
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, use_int=True) == 0
        assert gcs.wait("HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        t_disarm = box.vehicle.state.time_s
        wait_sim(box, t_disarm + 20.0)
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 3) == M.MAV_RESULT_DENIED
        assert gcs.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 42) == M.MAV_RESULT_DENIED
        heading_depth = ident.px4_main_sub(ident.MODE_HEADING_DEPTH)  # PX4 OFFBOARD: 6, 0
        assert gcs.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, *heading_depth) == 0
        assert gcs.wait("HEARTBEAT", lambda m: m.custom_mode == ident.MODE_HEADING_DEPTH)
        # a new speed is synthesised before the ACK (~4 s on a loaded 2-core machine)
        assert gcs.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 2.5, use_int=True, timeout_s=30) == 0
        t_speed = box.vehicle.state.time_s
        # SET_MESSAGE_INTERVAL: ATTITUDE at 40 Hz (25 ms), then off
        attitude = M.MAVLINK_MSG_ID_ATTITUDE
        assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, 25_000) == 0
        assert box.endpoint.interval_s(attitude) == pytest.approx(0.025)
        gcs.conn.recv_match(type="ATTITUDE", blocking=True, timeout=1.0)
        start, n = time.monotonic(), 0
        while time.monotonic() - start < 1.0:
            n += gcs.conn.recv_match(type="ATTITUDE", blocking=True, timeout=0.2) is not None
        assert n > 20  # 40 Hz asked, 10 Hz by default
        assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, -1) == 0
        assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000) == M.MAV_RESULT_DENIED
        assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, 9999) == M.MAV_RESULT_DENIED
        while gcs.conn.recv_match(type="ATTITUDE", blocking=False) is not None:
            pass  # drain what was sent before
        time.sleep(0.3)
        while gcs.conn.recv_match(blocking=False) is not None:
            pass
        assert gcs.wait("ATTITUDE", timeout_s=0.6) is None
        wait_sim(box, t_speed + 150.0)
        gcs.close()
    r = box.record
    k = at(r, t_disarm + 19.0)
    assert r["armed"][k] == 0 and r["thrust_n"][k] == pytest.approx(0.0, abs=1.0)
    assert r["u_m_s"][k] < 1.2  # coasting down from 2 m/s
    assert r["u_m_s"][-1] == pytest.approx(2.5, abs=0.05)
    assert r["speed_desired_m_s"][-1] == 2.5 and r["armed"][-1] == 1


# ----------------------------------------------------------------------------- parameters
def test_parameters_list_set_and_the_synthesis_refusal():
    with flying() as box:
        gcs = Gcs(box.port)
        gcs.mav.param_request_list_send(1, 1)
        names = set()
        while len(names) < 9 and (m := gcs.wait("PARAM_VALUE")) is not None:
            names.add(m.param_id)
        assert {"NHSF_WSU", "NHSF_GAMMA", "NHSF_ORDER", "GUID_XI_M", "SR_TELEM_HZ"} <= names
        law_before = box.vehicle.steering
        gcs.mav.param_set_send(1, 1, b"NHSF_WSU", 5.0, M.MAV_PARAM_TYPE_REAL32)
        wsu = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "NHSF_WSU", timeout_s=30)
        assert wsu.param_value == 5.0  # (synthesised before the answer: ~4 s when loaded)
        gcs.mav.param_set_send(1, 1, b"NHSF_GAMMA", 0.0005, M.MAV_PARAM_TYPE_REAL32)
        kept = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "NHSF_GAMMA")
        text = gcs.wait("STATUSTEXT", lambda m: "NHSF_GAMMA" in m.text)
        assert kept.param_value == 1.0 and "refused: < gamma_min" in text.text
        assert float(text.text.split()[-1]) > 0.0005  # gamma_min of the W_su = 5 design
        gcs.mav.param_request_read_send(1, 1, b"NHSF_GAMMA", -1)
        assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "NHSF_GAMMA").param_value == 1.0
        gcs.mav.param_set_send(1, 1, b"SR_TELEM_HZ", 2.0, M.MAV_PARAM_TYPE_REAL32)
        assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "SR_TELEM_HZ").param_value == 2.0
        assert box.endpoint.interval_s(M.MAVLINK_MSG_ID_ATTITUDE) == 0.5
        assert gcs.command(M.MAV_CMD_CONDITION_YAW, 30) == 0
        wait_sim(box, box.vehicle.state.time_s + 5.0)
        gcs.close()
    law = box.vehicle.steering
    assert law is not law_before and law.synthesis.gamma == 1.0
    # the paper's first-order gain for W_su = 5 (docs/design.md §4): [-1.0015, 1.0439, 0.2]
    assert law.synthesis.linear_gain == pytest.approx([-1.0015, 1.0439, 0.2], abs=2e-3)
    assert box.record.metadata["params"]["NHSF_WSU"] == 5.0
    name, value, _ = box.record.metadata["params_refused"][0]
    assert name == "NHSF_GAMMA" and value == pytest.approx(0.0005)  # float32 on the wire


# ----------------------------------------------------------------------------- missions
SQUARE = [(120.0, 0.0, 10.0), (120.0, 120.0, 14.0), (0.0, 120.0, 10.0)]


def upload(gcs, items, timeout_s=WAIT_S):
    gcs.mav.mission_count_send(1, 1, len(items))
    while (m := gcs.wait(["MISSION_REQUEST_INT", "MISSION_ACK"], timeout_s=timeout_s)) is not None:
        if m.get_type() == "MISSION_ACK":
            return m.type
        gcs.mav.send(items[m.seq].to_item_int(1, 1))
    return None


def download(gcs):
    gcs.mav.mission_request_list_send(1, 1)
    count = gcs.wait("MISSION_COUNT").count
    got = []
    for seq in range(count):
        gcs.mav.mission_request_int_send(1, 1, seq)
        got.append(gcs.wait("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s))
    gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED)
    return got


def test_mission_upload_download_refusal_and_flight_through_every_waypoint():
    with flying() as box:
        origin = box.vehicle.origin
        items = [item_from_ned_m(k, p, origin) for k, p in enumerate(SQUARE)]
        gcs = Gcs(box.port)
        assert upload(gcs, items) == M.MAV_MISSION_ACCEPTED
        back = download(gcs)
        assert [(m.x, m.y, m.z, m.frame) for m in back] == [
            (round(i.lat_deg * 1e7), round(i.lon_deg * 1e7), pytest.approx(i.alt_m), i.frame)
            for i in items
        ]
        deep = [item_from_ned_m(k, p, origin) for k, p in enumerate([(50, 0, 10), (90, 0, 300)])]
        assert upload(gcs, deep) == M.MAV_MISSION_INVALID_PARAM7
        assert len(download(gcs)) == 3  # the accepted mission is still there
        assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 3) == M.MAV_RESULT_DENIED
        assert gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 0) == M.MAV_RESULT_ACCEPTED
        assert gcs.command(M.MAV_CMD_MISSION_START, 0, 0, use_int=True) == 0
        reached = []
        # bounded by simulated time from the start (three 120 m legs: ~190 s at 2 m/s), with
        # a wall cap for a vehicle that stopped: under load it falls far behind its 40x
        wall_cap, t_end = time.monotonic() + 600.0, box.vehicle.state.time_s + 400.0
        while len(reached) < 3 and box.vehicle.state.time_s < t_end:
            assert time.monotonic() < wall_cap, f"no progress: reached {reached}"
            if m := gcs.wait("MISSION_ITEM_REACHED", timeout_s=5):
                reached.append(m.seq)
        done = gcs.wait("MISSION_CURRENT", lambda m: m.mission_state == M.MISSION_STATE_COMPLETE)
        hb = gcs.wait("HEARTBEAT", lambda m: m.custom_mode == ident.MODE_HOLD)
        gcs.close()
    assert reached == [0, 1, 2]
    assert done.total == 3 and hb is not None
    r = box.record
    positions = np.column_stack([r["north_m"], r["east_m"], r["down_m"]])
    radius = box.vehicle.params["WP_RADIUS_M"]
    for point in SQUARE:
        assert np.linalg.norm(positions - point, axis=1).min() < radius
    events = [e["event"] for e in r.metadata["events"]]
    assert events[:1] == ["mission start"] and events[-1] == "mission complete"
    assert max(r["down_m"]) < 14.0 + 0.5  # the depth profile does not overshoot


# ----------------------------------------------------------------------------- signing
def test_signing_ignores_unsigned_and_wrongly_signed_commands_and_obeys_signed_ones():
    key = signing_key_from_passphrase("infante")
    with flying(signing_key=key) as box:
        unsigned = Gcs(box.port, system_id=250)
        wrong = Gcs(box.port, system_id=251, key=signing_key_from_passphrase("not it"))
        signed = Gcs(box.port, system_id=252, key=key)
        assert unsigned.command(M.MAV_CMD_CONDITION_YAW, 90, timeout_s=1.0) is None
        assert wrong.command(M.MAV_CMD_CONDITION_YAW, 90, timeout_s=1.0) is None
        assert box.vehicle.yaw_setpoint_rad == 0.0
        assert signed.command(M.MAV_CMD_CONDITION_YAW, 60) == M.MAV_RESULT_ACCEPTED
        hb = signed.wait("HEARTBEAT")
        assert hb.get_signed() if hasattr(hb, "get_signed") else hb._signed
        rejects = box.endpoint.stats.signature_rejects
        for gcs in (unsigned, wrong, signed):
            gcs.close()
    assert rejects >= 4  # two heartbeats and two commands
    assert box.record.metadata["link"]["signature_rejects"] >= 4
    assert box.vehicle.yaw_setpoint_rad == pytest.approx(math.radians(60))


# ----------------------------------------------------------------------------- robustness
def test_garbage_truncated_frames_half_uploads_and_two_ground_stations(tmp_path):
    with flying(tmp_path) as box:
        box.vehicle.mission.item_timeout_s = 0.3
        a, b = Gcs(box.port, system_id=255), Gcs(box.port, system_id=254)
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rng = np.random.default_rng(12)
        frame = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_CONDITION_YAW, 0, 90, 0, 0, 0, 0,
                                               0, 0).pack(M.MAVLink(None, 253, 1))  # fmt: skip
        for _ in range(50):
            raw.sendto(rng.integers(0, 256, rng.integers(1, 300)).astype(np.uint8).tobytes(),
                       ("127.0.0.1", box.port))  # fmt: skip
            raw.sendto(frame[: rng.integers(1, len(frame))], ("127.0.0.1", box.port))
            raw.sendto(bytes([0xFD, 0xFF, 0, 0]) + frame, ("127.0.0.1", box.port))
        # b starts an upload and walks away; a is told the vehicle is busy, then uploads
        b.mav.mission_count_send(1, 1, 3)
        assert b.wait("MISSION_REQUEST_INT") is not None
        items = [item_from_ned_m(k, p, box.vehicle.origin) for k, p in enumerate(SQUARE)]
        a.mav.mission_count_send(1, 1, 3)
        assert a.wait("MISSION_ACK").type == M.MAV_MISSION_DENIED
        assert b.wait("MISSION_ACK").type == M.MAV_MISSION_OPERATION_CANCELLED
        assert upload(a, items) == M.MAV_MISSION_ACCEPTED
        # both are answered, both get telemetry
        assert a.command(M.MAV_CMD_CONDITION_YAW, 30) == 0
        assert b.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == 0
        for gcs in (a, b):
            assert gcs.wait("HEARTBEAT", lambda m: m.get_srcSystem() == 1) is not None
        t_now = box.vehicle.state.time_s
        wait_sim(box, t_now + 5.0)
        stats = box.endpoint.stats
        for gcs in (a, b):
            gcs.close()
    assert stats.bad_frames >= 50
    assert box.vehicle.mission.uploads_abandoned == 1 and len(box.vehicle.mission.items) == 3
    assert box.record["t_s"][-1] > t_now + 5.0 - 0.2  # still flying
    # the .tlog holds both directions, readable by mavlogdump.py
    out = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types",
         "COMMAND_LONG,COMMAND_ACK,MISSION_ITEM_INT,HEARTBEAT", str(tmp_path / "vehicle.tlog")],
        capture_output=True, text=True, timeout=60, check=True,
    ).stdout  # fmt: skip
    assert "COMMAND_LONG" in out and "COMMAND_ACK" in out and "MISSION_ITEM_INT" in out
    assert "type : 12" in out and "type : 6" in out  # the vehicle's and the GCS' heartbeats


def test_tcp_ground_stations_connect_command_and_leave():
    with flying(url="tcpin:127.0.0.1:0") as box:
        first, second = Gcs(box.port, scheme="tcp"), Gcs(box.port, 254, scheme="tcp")
        for gcs in (first, second):
            assert gcs.wait("HEARTBEAT", lambda m: m.type == M.MAV_TYPE_SUBMARINE) is not None
        assert first.command(M.MAV_CMD_CONDITION_YAW, 45) == M.MAV_RESULT_ACCEPTED
        second.mav.param_request_read_send(1, 1, b"GUID_XI_M", -1)
        assert second.wait("PARAM_VALUE", lambda m: m.param_id == "GUID_XI_M").param_value == 10
        first.close()  # one leaves; the vehicle and the other go on
        wait_sim(box, box.vehicle.state.time_s + 2.0)
        assert second.command(M.MAV_CMD_CONDITION_YAW, 60) == M.MAV_RESULT_ACCEPTED
        assert len(box.endpoint.peers) == 1
        second.close()
    assert box.vehicle.yaw_setpoint_rad == pytest.approx(math.radians(60))


# ----------------------------------------------------------------------------- command line
def test_vehicle_command_flies_a_qgc_plan_as_planned(tmp_path, capsys):
    from auvsim.cli.main import main
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN, flat_earth_lat_lon

    waypoints = [(80.0, 0.0, 5.0), (80.0, 80.0, 8.0)]
    items = []
    for k, (north, east, down) in enumerate(waypoints):
        lat, lon = flat_earth_lat_lon(north, east, *DEFAULT_ORIGIN)
        items.append({"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
                      "doJumpId": k + 1, "params": [0, 0, 0, None, lat, lon, -down]})  # fmt: skip
    plan = tmp_path / "two.plan"
    plan.write_text(json.dumps({"fileType": "Plan", "version": 1, "groundStation": "QGC",
                                "mission": {"version": 2, "items": items}}))  # fmt: skip
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:  # a listening GCS
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(2.0)
        code = main(["vehicle", "--mission", str(plan), "--duration", "150", "--speed-factor",
                     "300", "--gcs", f"udpout:127.0.0.1:{gcs.getsockname()[1]}",
                     "--depth", "5", "--out", str(tmp_path / "out")])  # fmt: skip
        parsed = M.MAVLink(None).parse_buffer(gcs.recv(65535)) or []
    assert code == 0
    out = capsys.readouterr().out
    assert "stopped (duration)" in out and "vehicle.tlog" in out
    assert any(m.get_type() == "HEARTBEAT" and m.type == M.MAV_TYPE_SUBMARINE for m in parsed)
    r = RunRecord.load(tmp_path / "out" / "vehicle.npz")
    positions = np.column_stack([r["north_m"], r["east_m"], r["down_m"]])
    for point in waypoints:
        assert np.linalg.norm(positions - point, axis=1).min() < 5.0
    assert [e["event"] for e in r.metadata["events"]][-1] == "mission complete"
    assert (tmp_path / "out" / "vehicle.tlog").stat().st_size > 0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--gcs", "tcp:127.0.0.1:5760"], "udpin:HOST:PORT"),
        (["--gcs", "udpin:nonsense"], "tcpin:HOST:PORT (TCP server)"),
        (["--gcs", "udpout:127.0.0.1:0"], "udpout:HOST:PORT"),
        (["--speed-factor", "0"], "--speed-factor"),
        (["--system-id", "300"], "--system-id 300"),
    ],
)
def test_vehicle_command_bad_options_are_one_line_errors(argv, message, tmp_path, capsys):
    from auvsim.cli.main import main

    try:
        code = main(["vehicle", *argv, "--duration", "1", "--out", str(tmp_path)])  # bounded
    except SystemExit as exc:  # argparse type errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err.strip().splitlines()[-1]  # one line says what is wrong


def test_run_with_mavlink_is_paced_in_real_time_unless_no_pacing(tmp_path, monkeypatch):
    from auvsim.cli.main import main
    from auvsim.runs import pacing

    now, pacers = [0.0], []

    def fake_pacer(speed_factor):  # a wall clock that only sleeping advances
        pacer = real(speed_factor, clock=lambda: now[0],
                     sleep=lambda s: now.__setitem__(0, now[0] + s))  # fmt: skip
        pacers.append(pacer)
        return pacer

    real = pacing.Pacer
    monkeypatch.setattr(pacing, "Pacer", fake_pacer)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
        gcs.bind(("127.0.0.1", 0))
        url = f"udpout:127.0.0.1:{gcs.getsockname()[1]}"
        base = ["run", "steering", "--duration", "20", "--out", str(tmp_path), "--gcs", url]
        assert main(base) == 0
        assert len(pacers) == 1 and pacers[0].factor == 1.0
        assert now[0] == pytest.approx(20.0, abs=1e-6)  # 20 s simulated = 20 s of wall clock
        assert main([*base, "--speed-factor", "max"]) == 0
    assert len(pacers) == 1


def test_real_time_pacer_keeps_simulated_time_at_k_times_the_clock():
    from auvsim.runs.pacing import Pacer

    now = [100.0]
    pacer = Pacer(4.0, clock=lambda: now[0], sleep=lambda s: now.__setitem__(0, now[0] + s))
    for k in range(41):
        now[0] += 0.001  # computing one step costs 1 ms of wall time
        pacer(0.1 * k)
    assert now[0] - 100.0 == pytest.approx(4.0 / 4.0 + 0.001, abs=1e-9)
    restart = now[0]
    pacer(0.0)  # time going backwards: a new run restarts the schedule
    pacer(2.0)
    assert now[0] - restart == pytest.approx(0.5, abs=1e-9)


def test_vehicle_flies_its_scenario_path_until_a_ground_station_takes_over(tmp_path):
    from auvsim.cli.main import main

    out = tmp_path / "out"
    argv = ["vehicle", "path_straight", "--task", "--duration", "200", "--speed-factor", "1000",
            "--gcs", "udpin:127.0.0.1:0", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    r = RunRecord.load(out / "vehicle.npz")
    # path_straight: the 45 deg line through the origin, the vehicle starting 42 m off it
    cross_track = (r["east_m"] - r["north_m"]) / math.sqrt(2.0)
    assert abs(cross_track[0]) == pytest.approx(60 / math.sqrt(2.0), abs=0.1)
    assert np.abs(cross_track[r["t_s"] > 150.0]).max() < 0.5
    assert r.metadata["events"][0]["event"] == "task start"


def test_a_heading_command_ends_the_scenario_task():
    from auvsim.runs.tasks import YawSchedule
    from telemetry.gcs import commands as cmds

    vehicle = SimulatedVehicle(start_position_ned_m=(0.0, 0.0, 10.0))
    vehicle.fly_task(YawSchedule(lambda t: math.radians(30.0)))
    r = run_vehicle(vehicle, None, speed_factor=1e6, duration_s=60.0)
    assert math.degrees(r["yaw_rad"][-1]) == pytest.approx(30.0, abs=1.0)
    assert vehicle.custom_mode == ident.MODE_HEADING_DEPTH
    assert vehicle.apply(cmds.SetHeading(math.radians(90.0))) is None
    assert vehicle.task is None and vehicle.yaw_setpoint_rad == pytest.approx(math.pi / 2)
    r = run_vehicle(vehicle, None, speed_factor=1e6, duration_s=120.0)
    assert math.degrees(r["yaw_rad"][-1]) == pytest.approx(90.0, abs=1.0)


@pytest.mark.parametrize("fly_first_s", [0.0, 30.0])
def test_a_mission_whose_first_waypoint_is_the_start_position(fly_first_s):
    """QGC plans begin at home, the start position: at the start it is where the vehicle is,
    and after 30 s of cruising north (60 m) it lies behind the vehicle; the next waypoint is
    behind the start heading too. The path cannot then leave along the heading (a cusp):
    it starts along its first leg and the guidance turns the vehicle onto it."""
    from telemetry.gcs.mission import item_from_ned_m

    start = (0.0, 0.0, 10.0)
    vehicle = SimulatedVehicle(start_position_ned_m=start)
    if fly_first_s:
        run_vehicle(vehicle, None, speed_factor=1e6, duration_s=fly_first_s)
    points = [start, (-80.0, 0.0, 12.0)]  # the leg: straight behind the start heading
    vehicle.mission.set_items([item_from_ned_m(k, p, vehicle.origin) for k, p in enumerate(points)])
    assert vehicle.start_mission(0, 0) is None
    r = run_vehicle(vehicle, None, speed_factor=1e6, duration_s=400.0)
    reached = [e["seq"] for e in r.metadata["events"] if e["event"] == "reached"]
    assert reached == [0, 1] and r.metadata["events"][-1]["event"] == "mission complete"
    assert max(r.metadata["events"][-1]["closest_m"]) < 5.0  # WP_RADIUS_M default
