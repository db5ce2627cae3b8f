"""MAVLink telemetry sink and HIL bridge: pure message mapping, loopback round trips.

Network: loopback only, socket timeouts <= 2 s. The fake autopilot is a thread speaking
MAVLink 2 through pymavlink's own parser, independent of telemetry.mavlink_link.
"""

from __future__ import annotations

import math
import socket
import threading
import time
import warnings

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from auvsim.cli.hil import run_hil
from auvsim.cli.main import main
from auvsim.physics.simulator import Simulator
from auvsim.runs.loop import STATE_CHANNELS
from telemetry.hil import (
    HilBridge,
    HilChannelMap,
    HilController,
    HilTimeoutWarning,
    command_from_controls,
    controls_from_message,
    hil_gps_fields,
    hil_sensor_fields,
    hil_state_quaternion_fields,
    isa_pressure_pa,
)
from telemetry.mavlink_link import MavlinkUnavailableWarning, MavlinkUrlError, parse_url
from telemetry.mavlink_sink import (
    ActuatorScaling,
    MavlinkSink,
    attitude_fields,
    depth_from_pressure_m,
    flat_earth_lat_lon,
    global_position_int_fields,
    local_position_ned_fields,
    scaled_pressure_fields,
    servo_output_raw_fields,
    vfr_hud_fields,
)
from telemetry.record import RunRecord
from tests.oracles import fossen_rotation, quat_xyzw_to_matrix

ORIGIN = (38.6916, -9.2160, 0.0)
ACCEPT_TIMEOUT_S = 30.0
SOCKET_TIMEOUT_S = 2.0


def make_row(**changes) -> dict:
    row = dict.fromkeys(STATE_CHANNELS, 0.0)
    row.update(changes)
    return row


def free_port(kind=socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ============================================================================ mapping
def test_attitude_fields_carry_euler_angles_and_body_rates():
    row = make_row(roll_rad=0.1, pitch_rad=-0.2, yaw_rad=3.5, p_rad_s=0.01, q_rad_s=-0.02)
    row["r_rad_s"] = 0.03
    f = attitude_fields(12.345, row)
    assert f["time_boot_ms"] == 12345
    assert (f["roll"], f["pitch"], f["rollspeed"], f["pitchspeed"], f["yawspeed"]) == (
        0.1,
        -0.2,
        0.01,
        -0.02,
        0.03,
    )
    assert f["yaw"] == pytest.approx(3.5 - 2 * math.pi)  # MAVLink yaw in [-pi, pi)


def test_local_position_ned_rotates_body_velocity_into_ned():
    # Heading east (yaw 90 deg) at u = 2 m/s: velocity 2 m/s east.
    f = local_position_ned_fields(
        0.0, make_row(north_m=5, east_m=-3, down_m=7, yaw_rad=math.pi / 2, u_m_s=2.0)
    )
    assert (f["x"], f["y"], f["z"]) == (5, -3, 7)
    assert (f["vx"], f["vy"], f["vz"]) == pytest.approx((0.0, 2.0, 0.0), abs=1e-12)
    # Nose up 30 deg at u = 1 m/s: climbing, v_down = -sin 30 deg; sway v = 1 heads east.
    f = local_position_ned_fields(0.0, make_row(pitch_rad=math.radians(30), u_m_s=1.0, v_m_s=1.0))
    assert (f["vx"], f["vy"], f["vz"]) == pytest.approx((math.cos(math.radians(30)), 1.0, -0.5))


# Independent reference: exact WGS84 geodetic <-> ECEF, the NED offset taken on the
# tangent plane at the origin (Hofmann-Wellenhof et al., GNSS, eqs. 10.x; Bowring iteration).
A, E2 = 6378137.0, 6.69437999014e-3


def geodetic_to_ecef(lat, lon, h):
    lat, lon = math.radians(lat), math.radians(lon)
    n = A / math.sqrt(1 - E2 * math.sin(lat) ** 2)
    return np.array(
        [
            (n + h) * math.cos(lat) * math.cos(lon),
            (n + h) * math.cos(lat) * math.sin(lon),
            (n * (1 - E2) + h) * math.sin(lat),
        ]
    )


def ecef_to_geodetic(xyz):
    x, y, z = xyz
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1 - E2))
    for _ in range(10):
        n = A / math.sqrt(1 - E2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - n
        lat = math.atan2(z, p * (1 - E2 * n / (n + h)))
    return math.degrees(lat), math.degrees(lon), h


def ned_to_geodetic(north, east, down, lat0, lon0, h0):
    la, lo = math.radians(lat0), math.radians(lon0)
    # Columns: north, east, down unit vectors in ECEF.
    rot = np.array(
        [
            [-math.sin(la) * math.cos(lo), -math.sin(lo), -math.cos(la) * math.cos(lo)],
            [-math.sin(la) * math.sin(lo), math.cos(lo), -math.cos(la) * math.sin(lo)],
            [math.cos(la), 0.0, -math.sin(la)],
        ]
    )
    return ecef_to_geodetic(geodetic_to_ecef(lat0, lon0, h0) + rot @ [north, east, down])


@pytest.mark.parametrize("origin", [ORIGIN, (-45.0, 170.0, 10.0), (0.0, 0.0, 0.0)])
@pytest.mark.parametrize("north, east", [(300.0, 0.0), (0.0, -300.0), (-212.0, 212.0)])
def test_flat_earth_lat_lon_matches_exact_wgs84_to_1e7_deg(origin, north, east):
    lat, lon = flat_earth_lat_lon(north, east, *origin)
    ref_lat, ref_lon, _ = ned_to_geodetic(north, east, 0.0, *origin)
    assert abs(lat - ref_lat) < 1e-7 and abs(lon - ref_lon) < 1e-7
    # ... and the integer degE7 fields of GLOBAL_POSITION_INT round the same value.
    f = global_position_int_fields(0.0, make_row(north_m=north, east_m=east), origin)
    assert abs(f["lat"] - ref_lat * 1e7) <= 1.5 and abs(f["lon"] - ref_lon * 1e7) <= 1.5


def test_global_position_depth_is_negative_altitude_and_heading_in_cdeg():
    f = global_position_int_fields(0.0, make_row(down_m=12.5, yaw_rad=-math.pi / 2), (0, 0, 3.0))
    assert f["alt"] == -9500 and f["relative_alt"] == -12500  # mm: 3 m AMSL origin
    assert f["hdg"] == 27000  # yaw -90 deg = heading 270 deg
    hud = vfr_hud_fields(make_row(down_m=12.5, u_m_s=1.5, thrust_n=750.0), 3.0)
    assert hud["alt"] == -9.5 and hud["heading"] == 0 and hud["throttle"] == 50
    assert hud["airspeed"] == hud["groundspeed"] == 1.5


def test_servo_output_scaling_of_fins_and_thrust():
    row = make_row(rudder_rad=math.radians(45), stern_rad=math.radians(-22.5), thrust_n=-250.0)
    f = servo_output_raw_fields(0.0, row)
    # 1500 us + 500 us * angle / 45 deg; thrust / 1500 N forward, / 500 N reverse.
    assert (f["servo1_raw"], f["servo2_raw"], f["servo3_raw"]) == (2000, 1250, 1250)
    f = servo_output_raw_fields(0.0, make_row(rudder_rad=math.radians(60), thrust_n=1200.0))
    assert (f["servo1_raw"], f["servo2_raw"], f["servo3_raw"]) == (2000, 1500, 1900)


def test_scaled_pressure_is_hydrostatic_and_inverts_to_depth():
    f = scaled_pressure_fields(0.0, make_row(down_m=10.0))
    assert f["press_abs"] == pytest.approx((101325.0 + 1025.0 * 9.81 * 10.0) / 100.0)
    assert depth_from_pressure_m(f["press_abs"] * 100.0) == pytest.approx(10.0)
    assert scaled_pressure_fields(0.0, make_row(down_m=-1.0))["press_abs"] == 1013.25


def test_bad_url_names_url_and_accepted_forms():
    for url in ("udp:127.0.0.1", "serial:/dev/ttyACM0", "udpout:127.0.0.1:99999", "tcp::5"):
        with pytest.raises(MavlinkUrlError, match="accepted forms") as info:
            parse_url(url)
        message = str(info.value)
        assert repr(url) in message and "udpout:HOST:PORT" in message and "tcp:HOST:PORT" in message
    assert str(parse_url("udpin:0.0.0.0:14550")) == "udpin:0.0.0.0:14550"


# ============================================================================ HIL mapping
def test_hil_sensor_level_vehicle_heading_east():
    row = make_row(yaw_rad=math.pi / 2, down_m=10.0, q_rad_s=0.05)
    f = hil_sensor_fields(1.5, row, ORIGIN, (0.27, -0.01, 0.34))
    assert f["time_usec"] == 1_500_000
    assert (f["xacc"], f["yacc"], f["zacc"]) == pytest.approx((0, 0, -9.81), abs=1e-12)
    assert f["ygyro"] == 0.05
    # Body x points east, body y south: field (N, E, D) = (0.27, -0.01, 0.34) -> (E, -N, D).
    assert (f["xmag"], f["ymag"], f["zmag"]) == pytest.approx((-0.01, -0.27, 0.34))
    assert f["pressure_alt"] == -10.0
    # ISA at -10 m: 101325 (1 + 2.25577e-4)^5.25588 Pa = 1014.45 hPa.
    assert f["abs_pressure"] == pytest.approx(1014.45, abs=0.01)
    assert isa_pressure_pa(11000.0) == pytest.approx(22632, rel=1e-3)  # ICAO table


def test_hil_gps_velocity_and_course():
    f = hil_gps_fields(0.0, make_row(yaw_rad=math.radians(135), u_m_s=2.0), ORIGIN)
    assert f["fix_type"] == 3 and f["vel"] == 200 and f["cog"] == 13500
    assert (f["vn"], f["ve"], f["vd"]) == (-141, 141, 0)


def test_hil_quaternion_is_fossen_rotation():
    angles = (0.3, -0.4, 2.5)
    row = make_row(roll_rad=angles[0], pitch_rad=angles[1], yaw_rad=angles[2])
    w, x, y, z = hil_state_quaternion_fields(0.0, row)["attitude_quaternion"]
    rot = quat_xyzw_to_matrix(np.array([x, y, z, w]))
    np.testing.assert_allclose(rot, fossen_rotation(*angles), atol=1e-12)


def test_actuator_messages_map_through_channel_map_and_scaling():
    mav = mavlink.MAVLink(None)
    controls = [0.0] * 16
    controls[1], controls[2], controls[3] = 0.5, 0.2, -0.4  # elevator, rudder, throttle
    msg = mav.hil_actuator_controls_encode(0, controls, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 0)
    values, armed = controls_from_message(msg)
    rudder, stern, thrust = command_from_controls(values, armed)
    # Rudder sign flipped (PX4 yaw right = negative INFANTE rudder), 45 deg full scale;
    # thrust -0.4 * 500 N reverse.
    assert (rudder, stern, thrust) == pytest.approx((math.radians(-9), math.radians(22.5), -200))
    disarmed = mav.hil_actuator_controls_encode(0, controls, 0, 0)
    assert command_from_controls(*controls_from_message(disarmed))[2] == 0.0
    # PWM: servo1 rudder, servo2 stern, servo3 thrust with a custom map; 0 = keep previous.
    pwm = mav.servo_output_raw_encode(0, 0, 1750, 0, 2000, 0, 0, 0, 0, 0)
    cmap = HilChannelMap(rudder=0, stern=1, thrust=2, rudder_sign=1.0)
    cmd = command_from_controls(*controls_from_message(pwm), cmap, previous=(0, 0.1, 0))
    assert cmd == pytest.approx((math.radians(22.5), 0.1, 1500.0))
    # The sink's PWM scaling and the bridge's inverse agree.
    scaling = ActuatorScaling()
    row = make_row(rudder_rad=0.3, stern_rad=-0.2, thrust_n=600.0)
    out = servo_output_raw_fields(0.0, row, scaling)
    echo = mav.servo_output_raw_encode(0, 0, *[out[f"servo{i}_raw"] for i in range(1, 9)])
    back = command_from_controls(*controls_from_message(echo), cmap, scaling)
    assert back == pytest.approx((0.3, -0.2, 600.0), abs=scaling.fin_limit_rad / 500)


# ============================================================================ loopback
def listener(port):
    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="common")


def drain(connection, timeout_s=0.5):
    messages = []
    while (m := connection.recv_match(blocking=True, timeout=timeout_s)) is not None:
        messages.append(m)
    return messages


def test_sink_udp_round_trip_decodes_the_row_at_the_configured_rate():
    port = free_port()
    gcs = listener(port)
    row = make_row(
        north_m=12.0, east_m=-7.5, down_m=4.25, roll_rad=0.05, pitch_rad=-0.1, yaw_rad=1.2
    )
    row.update(u_m_s=1.9, v_m_s=0.1, w_m_s=-0.05, r_rad_s=0.02, rudder_rad=0.1, thrust_n=300.0)
    try:
        with MavlinkSink(f"udpout:127.0.0.1:{port}", system_id=7, rate_hz=5.0) as sink:
            for k in range(150):  # 1.5 s of sim time at 100 Hz
                sink.log_row(k * 0.01, row)
        messages = drain(gcs)
    finally:
        gcs.close()
    kinds = [m.get_type() for m in messages]
    assert kinds.count("HEARTBEAT") == 2  # t = 0 and 1 s
    assert kinds.count("ATTITUDE") == 8  # 5 Hz over [0, 1.5) s
    assert {m.get_srcSystem() for m in messages} == {7}
    by_type = {m.get_type(): m for m in messages}
    hb = by_type["HEARTBEAT"]
    assert hb.type == mavlink.MAV_TYPE_SUBMARINE
    att = by_type["ATTITUDE"]
    assert (att.roll, att.pitch, att.yaw) == pytest.approx((0.05, -0.1, 1.2), rel=1e-6)
    assert att.time_boot_ms == 1400
    lp = by_type["LOCAL_POSITION_NED"]
    assert (lp.x, lp.y, lp.z) == pytest.approx((12.0, -7.5, 4.25), rel=1e-6)
    gp = by_type["GLOBAL_POSITION_INT"]
    assert gp.relative_alt == -4250
    ref_lat, ref_lon, _ = ned_to_geodetic(12.0, -7.5, 0.0, *ORIGIN)
    assert abs(gp.lat / 1e7 - ref_lat) < 1e-7 and abs(gp.lon / 1e7 - ref_lon) < 1e-7
    servo = by_type["SERVO_OUTPUT_RAW"]
    assert (servo.servo1_raw, servo.servo3_raw) == (1500 + round(500 * 0.1 / (math.pi / 4)), 1600)
    assert depth_from_pressure_m(by_type["SCALED_PRESSURE"].press_abs * 100) == pytest.approx(
        4.25, abs=1e-3
    )


def test_sink_udpin_answers_the_ground_station_that_spoke_first():
    port = free_port()
    with MavlinkSink(f"udpin:127.0.0.1:{port}") as sink:
        sink.log_row(0.0, make_row())  # nobody to send to yet: dropped
        gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", dialect="common")
        try:
            gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            time.sleep(0.05)
            sink.log_row(0.1, make_row(down_m=3.0))
            messages = drain(gcs)
        finally:
            gcs.close()
    assert [m.get_type() for m in sink.received] == ["HEARTBEAT"]
    assert [m.z for m in messages if m.get_type() == "LOCAL_POSITION_NED"] == [3.0]


def test_sink_unreachable_endpoint_warns_once_and_keeps_going():
    port = free_port()  # nobody listens: ICMP port unreachable on loopback
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with MavlinkSink(f"udpout:127.0.0.1:{port}") as sink:
            for k in range(40):
                sink.log_row(k * 0.1, make_row())
        with MavlinkSink(f"tcp:127.0.0.1:{free_port(socket.SOCK_STREAM)}") as sink:
            for k in range(5):
                sink.log_row(k * 0.1, make_row())
    unavailable = [w for w in caught if issubclass(w.category, MavlinkUnavailableWarning)]
    assert len(unavailable) == 2, [str(w.message) for w in caught]
    assert "udpout:127.0.0.1" in str(unavailable[0].message)
    assert unavailable[0].filename == __file__  # points at the caller, not at pymavlink


class FakeAutopilot(threading.Thread):
    """A PX4-like TCP server: answers the first ``answers`` HIL_SENSOR messages (default
    all) with fixed HIL_ACTUATOR_CONTROLS, then falls silent."""

    def __init__(self, controls=None, answers=None):
        super().__init__(daemon=True)
        self.server = socket.create_server(("127.0.0.1", 0))
        # accept() waits while `main` imports every command module (seconds on a loaded
        # 2-core machine); still bounded
        self.server.settimeout(ACCEPT_TIMEOUT_S)
        self.port = self.server.getsockname()[1]
        self.controls = controls or [0.0] * 16
        self.answers = math.inf if answers is None else answers
        self.sensors = []
        self.received = []
        self.stop = threading.Event()

    def run(self):
        mav = mavlink.MAVLink(None, 1, 1)
        mav.robust_parsing = True
        try:
            conn, _ = self.server.accept()
        except TimeoutError:
            return
        conn.settimeout(0.2)
        with conn:
            while not self.stop.is_set():
                try:
                    data = conn.recv(65535)
                except TimeoutError:
                    continue
                except OSError:
                    return
                if not data:
                    return
                for msg in mav.parse_buffer(data) or []:
                    self.received.append(msg.get_type())
                    if msg.get_type() == "HIL_SENSOR":
                        self.sensors.append(msg)
                        if len(self.sensors) <= self.answers:
                            reply = mav.hil_actuator_controls_encode(
                                msg.time_usec, self.controls, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 0
                            )
                            conn.sendall(reply.pack(mav))

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.join(SOCKET_TIMEOUT_S)
        self.server.close()


def test_hil_command_closes_the_loop_through_a_fake_autopilot(tmp_path, capsys):
    controls = [0.0] * 16
    controls[1], controls[2], controls[3] = -0.1, 0.2, 0.5  # elevator, rudder, throttle
    with FakeAutopilot(controls) as autopilot:
        argv = ["hil", "--autopilot", f"tcp:127.0.0.1:{autopilot.port}", "--duration", "3"]
        argv += ["--lockstep", "--timeout", "1", "--out", str(tmp_path)]
        assert main(argv) == 0
    out = capsys.readouterr().out
    assert "fail-safe steps      0 of 31" in out
    record = RunRecord.load(tmp_path / "hil.npz")
    assert record.metadata["outcome"] == "completed" and record.metadata["replies"] == 31
    assert len(record) == 31 and math.isclose(record["t_s"][-1], 3.0)
    # Lockstep: every step's command is the mapped reply to that step's HIL_SENSOR.
    assert np.all(record["rudder_cmd_rad"] == pytest.approx(math.radians(-9.0)))
    assert np.all(record["stern_cmd_rad"] == pytest.approx(math.radians(-4.5)))
    assert np.all(record["thrust_cmd_n"] == pytest.approx(750.0))
    assert np.all(record["hil_link_ok"] == 1.0)
    # The fin servo (first order, 0.2 s) has reached the command after 3 s.
    assert record["rudder_rad"][-1] == pytest.approx(math.radians(-9.0), abs=1e-5)
    # What the autopilot saw: sim-time stamps 0.1 s apart, level specific force.
    stamps = [m.time_usec for m in autopilot.sensors]
    assert stamps == [100_000 * k for k in range(31)]
    assert autopilot.sensors[0].zacc == pytest.approx(-9.81, abs=1e-3)
    assert "HIL_GPS" in autopilot.received and "HEARTBEAT" in autopilot.received


def test_silent_autopilot_gives_one_warning_fail_safe_and_a_complete_record(tmp_path):
    controls = [0.0] * 16
    controls[2], controls[3] = 0.2, 0.5
    with FakeAutopilot(controls, answers=5) as autopilot:
        bridge = HilBridge(
            f"tcp:127.0.0.1:{autopilot.port}", lockstep=True, timeout_s=0.3, failsafe="zero"
        )
        with pytest.warns(HilTimeoutWarning, match="silent") as caught:
            record = run_hil(
                bridge, 2.0, sim=Simulator(), realtime=False, record_path=tmp_path / "h.npz"
            )
    assert len([w for w in caught if w.category is HilTimeoutWarning]) == 1
    saved = RunRecord.load(tmp_path / "h.npz")
    assert saved.metadata["outcome"] == "completed" and len(saved) == 21 == len(record)
    assert saved.metadata["silent_steps"] == 16 and saved.metadata["replies"] == 5
    # Five answered steps, then fail-safe "zero": fins and thrust 0 until the end.
    assert saved["hil_link_ok"].tolist() == [1.0] * 5 + [0.0] * 16
    assert saved["rudder_cmd_rad"][:5] == pytest.approx([math.radians(-9.0)] * 5)
    assert saved["thrust_cmd_n"][:5] == pytest.approx([750.0] * 5)
    assert np.all(saved["rudder_cmd_rad"][5:] == 0.0) and np.all(saved["thrust_cmd_n"][5:] == 0.0)


def test_hil_real_time_run_and_unreachable_autopilot(tmp_path, capsys):
    controls = [0.0] * 16
    controls[2] = 0.2
    with FakeAutopilot(controls) as autopilot:
        argv = ["hil", "--autopilot", f"tcp:127.0.0.1:{autopilot.port}", "--duration", "0.5"]
        assert main([*argv, "--rate", "50", "--out", str(tmp_path)]) == 0
    record = RunRecord.load(tmp_path / "hil.npz")
    assert len(record) == 26 and record.metadata["lockstep"] is False
    # Free running: replies arrive a step or so late, then every command is the mapped one.
    assert record.metadata["replies"] > 0 and record["rudder_cmd_rad"][-1] == pytest.approx(
        math.radians(-9.0)
    )
    port = free_port(socket.SOCK_STREAM)  # nobody listens
    assert (
        main(
            ["hil", "--autopilot", f"tcp:127.0.0.1:{port}", "--duration", "0.2"]
            + ["--out", str(tmp_path)]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert (
        out.count("warning") == 2 and "link is down" in out and "fail-safe steps      3 of 3" in out
    )


class ManualClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_non_lockstep_timeout_holds_last_command_and_recovers():
    """Free-running bridge on UDP; the test plays the autopilot by hand, the clock is fake."""
    autopilot = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    autopilot.bind(("127.0.0.1", 0))
    autopilot.settimeout(SOCKET_TIMEOUT_S)
    mav = mavlink.MAVLink(None, 1, 1)
    clock = ManualClock()
    url = f"udpout:127.0.0.1:{autopilot.getsockname()[1]}"
    bridge = HilBridge(url, timeout_s=0.5, failsafe="hold", clock=clock)
    controller = HilController(bridge, lambda: make_row(u_m_s=2.0))

    def reply(rudder_output):
        controls = [0.0] * 16
        controls[2] = rudder_output
        msg = mav.hil_actuator_controls_encode(0, controls, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 0)
        autopilot.sendto(msg.pack(mav), bridge_address)

    try:
        assert controller(0.0, np.zeros(3)) == 0.0  # nothing heard yet, within the timeout
        _, bridge_address = autopilot.recvfrom(65535)
        reply(0.5)
        assert _wait_for(lambda: controller(0.1, None)) == pytest.approx(math.radians(-22.5))
        assert bridge.link_ok
        clock.now = 0.6  # silent for longer than the timeout: hold the last command
        with pytest.warns(HilTimeoutWarning, match="holding last command"):
            assert controller(0.2, None) == pytest.approx(math.radians(-22.5))
        assert not bridge.link_ok and bridge.silent_steps == 1
        clock.now = 5.0
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no second warning
            controller(0.3, None)
            reply(-1.0)  # the autopilot is back: the fail-safe ends
            assert _wait_for(lambda: (controller(0.4, None), bridge.link_ok)[1])
        assert controller.command[0] == pytest.approx(math.radians(45.0))
    finally:
        bridge.close()
        autopilot.close()


def _wait_for(poll, attempts=200):
    """Call ``poll`` until it returns a truthy value or ``attempts`` run out (loopback lag)."""
    value = poll()
    for _ in range(attempts):
        if value:
            return value
        time.sleep(0.005)
        value = poll()
    return value


def test_hil_bad_autopilot_url_is_one_line_error(tmp_path, capsys):
    assert main(["hil", "--autopilot", "com3", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "'com3'" in err and "udpout:HOST:PORT" in err and "Traceback" not in err
