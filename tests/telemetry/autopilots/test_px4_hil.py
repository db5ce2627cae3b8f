"""PX4 HIL bridge (telemetry.autopilots.px4_hil): the HIL message mapping, and ``auvsim hil``
in lockstep on loopback against a fake PX4.

Network: loopback only, socket timeouts <= 2 s. The fake autopilot is a thread speaking
MAVLink 2 through pymavlink's own parser, independent of telemetry.mavlink.transport.
"""

from __future__ import annotations

import math
import socket
import threading
import time
import warnings

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from auvsim.cli.main import main
from auvsim.physics.simulator import Simulator
from auvsim.runs.hil import run_hil
from telemetry.autopilots.px4_hil import (
    AutopilotNotHeardError,
    HilBridge,
    HilTimeoutWarning,
    MessageSchedule,
)
from telemetry.autopilots.px4_hil_actuators import (
    HilChannelMap,
    command_from_controls,
    controls_from_message,
)
from telemetry.autopilots.px4_hil_messages import (
    hil_gps_fields,
    hil_sensor_fields,
    hil_state_quaternion_fields,
)
from telemetry.mavlink.geodesy import isa_pressure_pa
from telemetry.mavlink.messages import (
    ActuatorScaling,
    servo_output_raw_fields,
)
from telemetry.mavlink.transport import MavlinkUnavailableWarning, free_port
from telemetry.record import RunRecord
from tests.oracles import fossen_rotation, quat_xyzw_to_matrix

ORIGIN = (38.6916, -9.2160, 0.0)
ACCEPT_TIMEOUT_S = 30.0
SOCKET_TIMEOUT_S = 2.0


# ============================================================================ HIL mapping
def test_hil_sensor_level_vehicle_heading_east(make_row):
    row = make_row(yaw_rad=math.pi / 2, down_m=10.0, q_rad_s=0.05)
    f = hil_sensor_fields(1.5, row, ORIGIN, (0.27, -0.01, 0.34))
    assert f["time_usec"] == 1_500_000
    assert (f["xacc"], f["yacc"], f["zacc"]) == pytest.approx((0, 0, -9.80665), abs=1e-12)
    assert f["ygyro"] == 0.05
    # Body x points east, body y south: field (N, E, D) = (0.27, -0.01, 0.34) -> (E, -N, D).
    assert (f["xmag"], f["ymag"], f["zmag"]) == pytest.approx((-0.01, -0.27, 0.34))
    assert f["pressure_alt"] == -10.0
    # ISA at -10 m: 101325 (1 + 2.25577e-4)^5.25588 Pa = 1014.45 hPa.
    assert f["abs_pressure"] == pytest.approx(1014.45, abs=0.01)
    assert isa_pressure_pa(11000.0) == pytest.approx(22632, rel=1e-3)  # ICAO table


def test_hil_gps_velocity_and_course(make_row):
    f = hil_gps_fields(0.0, make_row(yaw_rad=math.radians(135), u_m_s=2.0), ORIGIN)
    assert f["fix_type"] == 3 and f["vel"] == 200 and f["cog"] == 13500
    assert (f["vn"], f["ve"], f["vd"]) == (-141, 141, 0)


def test_hil_quaternion_is_fossen_rotation(make_row):
    angles = (0.3, -0.4, 2.5)
    row = make_row(roll_rad=angles[0], pitch_rad=angles[1], yaw_rad=angles[2])
    w, x, y, z = hil_state_quaternion_fields(0.0, row)["attitude_quaternion"]
    rot = quat_xyzw_to_matrix(np.array([x, y, z, w]))
    np.testing.assert_allclose(rot, fossen_rotation(*angles), atol=1e-12)


def test_actuator_messages_map_through_channel_map_and_scaling(make_row):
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


class FakePx4(threading.Thread):
    """A PX4-like simulator_mavlink: a TCP *client* of the bridge that sends a HEARTBEAT and
    SET_MESSAGE_INTERVAL(HIL_STATE_QUATERNION, 5 ms) on connecting, stays quiet for the
    first ``boot`` HIL_SENSOR messages (booting), then answers each HIL_SENSOR with fixed
    HIL_ACTUATOR_CONTROLS, ``answers`` times (default forever)."""

    def __init__(self, port, controls=None, boot=0, answers=None):
        super().__init__(daemon=True)
        self.port = port
        self.controls = controls or [0.0] * 16
        self.boot = boot
        self.answers = math.inf if answers is None else answers
        self.sensors, self.gps, self.truth, self.acks = [], [], [], []
        self.received = []
        self.stop = threading.Event()

    def run(self):
        mav = mavlink.MAVLink(None, 1, 1)
        mav.robust_parsing = True
        deadline = time.monotonic() + ACCEPT_TIMEOUT_S
        while not self.stop.is_set():  # PX4 retries connect() until the simulator listens
            try:
                conn = socket.create_connection(("127.0.0.1", self.port), timeout=0.5)
                break
            except OSError:
                if time.monotonic() > deadline:
                    return
                time.sleep(0.05)
        else:
            return
        conn.settimeout(0.2)
        with conn:
            conn.sendall(mav.heartbeat_encode(12, 12, 0, 0, 0).pack(mav))
            request = mav.command_long_encode(
                0,
                0,
                mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
                5000,
                0,
                0,
                0,
                0,
                0,
            )
            conn.sendall(request.pack(mav))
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
                    kind = msg.get_type()
                    self.received.append(kind)
                    if kind == "HIL_GPS":
                        self.gps.append(msg)
                    elif kind == "HIL_STATE_QUATERNION":
                        self.truth.append(msg)
                    elif kind == "COMMAND_ACK":
                        self.acks.append((msg.command, msg.result))
                    elif kind == "HIL_SENSOR":
                        self.sensors.append(msg)
                        n = len(self.sensors) - self.boot
                        if 0 < n <= self.answers:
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


def test_hil_listens_holds_the_start_command_until_px4_answers_then_lockstep(tmp_path, capsys):
    controls = [0.0] * 16
    controls[1], controls[2], controls[3] = -0.1, 0.2, 0.5  # elevator, rudder, motor
    port = free_port(kind=socket.SOCK_STREAM)
    with FakePx4(port, controls, boot=5) as px4:
        argv = ["hil", "--autopilot", f"tcpin:127.0.0.1:{port}", "--duration", "3"]
        argv += [
            "--rate",
            "10",
            "--timeout",
            "1",
            "--out",
            str(tmp_path),
            "--connect-timeout",
            "20",
            "--profile",
        ]
        assert main(argv) == 0
    out = capsys.readouterr().out
    assert "fail-safe steps      0 of 31" in out
    assert "profile (per lockstep step, wall clock)" in out and "x real time" in out
    record = RunRecord.load(tmp_path / "hil.npz")
    meta = record.metadata
    # PX4 stays quiet for 5 sensor messages; its first reply may land an exchange or two
    # later on a loaded machine (the start-up exchanges do not wait).
    n0 = meta["startup_steps"]
    assert meta["outcome"] == "completed" and 5 <= n0 <= 8
    assert meta["started_at_s"] == pytest.approx(0.1 * n0) and 31 - n0 <= meta["replies"] <= 26
    # Start-up: the trim thrust of 2 m/s is held, fins 0; then every command is the mapped
    # reply (lockstep).
    trim = record["thrust_cmd_n"][0]
    assert trim > 0 and np.all(record["thrust_cmd_n"][:n0] == trim)
    assert record["hil_started"].tolist() == [0.0] * n0 + [1.0] * (31 - n0)
    assert np.all(record["rudder_cmd_rad"][n0:] == pytest.approx(math.radians(-9.0)))
    assert np.all(record["stern_cmd_rad"][n0:] == pytest.approx(math.radians(-4.5)))
    assert np.all(record["thrust_cmd_n"][n0:] == pytest.approx(750.0))
    # What PX4 saw: time_usec from 1 s (0 is rejected), 0.1 s apart; level specific force
    # (noisy: the default sensors are TYPICAL); HIL_GPS at 10 Hz of sim time at the surface;
    # ground truth at the interval PX4 asked for (5 ms: every exchange at 10 Hz), ACKed.
    assert [m.time_usec for m in px4.sensors] == [1_000_000 + 100_000 * k for k in range(31)]
    assert px4.sensors[0].zacc == pytest.approx(-9.81, abs=0.8)
    assert (
        len({m.xmag for m in px4.sensors}) == 31 and len({m.abs_pressure for m in px4.sensors}) > 10
    )
    assert len(px4.gps) == 31 and px4.gps[0].time_usec == 1_000_000
    assert len(px4.truth) >= 20 and px4.truth[-1].time_usec == 4_000_000
    assert (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_RESULT_ACCEPTED) in px4.acks
    assert "HEARTBEAT" in px4.received


def test_gps_only_at_the_surface_at_its_rate_and_schedule_follows_requests(make_row):
    schedule = MessageSchedule({1: 0.1, 2: None})
    due = [t for t in np.arange(0, 0.5, 0.004) if schedule.due(1, t)]
    assert due == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4], abs=0.004)
    assert not schedule.due(2, 0.0)
    assert not schedule.set_interval(mavlink.MAVLINK_MSG_ID_HIL_SENSOR, 1000)  # the clock
    schedule = MessageSchedule({mavlink.MAVLINK_MSG_ID_HIL_GPS: 0.1})
    assert schedule.set_interval(mavlink.MAVLINK_MSG_ID_HIL_GPS, 200_000)
    assert schedule.due(mavlink.MAVLINK_MSG_ID_HIL_GPS, 0.0)
    assert not schedule.due(mavlink.MAVLINK_MSG_ID_HIL_GPS, 0.1)
    assert schedule.set_interval(mavlink.MAVLINK_MSG_ID_HIL_GPS, -1)
    assert not schedule.due(mavlink.MAVLINK_MSG_ID_HIL_GPS, 1.0)
    # Submerged, no GPS; surfaced, GPS again.
    port = free_port(kind=socket.SOCK_STREAM)
    with FakePx4(port) as px4:
        bridge = HilBridge(f"tcpin:127.0.0.1:{port}", connect_timeout_s=20)
        bridge.connect()
        for k in range(20):
            bridge.send_state(k * 0.1, make_row(down_m=5.0 if k < 10 else 0.0))
        _wait_for(lambda: len(px4.sensors) == 20)
        bridge.close()
    assert len(px4.gps) == 10 and px4.gps[0].time_usec == 2_000_000


def test_silent_autopilot_gives_one_warning_fail_safe_and_a_complete_record(tmp_path):
    controls = [0.0] * 16
    controls[2], controls[3] = 0.2, 0.5
    port = free_port(kind=socket.SOCK_STREAM)
    with FakePx4(port, controls, answers=5):
        bridge = HilBridge(f"tcpin:127.0.0.1:{port}", timeout_s=0.3, connect_timeout_s=20)
        with pytest.warns(HilTimeoutWarning, match="silent") as caught:
            record = run_hil(bridge, 2.0, sim=Simulator(), record_path=tmp_path / "h.npz")
    assert len([w for w in caught if w.category is HilTimeoutWarning]) == 1
    saved = RunRecord.load(tmp_path / "h.npz")
    assert saved.metadata["outcome"] == "completed" and len(saved) == 21 == len(record)
    meta = saved.metadata
    # The first reply may arrive after the first (non-waiting) start-up exchanges; then
    # lockstep until the five answers are used up, and the fail-safe "zero" to the end.
    assert meta["replies"] == 5 and meta["startup_steps"] in (0, 1, 2)
    good = 21 - meta["silent_steps"]  # replies may arrive in batches on a loaded machine
    assert meta["startup_steps"] + 1 <= good <= meta["startup_steps"] + 6
    assert saved["hil_link_ok"].tolist() == [1.0] * good + [0.0] * (21 - good)
    started = np.flatnonzero(saved["hil_started"])[0]
    assert saved["rudder_cmd_rad"][started:good] == pytest.approx(
        [math.radians(-9.0)] * (good - started)
    )
    assert np.all(saved["rudder_cmd_rad"][good:] == 0.0)
    assert np.all(saved["thrust_cmd_n"][good:] == 0.0)


def test_never_heard_or_never_answering_autopilot_exits_non_zero(tmp_path, capsys):
    port = free_port(kind=socket.SOCK_STREAM)
    argv = ["hil", "--autopilot", f"tcpin:127.0.0.1:{port}", "--duration", "1"]
    assert main([*argv, "--connect-timeout", "0.3", "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "no autopilot on tcpin:127.0.0.1" in out and "within 0.3 s" in out
    assert (
        RunRecord.load(tmp_path / "hil.npz")
        .metadata["outcome"]
        .startswith("AutopilotNotHeardError")
    )
    with FakePx4(port, boot=10**6):  # connects, never sends actuator messages
        argv2 = [*argv, "--duration", "60", "--connect-timeout", "20", "--startup-timeout", "0.5"]
        assert main([*argv2, "--out", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "sent no actuator message within" in out and "PWM_MAIN_FUNC" in out
    with pytest.raises(AutopilotNotHeardError), warnings.catch_warnings():
        warnings.simplefilter("ignore", MavlinkUnavailableWarning)  # nobody on that port
        HilBridge(f"udpout:127.0.0.1:{free_port(kind=socket.SOCK_DGRAM)}").connect(0.2)


class ManualClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_non_lockstep_timeout_holds_last_command_and_recovers(make_row):
    """A real board in real time on UDP; the test plays the autopilot, the clock is fake."""
    autopilot = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    autopilot.bind(("127.0.0.1", 0))
    autopilot.settimeout(SOCKET_TIMEOUT_S)
    mav = mavlink.MAVLink(None, 1, 1)
    clock = ManualClock()
    url = f"udpout:127.0.0.1:{autopilot.getsockname()[1]}"
    bridge = HilBridge(url, timeout_s=0.5, failsafe="hold", clock=clock, lockstep=False)
    row = make_row(u_m_s=2.0)

    def exchange(t):
        return bridge.exchange(t, row, 0.1)[0]

    def reply(rudder_output):
        controls = [0.0] * 16
        controls[2] = rudder_output
        msg = mav.hil_actuator_controls_encode(0, controls, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 0)
        autopilot.sendto(msg.pack(mav), bridge_address)

    try:
        assert exchange(0.0) == 0.0  # nothing heard yet: the held start command
        _, bridge_address = autopilot.recvfrom(65535)
        reply(0.5)
        assert _wait_for(lambda: exchange(0.1)) == pytest.approx(math.radians(-22.5))
        assert bridge.link_ok and bridge.started
        clock.now = 0.6  # silent for longer than the timeout: hold the last command
        with pytest.warns(HilTimeoutWarning, match="holding last command"):
            assert exchange(0.2) == pytest.approx(math.radians(-22.5))
        assert not bridge.link_ok and bridge.silent_steps == 1
        clock.now = 5.0
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no second warning
            exchange(0.3)
            reply(-1.0)  # the autopilot is back: the fail-safe ends
            assert _wait_for(lambda: (exchange(0.4), bridge.link_ok)[1])
        assert bridge.command[0] == pytest.approx(math.radians(45.0))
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
    assert main(["hil", "--channels", "1", "1", "2", "--out", str(tmp_path)]) == 2
    assert "three different integers" in capsys.readouterr().err


def test_depth_hold_split_puts_the_nhsf_diving_law_on_the_stern_plane(tmp_path, capsys):
    """``--depth-hold``: PX4's rudder and propeller are applied as it sends them, the stern
    plane is auvsim's NHSF diving law for the setpoint (PX4's own elevator is recorded
    apart). 2 m above the setpoint the law pitches the nose down: a negative stern angle,
    as the linearised diving plane has up/delta_s > 0 at steady state (docs/ardusub.md)."""
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.runs.controller_factory import synthesised

    controls = [0.0] * 16
    controls[1], controls[2], controls[3] = -0.1, 0.2, 0.5  # elevator, rudder, motor
    port = free_port(kind=socket.SOCK_STREAM)
    with FakePx4(port, controls, boot=3):
        argv = ["hil", "--autopilot", f"tcpin:127.0.0.1:{port}", "--duration", "3", "--rate",
                "10", "--timeout", "1", "--out", str(tmp_path), "--connect-timeout", "20",
                "--depth", "6", "--depth-hold", "8"]  # fmt: skip
        assert main(argv) == 0
    assert "depth hold           8 m by auvsim's NHSF diving law" in capsys.readouterr().out
    record = RunRecord.load(tmp_path / "hil.npz")
    assert record.metadata["depth_hold"]["depth_m"] == 8.0
    on = record["hil_started"] == 1.0
    assert on.sum() >= 20
    assert np.all(record["rudder_cmd_rad"][on] == pytest.approx(math.radians(-9.0)))
    assert np.all(record["thrust_cmd_n"][on] == pytest.approx(750.0))
    assert np.all(record["autopilot_stern_rad"][on] == pytest.approx(math.radians(-4.5)))
    law = synthesised("diving", load_vehicle().params, speed_m_s=2.0, order=2, wsu=1.0,
                      gamma=1.0, fin_limit_rad=math.radians(45.0))  # fmt: skip
    for k in np.flatnonzero(on):
        x = [record[c][k] for c in ("w_m_s", "q_rad_s", "pitch_rad")]
        want = law(record["t_s"][k], np.array([*x, record["down_m"][k] - 8.0]))
        assert record["stern_cmd_rad"][k] == pytest.approx(want, abs=1e-12)
    assert record["stern_cmd_rad"][np.flatnonzero(on)[0]] < 0.0  # nose down, to go deeper


def test_depth_hold_refuses_a_negative_depth(tmp_path, capsys):
    argv = ["hil", "--autopilot", "tcpin:127.0.0.1:0", "--depth-hold", "-1", "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "depth hold -1.0 m: expected a finite depth >= 0 m" in capsys.readouterr().err
