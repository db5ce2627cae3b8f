"""The lockstep fast paths against their references: pymavlink's own encoder and parser,
``json.dumps``, scipy's rotations and the sensor models as they were written before
(issue 21, item 4). Bit for bit, on random and recorded inputs; and whole SITL runs give
the same records and the same bytes on the wire either way.

Network: loopback only, socket timeouts <= 2 s.
"""

from __future__ import annotations

import json
import math
import socket
import threading

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from auvsim.physics import inertial_sensors, navigation_sensors
from auvsim.physics.simulator import Simulator
from auvsim.runs.sitl import SITL_RATE_HZ, run_sitl
from telemetry.attitude import (
    attitude,
    attitude_matrix,
    attitude_quaternion,
    euler_zyx_quaternion,
    quaternion_matrix,
)
from telemetry.autopilots import ardupilot_json
from telemetry.autopilots.ardupilot_json import JsonSitlEndpoint, servo_packet_bytes
from telemetry.autopilots.navigation import odometry_velocity_fields, usbl_hil_gps_fields
from telemetry.autopilots.px4_hil_messages import (
    hil_gps_fields,
    hil_sensor_fields,
    hil_state_quaternion_fields,
)
from telemetry.mavlink import transport
from telemetry.mavlink.fast_frames import FramePacker, split_frames
from telemetry.mavlink.messages import ned_velocity_m_s
from telemetry.record import STATE_CHANNELS
from telemetry.step_profile import PHASES, StepProfile

#: The model's water: model/infante.xml rho_kg_m3 and <option gravity>.
WATER = {"density_kg_m3": 1025.0, "gravity_m_s2": 9.81}

RNG_SEED = 21


def _rows(n, seed=RNG_SEED):
    """Random state rows of Python floats (as ``state_row`` makes them)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        values = rng.normal(0.0, 1.0, len(STATE_CHANNELS))
        values[3:6] = rng.uniform(-3.0, 3.0, 3)
        values[4] = rng.uniform(-1.5, 1.5)
        row = dict(zip(STATE_CHANNELS, values.tolist()))
        acc = rng.normal(0.0, 3.0, 3).tolist()
        row.update(acc_x_m_s2=acc[0], acc_y_m_s2=acc[1], acc_z_m_s2=acc[2])
        yield row


# ============================================================================ rotations
def _angle_triples(n, seed=RNG_SEED):
    """(yaw, pitch, roll) [rad]: random over every range, tiny, zero (both signs) and the
    gimbal-lock and +-pi edges."""
    rng = np.random.default_rng(seed)
    triples = np.column_stack(
        [rng.uniform(-7, 7, n), rng.uniform(-1.6, 1.6, n), rng.uniform(-7, 7, n)]
    )
    triples[: n // 10] = rng.normal(0.0, 1e-6, (n // 10, 3))
    edges = [0.0, -0.0, math.pi, -math.pi, math.pi / 2, -math.pi / 2, 1e-300, 2 * math.pi]
    grid = [(y, p, r) for y in edges for p in edges for r in edges]
    return np.vstack([triples, grid])


def test_euler_quaternion_and_matrix_are_scipys_bit_for_bit():
    triples = _angle_triples(20000)
    rotations = Rotation.from_euler("ZYX", triples)  # scipy's own, as the bridges used it
    quats, matrices = rotations.as_quat(), rotations.as_matrix()
    for (yaw, pitch, roll), quat, matrix in zip(triples.tolist(), quats, matrices):
        ours = euler_zyx_quaternion(yaw, pitch, roll)
        assert np.array(ours).tobytes() == quat.tobytes(), (yaw, pitch, roll)  # signed zeros
        assert quaternion_matrix(ours).tobytes() == matrix.tobytes(), (yaw, pitch, roll)
        assert quaternion_matrix(ours, True).tobytes() == matrix.T.copy().tobytes()
    single = Rotation.from_euler("ZYX", triples[5])  # one rotation: the same as in a batch
    assert single.as_quat().tobytes() == quats[5].tobytes()


def test_attitude_matrix_products_are_scipys_bit_for_bit():
    for row in _rows(2000):
        v = np.array([row["u_m_s"], row["v_m_s"], row["w_m_s"]])
        matrix, transposed = attitude_matrix(row), attitude_matrix(row, transposed=True)
        rotation = attitude(row)
        assert np.array_equal(matrix @ v, rotation.apply(v))
        assert np.array_equal(transposed @ v, rotation.inv().apply(v))
        assert np.array_equal(ned_velocity_m_s(row), rotation.apply(v))
        assert attitude_quaternion(row) == tuple(rotation.as_quat().tolist())
        wxyz = rotation.as_quat(scalar_first=True).tolist()
        assert ardupilot_json.state_fields(0.0, row)["quaternion"] == wxyz
        assert hil_state_quaternion_fields(0.0, row)["attitude_quaternion"] == wxyz
    fresh = dict(row)  # same angles: the same matrices, which cannot be written
    assert attitude_matrix(fresh) is matrix and attitude_matrix(fresh, True) is transposed
    assert not matrix.flags.writeable and not transposed.flags.writeable
    assert transposed.flags.c_contiguous
    channels = {k: np.array([0.1, 0.2]) for k in ("roll_rad", "pitch_rad", "yaw_rad")}
    assert attitude(channels).as_quat().shape == (2, 4)  # whole channels


# ============================================================================ sensors
class ReferenceImu:
    """The IMU model as first written (numpy 3-vectors, two draws of 6 per sample)."""

    def __init__(self, noise, rng):
        self.noise, self.rng = noise, np.random.default_rng(rng)
        self.reset()

    def reset(self):
        self.gyro_bias_rad_s = self.rng.normal(0.0, 1.0, 3) * self.noise.gyro_bias_sigma
        self.accel_bias_m_s2 = self.rng.normal(0.0, 1.0, 3) * self.noise.accel_bias_sigma

    def measure(self, gyro_rad_s, accel_m_s2, dt_s):
        n, dt = self.noise, dt_s
        white = self.rng.normal(0.0, 1.0, 6)
        gyro = np.asarray(gyro_rad_s, float) + self.gyro_bias_rad_s
        gyro = gyro + white[:3] * (n.gyro_noise_density / math.sqrt(dt))
        accel = np.asarray(accel_m_s2, float) + self.accel_bias_m_s2
        accel = accel + white[3:] * (n.accel_noise_density / math.sqrt(dt))
        walk = self.rng.normal(0.0, 1.0, 6) * math.sqrt(dt)
        self.gyro_bias_rad_s = self.gyro_bias_rad_s + walk[:3] * n.gyro_bias_walk
        self.accel_bias_m_s2 = self.accel_bias_m_s2 + walk[3:] * n.accel_bias_walk
        return gyro, accel


class ReferenceMagnetometer(inertial_sensors.MagnetometerModel):
    """The magnetometer as first written: scipy's inverse rotation, one draw of 3."""

    def __init__(self, field_ned_gauss, noise, rng):
        super().__init__(field_ned_gauss, noise)
        self.rng = np.random.default_rng(rng)

    def measure_row(self, row):
        body = _reference_rotation(row).inv().apply(self.field_ned_gauss)
        return body + self.rng.normal(0.0, 1.0, 3) * self.noise.mag_noise_gauss


class ReferenceDepth(inertial_sensors.PressureDepthSensor):
    """The depth sensor as first written: one scalar draw per sample."""

    def __init__(self, noise, rng, **water):
        super().__init__(noise, **water)
        self.rng = np.random.default_rng(rng)

    def measure(self, depth_m):
        p = self.pressure_pa(depth_m) + self.rng.normal() * self.noise.pressure_noise_pa
        step = self.noise.pressure_resolution_pa
        if step > 0:
            p = round(p / step) * step
        return p, self.depth_from_pressure_m(p)


def _reference_sample(self, row, accel_m_s2, dt_s):
    """``SensorSuite.sample`` on the reference models."""
    gyro = (row["p_rad_s"], row["q_rad_s"], row["r_rad_s"])
    gyro_m, accel_m = self.imu.measure(gyro, accel_m_s2, dt_s)
    pressure, depth = self.depth.measure(float(row["down_m"]))
    mag = self.magnetometer.measure_row(row)
    return inertial_sensors.SensorSample(gyro_m, accel_m, mag, pressure, depth)


def _reference_rotation(row):
    return Rotation.from_euler("ZYX", [row["yaw_rad"], row["pitch_rad"], row["roll_rad"]])


def _reference_quaternion(row):
    return tuple(_reference_rotation(row).as_quat().tolist())


def _use_reference_sensors(monkeypatch):
    monkeypatch.setattr(inertial_sensors, "ImuModel", ReferenceImu)
    monkeypatch.setattr(inertial_sensors, "MagnetometerModel", ReferenceMagnetometer)
    monkeypatch.setattr(inertial_sensors, "PressureDepthSensor", ReferenceDepth)
    monkeypatch.setattr(inertial_sensors.SensorSuite, "sample", _reference_sample)


def _suite_readings(suite, rows, resets=(137, 333)):
    out = []
    for k, row in enumerate(rows):
        if k in resets:  # new turn-on biases mid-stream: drawn where the stream stands
            suite.reset() if k == 137 else suite.imu.reset()
        acc = np.array([row["acc_x_m_s2"], row["acc_y_m_s2"], row["acc_z_m_s2"]])
        s = suite.sample(row, acc, 0.004 if k % 7 else 0.0025)
        biases = (suite.imu.gyro_bias_rad_s, suite.imu.accel_bias_m_s2)
        out.append(np.concatenate([s.gyro_rad_s, s.accel_m_s2, s.mag_gauss,
                                   [s.pressure_pa, s.depth_m], *biases]))  # fmt: skip
    return np.array(out)


def test_sensor_suite_reads_what_the_reference_models_read(monkeypatch):
    field = inertial_sensors.wmm_field_ned_gauss(38.6916, -9.2160, 0.0)
    rows = list(_rows(500))  # 500 x 12 IMU deviates: several of NormalStream's blocks
    fast = _suite_readings(
        inertial_sensors.SensorSuite(inertial_sensors.TYPICAL, field, seed=3, **WATER), rows
    )
    _use_reference_sensors(monkeypatch)
    reference = _suite_readings(
        inertial_sensors.SensorSuite(inertial_sensors.TYPICAL, field, seed=3, **WATER), rows
    )
    assert fast.tobytes() == reference.tobytes()
    assert np.ptp(fast[:, 9]) > 0  # the pressure noise is there


def test_a_stream_on_a_shared_generator_draws_only_what_is_asked():
    shared, alone = np.random.default_rng(4), np.random.default_rng(4)
    stream = inertial_sensors.NormalStream(shared)
    assert stream.take(5) == alone.normal(0.0, 1.0, 5).tolist()
    assert shared.random() == alone.random()  # the other user sees the generator unmoved
    owned, reference = inertial_sensors.NormalStream(9), np.random.default_rng(9)
    sizes = (3, 1, inertial_sensors.NORMAL_BLOCK, 12, 2000)
    taken = [owned.take(n) for n in sizes]
    assert sum(taken, []) == reference.normal(0.0, 1.0, sum(sizes)).tolist()


# ============================================================================ MAVLink out
def _fields_of_every_message(n=300):
    """(packer, fields) of the messages the PX4 bridge sends, from random rows."""
    suite = inertial_sensors.SensorSuite(inertial_sensors.TYPICAL, (0.27, -0.01, 0.34), seed=1,
                                           **WATER)  # fmt: skip
    packers = {
        "HIL_SENSOR": FramePacker(mavlink.MAVLink_hil_sensor_message),
        "HIL_GPS": FramePacker(mavlink.MAVLink_hil_gps_message),
        "HIL_STATE_QUATERNION": FramePacker(mavlink.MAVLink_hil_state_quaternion_message),
        "ODOMETRY": FramePacker(mavlink.MAVLink_odometry_message),
    }
    for k, row in enumerate(_rows(n)):
        t = 0.004 * k
        acc = np.array([row["acc_x_m_s2"], row["acc_y_m_s2"], row["acc_z_m_s2"]])
        sample = suite.sample(row, acc, 0.004)
        yield packers["HIL_SENSOR"], hil_sensor_fields(t, row, sample=sample, time_offset_s=1.0)
        yield packers["HIL_GPS"], hil_gps_fields(t, row, time_offset_s=1.0)
        yield packers["HIL_STATE_QUATERNION"], hil_state_quaternion_fields(t, row)
        velocity = [row["u_m_s"], row["v_m_s"], row["w_m_s"]]
        yield packers["ODOMETRY"], odometry_velocity_fields(t, velocity, 0.02, 1.0)
        fix = (row["north_m"] * 100, row["east_m"] * 100, abs(row["down_m"]))
        yield packers["HIL_GPS"], usbl_hil_gps_fields(t, fix, 0.3, time_offset_s=1.0)


def test_frame_packer_writes_pymavlinks_bytes_and_decodes_back_field_by_field():
    ours, theirs = mavlink.MAVLink(None, 7, 42), mavlink.MAVLink(None, 7, 42)
    parser = mavlink.MAVLink(None, 1, 1)
    count = 0
    for packer, fields in _fields_of_every_message():
        ours.seq = theirs.seq = count % 256
        frame = packer.frame(ours, fields)
        message = getattr(theirs, packer.message_class.msgname.lower() + "_encode")(**fields)
        assert frame == message.pack(theirs), (packer.message_class.msgname, fields)
        (decoded,) = parser.parse_buffer(frame)
        assert decoded.get_type() == packer.message_class.msgname
        for name, value in fields.items():  # float32 on the wire: as struct rounds it
            got = getattr(decoded, name)
            expect = np.asarray(value, dtype=np.float32 if isinstance(got, float) else None)
            if isinstance(got, list):
                expect = np.asarray(value, dtype=np.float32)
            assert np.array_equal(np.asarray(got, dtype=expect.dtype), expect, equal_nan=True)
        count += 1
    assert count == 1500


def test_send_fields_writes_and_counts_what_mav_send_does():
    link = transport.MavlinkLink("udpout:127.0.0.1:9", system_id=3, component_id=4)
    written = []
    link.write = written.append  # the transport itself is not under test here
    fields = list(_fields_of_every_message(60))
    for packer, f in fields:
        link.send_fields(packer, f)
    ours = (list(written), link.mav.seq, link.mav.total_packets_sent, link.mav.total_bytes_sent)
    written.clear()
    link.mav.seq = link.mav.total_packets_sent = link.mav.total_bytes_sent = 0
    for packer, f in fields:
        link.mav.send(packer.message_class(**f))
    theirs = (list(written), link.mav.seq, link.mav.total_packets_sent, link.mav.total_bytes_sent)
    link.close()
    assert ours == theirs and len(ours[0]) == 300 and ours[1] == 300 % 256


def test_a_message_with_text_fields_is_refused():
    with pytest.raises(ValueError, match="STATUSTEXT has text fields"):
        FramePacker(mavlink.MAVLink_statustext_message)


# ============================================================================ MAVLink in
def _px4_chunks(seed=RNG_SEED):
    """Byte chunks as PX4 might send them: actuator replies (trailing zeros included),
    a COMMAND_LONG, a HEARTBEAT, a frame split across two chunks, a corrupted frame."""
    rng = np.random.default_rng(seed)
    px4 = mavlink.MAVLink(None, 1, 1)
    frames = []
    for k in range(200):
        controls = [0.0] * 16
        controls[: rng.integers(0, 17)] = rng.uniform(-1, 1, 16)[: len(controls)].tolist()
        controls = controls[:16]
        mode = int(rng.choice([0, mavlink.MAV_MODE_FLAG_SAFETY_ARMED]))
        frames.append(px4.hil_actuator_controls_encode(k + 1, controls, mode, 0).pack(px4))
        if k % 50 == 7:
            frames.append(px4.command_long_encode(0, 0, 511, 0, 115, 5000, 0, 0, 0, 0, 0).pack(px4))
        if k % 60 == 3:
            frames.append(px4.heartbeat_encode(12, 12, 0, 0, 0).pack(px4))
    chunks, i = [], 0
    while i < len(frames):
        n = int(rng.integers(1, 4))
        chunks.append(b"".join(frames[i : i + n]))
        i += n
    split = chunks[10]
    chunks[10:11] = [split[:17], split[17:]]  # a frame across two reads (TCP)
    bad = bytearray(chunks[20])
    bad[12] ^= 0xFF  # a corrupted payload byte: its CRC fails
    chunks[20] = bytes(bad)
    return chunks


def _summary(message):
    return (message.get_type(), message.to_dict(), message.get_srcSystem(),
            message.get_srcComponent(), message.get_seq())  # fmt: skip


def test_split_frames_gives_pymavlinks_messages_in_order():
    ours, theirs = mavlink.MAVLink(None, 255, 1), mavlink.MAVLink(None, 255, 1)
    ours.robust_parsing = theirs.robust_parsing = True
    got, expected = [], []
    for chunk in _px4_chunks():
        got += [_summary(m) for m in split_frames(ours, chunk)]
        expected += [_summary(m) for m in theirs.parse_buffer(chunk) or []]
    kinds = {g[0] for g in got}
    assert got == expected and {"HIL_ACTUATOR_CONTROLS", "COMMAND_LONG", "BAD_DATA"} <= kinds
    assert ours.total_packets_received == theirs.total_packets_received


# ============================================================================ JSON
def test_state_json_is_json_dumps_text():
    for k, row in enumerate(_rows(1000)):
        t = 0.0025 * k
        reference = json.dumps(
            ardupilot_json.state_fields(t, row), separators=(",", ":"), allow_nan=False
        )
        assert ardupilot_json.state_json(t, row) == b"\n" + reference.encode("ascii") + b"\n"
    row["down_m"] = math.nan
    with pytest.raises(ValueError, match=r"position\[2\] at t = 2.4975 s is not finite"):
        ardupilot_json.state_json(t, row)


# ============================================================================ whole runs
class ReactiveSitl(threading.Thread):
    """ArduSub-like SITL whose every servo packet depends on the JSON it got back (yaw
    rate and depth steer motors 1, 2, 3), so that any change in auvsim's replies changes the
    run. Records the replies."""

    def __init__(self, port, frames):
        super().__init__(daemon=True)
        self.port, self.frames = port, frames
        self.replies: list[bytes] = []
        self.error = None

    def run(self):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            pwm = [1500] * 16
            try:
                for k in range(self.frames):
                    reply = self._exchange(sock, servo_packet_bytes(400, k, pwm), k == 0)
                    self.replies.append(reply)
                    state = json.loads(reply)
                    turn = int(np.clip(1500 + 4e4 * state["imu"]["gyro"][2], 1100, 1900))
                    dive = int(np.clip(1500 + 300 * (state["position"][2] - 2.5), 1100, 1900))
                    pwm[0], pwm[1], pwm[2] = 1650 - (turn - 1500), 1650 + (turn - 1500), dive
            except OSError as exc:
                self.error = f"after {len(self.replies)} replies: {exc!r}"

    def _exchange(self, sock, packet, first):
        """Send ``packet``, return the reply; the first is re-sent every 0.2 s for 5 s
        (auvsim may not listen yet; a re-send that arrives is a duplicate, not answered)."""
        sock.settimeout(0.2 if first else 2.0)
        for _ in range(25 if first else 1):
            sock.sendto(packet, ("127.0.0.1", self.port))
            try:
                return sock.recv(65535)
            except TimeoutError:
                if not first:
                    raise
        raise TimeoutError("auvsim never answered the first servo packet")


def _sitl_run(frames=400):
    endpoint = JsonSitlEndpoint("127.0.0.1", 0, timeout_s=2.0)
    dt = 1.0 / SITL_RATE_HZ
    sim = Simulator(timestep_s=dt, control_period_s=dt)
    peer = ReactiveSitl(endpoint.port, frames)
    peer.start()
    record = run_sitl(
        endpoint, frames * dt, sim=sim, sensor_noise=inertial_sensors.TYPICAL, seed=5,
        startup_timeout_s=2.0,
    )  # fmt: skip
    peer.join(2.0)
    assert peer.error is None
    return record, peer.replies


def _reference_ned_velocity(row):
    angles = [row["yaw_rad"], row["pitch_rad"], row["roll_rad"]]
    return Rotation.from_euler("ZYX", angles).apply([row["u_m_s"], row["v_m_s"], row["w_m_s"]])


def _reference_state_json(t_s, row):
    text = json.dumps(ardupilot_json.state_fields(t_s, row), separators=(",", ":"))
    return b"\n" + text.encode("ascii") + b"\n"


def test_sitl_run_gives_the_same_record_and_bytes_as_the_reference_paths(monkeypatch):
    fast, fast_replies = _sitl_run()
    monkeypatch.setattr("auvsim.runs.sitl.state_json", _reference_state_json)
    monkeypatch.setattr(ardupilot_json, "ned_velocity_m_s", _reference_ned_velocity)
    monkeypatch.setattr(ardupilot_json, "attitude_quaternion", _reference_quaternion)
    monkeypatch.setattr(inertial_sensors, "ImuModel", ReferenceImu)
    reference, reference_replies = _sitl_run()
    assert fast_replies == reference_replies and len(fast_replies) == 400
    assert list(fast.channels) == list(reference.channels)
    for channel in fast.channels:
        assert np.array_equal(fast[channel], reference[channel], equal_nan=True), channel
    assert np.ptp(fast["rudder_cmd_rad"]) > 0.01  # the replies steered the run
    profile = fast.metadata["profile"]
    assert profile["steps"] == 399 and profile["sim_s"] == pytest.approx(399 / 400)


def test_sitl_profile_flag_prints_the_split(tmp_path, capsys):
    from auvsim.cli.main import main

    port = transport.free_port(kind=socket.SOCK_DGRAM)
    peer = ReactiveSitl(port, 40)
    peer.start()
    argv = ["sitl", "--autopilot", f"udpin:127.0.0.1:{port}", "--duration", "0.1"]
    argv += ["--startup-timeout", "5", "--profile", "--out", str(tmp_path), "--dvl", "off"]
    assert main([*argv, "--usbl", "off"]) == 0
    peer.join(2.0)
    out = capsys.readouterr().out
    assert "profile (per lockstep step, wall clock)" in out
    assert "39 lockstep steps, 0.10 s simulated" in out and "off-CPU" in out


# ============================================================================ profile
def test_step_profile_attributes_every_instant_to_one_phase():
    ticks = iter(range(0, 1000, 1))
    cpu_ticks = iter(range(0, 1000, 1))
    profile = StepProfile(clock=lambda: float(next(ticks)), cpu_clock=lambda: next(cpu_ticks) / 2)
    profile.start()  # at 1 s (wall) and 0.5 s (CPU)
    for phase in ("core", "sensors", "encode", "send", "wait", "wait", "receive", "decode"):
        profile.lap(phase)
    profile.step()
    summary = profile.summary(sim_s=4.0)
    assert summary["wall_us"]["wait"] == 2e6 and summary["wall_s"] == 8.0
    assert summary["cpu_s"] == 4.0 and summary["groups_us"]["off_cpu"] == 4e6
    assert summary["groups_us"]["auvsim"] == 2e6 and summary["groups_us"]["link"] == 1e6
    assert summary["real_time_factor"] == 0.5 and set(summary["cpu_us"]) == set(PHASES)


# ============================================================================ whole HIL runs
class ReactivePx4(threading.Thread):
    """PX4-like simulator_mavlink whose every HIL_ACTUATOR_CONTROLS depends on the HIL_SENSOR
    it answers (yaw rate, magnetometer and pressure altitude steer the rudder and the stern
    plane), so that any change in auvsim's sensor values or bytes changes the run. Its first
    reply goes out on connecting, ahead of the first HIL_SENSOR (which it then leaves
    unanswered): lockstep from the first step, one reply per HIL_SENSOR. Keeps every byte
    received."""

    def __init__(self, port):
        super().__init__(daemon=True)
        self.port = port
        self.received = bytearray()
        self.sensors = 0
        self.error = None

    @staticmethod
    def _reply(mav, sensor=None):
        controls = [0.0] * 16
        if sensor is not None:
            turn = 0.3 - 20.0 * sensor.zgyro + 0.5 * sensor.xmag
            controls[1] = max(-1.0, min(1.0, 0.4 * (sensor.pressure_alt + 3.0)))
            controls[2] = max(-1.0, min(1.0, turn))
        controls[3] = 0.6
        return mav.hil_actuator_controls_encode(0, controls, 128, 0).pack(mav)

    def run(self):
        mav = mavlink.MAVLink(None, 1, 1)
        mav.robust_parsing = True
        try:
            conn = socket.create_connection(("127.0.0.1", self.port), timeout=2.0)
        except OSError as exc:
            self.error = f"connect: {exc!r}"
            return
        with conn:
            conn.sendall(self._reply(mav))
            while True:
                try:
                    data = conn.recv(65535)
                except OSError:
                    return
                if not data:
                    return
                self.received += data
                for message in mav.parse_buffer(data) or []:
                    if message.get_type() == "HIL_SENSOR":
                        self.sensors += 1
                        if self.sensors > 1:
                            conn.sendall(self._reply(mav, message))


def _hil_run(steps=500):
    from auvsim.physics.ocean import OceanConfig, SeafloorConfig
    from auvsim.physics.start import VehicleStart
    from auvsim.runs.hil import run_hil
    from telemetry.autopilots.px4_hil import HilBridge

    bridge = HilBridge(
        "tcpin:127.0.0.1:0", timeout_s=2.0, connect_timeout_s=2.0, startup_timeout_s=2.0,
        sensors=inertial_sensors.SensorSuite(
            inertial_sensors.TYPICAL, inertial_sensors.wmm_field_ned_gauss(38.69, -9.22), 7,
            **WATER,
        ),
        navigation=navigation_sensors.NavigationSuite(7), send_ground_truth=True,
    )  # fmt: skip
    peer = ReactivePx4(bridge.link.local_port)
    peer.start()
    bridge.connect()
    bridge.link.transport.wait(2.0)  # the first reply is waiting: started at the first step
    period = 1.0 / 250.0
    floor = OceanConfig(seafloor=SeafloorConfig(depth_m=30.0))  # the DVL locks on it
    sim = Simulator(control_period_s=period, timestep_s=period, ocean=floor)
    record = run_hil(
        bridge, steps * period, sim=sim,
        start=VehicleStart(position_ned_m=(0.0, 0.0, 0.2), yaw_rad=2.5), connect=False,
    )  # fmt: skip
    peer.join(2.0)
    assert peer.error is None and not peer.is_alive()
    return record, bytes(peer.received)


def _reference_matrix(row, transposed=False):
    matrix = _reference_rotation(row).as_matrix()
    return matrix.T.copy() if transposed else matrix


def _send_with_pymavlink(link, packer, fields):
    link.mav.send(packer.message_class(**fields))


def test_hil_run_gives_the_same_record_and_bytes_as_the_reference_paths(monkeypatch):
    from telemetry.autopilots import autopilot_io, px4_hil_messages
    from telemetry.mavlink import messages

    fast, fast_bytes = _hil_run()
    for module in (px4_hil_messages, messages, autopilot_io, inertial_sensors):
        monkeypatch.setattr(module, "attitude_matrix", _reference_matrix)
    monkeypatch.setattr(px4_hil_messages, "attitude_quaternion", _reference_quaternion)
    monkeypatch.setattr(px4_hil_messages, "ned_velocity_m_s", _reference_ned_velocity)
    monkeypatch.setattr(transport.MavlinkLink, "send_fields", _send_with_pymavlink)
    monkeypatch.setattr(transport, "split_frames", lambda mav, data: mav.parse_buffer(data) or [])
    _use_reference_sensors(monkeypatch)
    reference, reference_bytes = _hil_run()
    assert fast_bytes == reference_bytes
    assert list(fast.channels) == list(reference.channels)
    for channel in fast.channels:
        assert np.array_equal(fast[channel], reference[channel], equal_nan=True), channel
    meta = fast.metadata
    assert meta["startup_steps"] == 0 and meta["silent_steps"] == 0 and len(fast) == 501
    assert meta["gps_messages"] > 0 and meta["odometry_messages"] > 0  # surface GPS, DVL
    assert np.ptp(fast["yaw_rad"]) > 0.01 and np.ptp(fast["down_m"]) > 0.01  # turns, dives
    assert np.ptp(fast["rudder_cmd_rad"]) > 0.01 and np.ptp(fast["stern_cmd_rad"]) > 0.01
