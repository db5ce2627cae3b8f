"""ArduPilot JSON SITL backend: packet codec, state frame, and a lockstep loop on loopback.

The protocol is ArduPilot's ``libraries/SITL/examples/JSON/readme.md``; the fake SITL is a
thread that packs servo packets with :mod:`struct` itself (not with the code under test)
and reads the replies with :func:`json.loads`. Network: loopback only, free ports, socket
timeouts <= 2 s.
"""

from __future__ import annotations

import errno
import json
import math
import socket
import struct
import threading
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from auvsim.cli.main import main
from auvsim.physics.simulator import Simulator
from auvsim.runs.record import STATE_CHANNELS
from auvsim.runs.sitl import run_sitl
from telemetry.autopilots.ardupilot_json import (
    SITL_CHANNEL_MAP,
    FrameTracker,
    JsonSitlEndpoint,
    PwmRange,
    SitlTimeoutWarning,
    SubFinMixer,
    SubMixer,
    command_from_pwm,
    parse_servo_packet,
    physics_steps,
    state_json,
)
from telemetry.autopilots.autopilot_io import ChannelMap
from telemetry.mavlink.transport import free_port
from telemetry.record import RunRecord

SOCKET_TIMEOUT_S = 2.0
PORT_WAIT_S = 30.0  # `main` imports every command module first (seconds on a busy machine)


def packet(frame_rate, frame_count, pwm):
    """SITL's servo packet, packed independently of telemetry.autopilots.ardupilot_json."""
    magic = 18458 if len(pwm) == 16 else 29569
    return struct.pack(f"<HHI{len(pwm)}H", magic, frame_rate, frame_count, *pwm)


# ============================================================================ codec
def test_parse_16_and_32_channel_packets():
    pwm16 = list(range(1000, 1016))
    p = parse_servo_packet(packet(400, 123456, pwm16))
    assert (p.frame_rate, p.frame_count, p.pwm) == (400, 123456, tuple(pwm16))
    assert len(packet(400, 0, pwm16)) == 40
    pwm32 = list(range(1100, 1132))
    p = parse_servo_packet(packet(50, 2**32 - 1, pwm32))
    assert (p.frame_rate, p.frame_count, p.pwm) == (50, 2**32 - 1, tuple(pwm32))
    assert len(packet(50, 0, pwm32)) == 72


def test_bad_magic_and_bad_length_name_what_was_found_and_expected():
    with pytest.raises(ValueError, match="magic 1234") as info:
        parse_servo_packet(struct.pack("<HHI16H", 1234, 50, 0, *[1500] * 16))
    assert "18458 (40 bytes)" in str(info.value) and "29569 (72 bytes)" in str(info.value)
    with pytest.raises(ValueError, match="magic 18458 has 39 bytes: expected 40"):
        parse_servo_packet(packet(50, 0, [1500] * 16)[:-1])
    with pytest.raises(ValueError, match="magic 29569 has 40 bytes: expected 72"):
        parse_servo_packet(struct.pack("<HHI16H", 29569, 50, 0, *[1500] * 16))
    with pytest.raises(ValueError, match="1 bytes"):
        parse_servo_packet(b"\x1a")


def test_state_json_fields_against_an_independent_rotation(make_row):
    roll, pitch, yaw = 0.2, -0.3, 2.4
    u, v, w = 1.8, -0.4, 0.25
    row = make_row(north_m=12.0, east_m=-7.5, down_m=30.0, roll_rad=roll, pitch_rad=pitch)
    row.update(yaw_rad=yaw, u_m_s=u, v_m_s=v, w_m_s=w, p_rad_s=0.01, q_rad_s=-0.02, r_rad_s=0.03)
    frame = state_json(42.5, row)
    # Preceded and terminated by "\n", one compact object (SITL's sscanf wants "key":[...]).
    assert frame.startswith(b"\n") and frame.endswith(b"\n") and frame.count(b"\n") == 2
    assert b": " not in frame and b", " not in frame
    fields = json.loads(frame)
    assert fields["timestamp"] == 42.5
    assert fields["position"] == [12.0, -7.5, 30.0]
    assert fields["attitude"] == [roll, pitch, yaw]
    assert fields["imu"]["gyro"] == [0.01, -0.02, 0.03]
    # scipy: intrinsic Z-Y-X (yaw, pitch, roll) = body FRD -> NED.
    rot = Rotation.from_euler("ZYX", [yaw, pitch, roll])
    assert fields["velocity"] == pytest.approx(rot.apply([u, v, w]), abs=1e-12)
    x, y, z, qw = rot.as_quat()
    assert fields["quaternion"] == pytest.approx(np.sign(qw) * np.array([qw, x, y, z]))
    # No accelerometer in the row: quasi-static specific force -R^T g (standard gravity).
    assert fields["imu"]["accel_body"] == pytest.approx(-rot.inv().apply([0, 0, 9.80665]))
    # An accelerometer reading is passed through as it is.
    row.update(acc_x_m_s2=0.5, acc_y_m_s2=-0.1, acc_z_m_s2=-9.7)
    assert json.loads(state_json(0.0, row))["imu"]["accel_body"] == [0.5, -0.1, -9.7]
    with pytest.raises(KeyError, match="u_m_s"):
        state_json(0.0, {k: 0.0 for k in STATE_CHANNELS if k != "u_m_s"})


def test_pwm_map_physics_steps_and_frame_tracker():
    pwm = [1500] * 16
    pwm[0], pwm[1], pwm[2] = 1600, 1250, 1000
    # 1600 us = +0.2 "steer right" -> rudder -9 deg; 1250 us = -22.5 deg; 1000 us = -500 N.
    assert command_from_pwm(pwm) == pytest.approx((math.radians(-9), math.radians(-22.5), -500))
    pwm[1] = 0  # output disabled: keep the previous stern command
    assert command_from_pwm(pwm, previous=(0, 0.1, 0))[1] == 0.1
    with pytest.raises(ValueError, match="SERVO20"):
        command_from_pwm(pwm, ChannelMap(rudder=19, stern=1, thrust=2))
    with pytest.raises(ValueError, match="0..31"):
        ChannelMap(rudder=32, stern=1, thrust=2)
    assert SITL_CHANNEL_MAP == ChannelMap(0, 1, 2, rudder_sign=-1.0)
    # ceil(1 / (frame_rate dt)), at least one step.
    assert [physics_steps(f, 0.01) for f in (50, 400, 30, 100, 1, 0)] == [2, 1, 4, 1, 100, 1]
    assert physics_steps(400, 0.0025) == 1
    tracker = FrameTracker()
    kinds = [tracker.update(c) for c in (5, 6, 6, 9, 0, 1)]
    assert kinds == ["new", "new", "duplicate", "new", "reset", "new"] and tracker.lost == 2


# ============================================================================ loopback
def wait_until_bound(port: int, deadline_s: float) -> bool:
    """True once somebody has bound UDP ``port`` on loopback (our bind then fails)."""
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                return True
            raise
        finally:
            probe.close()
        time.sleep(0.02)
    return False


class FakeSitl(threading.Thread):
    """ArduPilot SITL in lockstep: a servo packet, then wait for the JSON reply.

    ``script`` is a list of (frame_count, pwm) sent in order, or (frame_count, pwm,
    False) for a re-send that expects no reply of its own; afterwards it falls silent.
    """

    def __init__(self, port, script, frame_rate=50):
        super().__init__(daemon=True)
        self.port, self.script, self.frame_rate = port, script, frame_rate
        self.replies: list[bytes] = []
        self.error = None

    def run(self):
        if not wait_until_bound(self.port, PORT_WAIT_S):
            self.error = "the physics backend never bound its port"
            return
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.settimeout(SOCKET_TIMEOUT_S)
            try:
                for count, pwm, *answered in self.script:
                    sock.sendto(packet(self.frame_rate, count, pwm), ("127.0.0.1", self.port))
                    if not answered or answered[0]:
                        self.replies.append(sock.recv(65535))
            except OSError as exc:
                self.error = f"after {len(self.replies)} replies: {exc!r}"

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.join(PORT_WAIT_S + SOCKET_TIMEOUT_S)


PWM = [1500] * 16
PWM[0], PWM[1], PWM[2] = 1600, 1400, 1750  # rudder "right" 0.2, stern -0.2, thrust +0.5
PWM32 = PWM + [1500] * 16


def test_sitl_command_closes_the_lockstep_loop(tmp_path, capsys):
    # 100 frames, SITL re-sends frame 99, 50 more, SITL restarts (32 outputs), 25 frames.
    script = [(k, PWM) for k in range(100)] + [(99, PWM, False)]
    script += [(k, PWM) for k in range(100, 150)] + [(k, PWM32) for k in range(25)]
    port = free_port(kind=socket.SOCK_DGRAM)
    with FakeSitl(port, script) as sitl:
        argv = ["sitl", "--autopilot", f"udpin:127.0.0.1:{port}", "--timeout", "0.5"]
        argv += ["--startup-timeout", "30"]
        argv += ["--frame", "direct", "--rerun", "save", str(tmp_path / "s.rrd")]  # Rover's map
        assert main([*argv, "--out", str(tmp_path)]) == 0
    assert (tmp_path / "s.rrd").stat().st_size > 1000
    assert sitl.error is None and len(sitl.replies) == len(script) - 1
    out = capsys.readouterr().out
    # Silent SITL: one warning, fail-safe, the run ends with its record saved.
    assert out.count("warning") == 1 and "SITL silent" in out and "fins and thrust zero" in out
    record = RunRecord.load(tmp_path / "sitl.npz")
    meta = record.metadata
    assert meta["outcome"] == "completed" and meta["end"] == "sitl silent"
    assert (meta["frames"], meta["resets"]) == (175, 1)
    assert meta["duplicates"] + meta["drained"] == 1  # skipped, or drained behind frame 100
    # Default step 1/400 s: 8 steps per 50 Hz frame.
    assert (meta["frame_rate_hz"], meta["steps_per_frame"], meta["lost_frames"]) == (50, 8, 0)
    assert len(record) == 176  # one row per stepped frame + the final fail-safe row
    # The commands are the mapped PWMs (ActuatorScaling: 500 us = 45 deg, 1500 N forward).
    link = record["sitl_link_ok"] == 1.0
    assert link.tolist() == [True] * 175 + [False]
    assert np.all(record["rudder_cmd_rad"][link] == pytest.approx(math.radians(-9.0)))
    assert np.all(record["stern_cmd_rad"][link] == pytest.approx(math.radians(-9.0)))
    assert np.all(record["thrust_cmd_n"][link] == pytest.approx(750.0))
    assert (record["rudder_cmd_rad"][-1], record["thrust_cmd_n"][-1]) == (0.0, 0.0)
    # Replies: timestamps advance by 8 x 2.5 ms per new frame; the duplicate is skipped (no
    # reply, no step); the restart begins a new episode from t = 0.
    frames = [json.loads(r) for r in sitl.replies]
    stamps = [f["timestamp"] for f in frames]
    expected = [0.02 * (k + 1) for k in range(150)] + [0.02 * (k + 1) for k in range(25)]
    assert stamps == pytest.approx(expected, abs=1e-9)
    assert frames[150]["position"][0] < 0.1 < frames[149]["position"][0]  # reset to the origin
    episode = record["episode"]
    assert episode.tolist() == [0.0] * 150 + [1.0] * 26
    first = int(np.argmax(episode == 1.0))
    assert record["t_s"][first] == 0.0 and record["north_m"][first] == 0.0
    assert record["frame_count"][first] == 0.0 and record["frame_count"][first - 1] == 149.0
    # What SITL saw: the vehicle moving north at about the initial 2 m/s, level IMU.
    assert frames[0]["velocity"][0] == pytest.approx(2.0, abs=0.05)
    assert frames[0]["imu"]["accel_body"][2] == pytest.approx(-9.81, abs=0.5)
    # The rudder servo follows the command (first order, 0.2 s): after 3 s it is there.
    assert record["rudder_rad"][first - 1] == pytest.approx(math.radians(-9.0), abs=1e-4)


def test_submixer_demixes_simplerov3_motor_outputs():
    mixer = SubMixer()
    # AP_Motors6DOF SimpleROV-3: m1 = forward - yaw, m2 = forward + yaw, m3 = -throttle, each
    # 400 us full scale about 1500 us. forward 0.5, yaw right 0.25, climb 0.5:
    pwm = [1500 + 400 * (0.5 - 0.25), 1500 + 400 * (0.5 + 0.25), 1500 - 400 * 0.5] + [0] * 13
    assert mixer.demix(pwm) == pytest.approx((0.25, 0.5, 0.5))
    rudder, stern, thrust = mixer.command(pwm)
    # yaw right = nose to starboard = negative INFANTE rudder; climb = nose-up stern plane.
    assert (rudder, stern, thrust) == pytest.approx(
        (math.radians(-45 * 0.25), math.radians(45 * 0.5), 750.0)
    )
    assert mixer.command([1100, 1100, 1500] + [0] * 13)[2] == pytest.approx(-500.0)  # astern
    assert mixer.command([1900, 1900, 1500] + [0] * 13)[2] == pytest.approx(1500.0)
    # Output off (0) keeps the previous command; custom signs, scales and range.
    assert mixer.command([0, 0, 0] + [0] * 13, previous=(0.1, 0.2, 3.0)) == (0.1, 0.2, 3.0)
    custom = SubMixer(pwm=PwmRange(1000, 1500, 2000), rudder_sign=1.0, thrust_scale=0.5)
    assert custom.command([1500, 2000, 1500] + [0] * 13) == pytest.approx(
        (math.radians(22.5), 0.0, 375.0)
    )
    with pytest.raises(ValueError, match="0 < min < trim < max"):
        PwmRange(1500, 1500, 1900)
    with pytest.raises(ValueError, match="rudder_sign"):
        SubMixer(rudder_sign=0.5)
    with pytest.raises(ValueError, match="SERVO3"):
        mixer.demix([1500, 1500])


def test_subfinmixer_steers_by_ardusubs_yaw_and_keeps_way_on_under_a_position_controller():
    mixer = SubFinMixer()

    def pwm(fwd, yaw, climb, roll, lat):  # AP_Motors6DOF SimpleROV-5 factors, 400 us scale
        motors = (fwd - yaw, fwd + yaw, -climb + roll, -climb - roll, lat)
        return [1500 + 400 * m for m in motors] + [0] * 11

    # No lateral request (every pilot mode): SimpleROV-3's demix; roll has no actuator.
    assert mixer.demix(pwm(0.5, 0.25, 0.5, 0.2, 0.0)) == pytest.approx((0.25, 0.5, 0.5))
    # Astern (braking) stays astern without a lateral request (the pilot modes')...
    assert mixer.demix(pwm(-0.5, 0.0, 0.0, 0.0, 0.0))[2] == pytest.approx(-0.5)
    # ...but under a position controller (AUTO: motor 5 off centre) the propeller keeps at
    # least min_forward ahead, whichever way the lateral request points: a hull without way
    # on cannot turn toward a waypoint abeam or behind it.
    for lat in (0.2, -0.2, 1.0):
        assert mixer.demix(pwm(-0.5, 0.0, 0.0, 0.0, lat))[2] == pytest.approx(0.12)
    assert mixer.demix(pwm(0.4, 0.0, 0.0, 0.0, 0.3))[2] == pytest.approx(0.4)  # ahead: as asked
    # The lateral request makes no rudder: ArduSub's yaw output alone steers.
    assert mixer.demix(pwm(0.3, -0.2, 0.0, 0.0, -0.9))[0] == pytest.approx(-0.2)
    rudder, _, thrust = mixer.command(pwm(-0.3, 0.1, 0.0, 0.0, 0.5))
    assert rudder == pytest.approx(math.radians(-45 * 0.1)) and thrust == pytest.approx(180.0)
    assert SubFinMixer(min_forward=0.0).demix(pwm(-0.5, 0.0, 0.0, 0.0, 0.2))[2] == 0.0
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ValueError, match="min_forward"):
            SubFinMixer(min_forward=bad)
    with pytest.raises(ValueError, match="5 different SERVO indices"):
        SubFinMixer(motors=(0, 1, 2, 3, 3))
    with pytest.raises(ValueError, match="SERVO5"):
        mixer.demix([1500] * 4)


def test_stall_leaves_a_one_frame_lag_not_more(tmp_path):
    """SITL stalls (its 1 s re-sends pile up while the backend is slow): the backend drains
    them and answers only the newest, so afterwards each reply is the state after that
    frame, as before the stall."""
    endpoint = JsonSitlEndpoint("127.0.0.1", 0, timeout_s=0.5)
    script = [(k, PWM) for k in range(20)]
    script += [(20, PWM)] + [(20, PWM, False)] * 3  # the stalled frame and three re-sends
    script += [(k, PWM) for k in range(21, 40)]
    sim = Simulator(timestep_s=0.0025, control_period_s=0.0025)
    with FakeSitl(endpoint.port, script) as sitl, pytest.warns(SitlTimeoutWarning):
        record = run_sitl(endpoint, None, sim=sim, startup_timeout_s=SOCKET_TIMEOUT_S)
    assert sitl.error is None
    stamps = [json.loads(r)["timestamp"] for r in sitl.replies]
    assert stamps == pytest.approx([0.02 * (k + 1) for k in range(40)], abs=1e-9)
    meta = record.metadata
    assert meta["frames"] == 40 and meta["duplicates"] + meta["drained"] == 3


def test_sitl_silent_from_the_start_warns_once_and_saves(tmp_path):
    endpoint = JsonSitlEndpoint("127.0.0.1", 0, timeout_s=0.2)
    with pytest.warns(SitlTimeoutWarning, match="is SITL running") as caught:
        record = run_sitl(endpoint, 5.0, sim=Simulator(), record_path=tmp_path / "s.npz")
    assert len([w for w in caught if w.category is SitlTimeoutWarning]) == 1
    saved = RunRecord.load(tmp_path / "s.npz")
    assert len(saved) == len(record) == 1 and saved["sitl_link_ok"].tolist() == [0.0]
    assert saved.metadata["frames"] == 0 and saved.metadata["end"] == "sitl silent"


def test_sitl_duration_ends_the_run(tmp_path):
    endpoint = JsonSitlEndpoint("127.0.0.1", 0, timeout_s=SOCKET_TIMEOUT_S)
    with FakeSitl(endpoint.port, [(k, PWM) for k in range(10)], frame_rate=100) as sitl:
        record = run_sitl(endpoint, 0.05, sim=Simulator())
    # 100 Hz at 10 ms: one step per frame; five frames reach 0.05 s, SITL's 6th goes unanswered.
    assert len(sitl.replies) == 5 and record.metadata["end"] == "duration"
    assert record["t_s"].tolist() == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.05])


def test_port_in_use_and_bad_bind_address_are_one_line_errors(tmp_path, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        assert main(["sitl", "--autopilot", f"udpin:127.0.0.1:{port}", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"127.0.0.1:{port}" in err and "already listens" in err and "--autopilot" in err
    assert main(["sitl", "--autopilot", "udpin:999.1.1.1:0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "999.1.1.1" in err and "IPv4 address" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as refused:  # argparse: before anything runs
        main(["sitl", "--duration", "-1", "--out", str(tmp_path)])
    assert refused.value.code == 2 and "--duration" in capsys.readouterr().err
