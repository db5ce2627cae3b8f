"""Fuzz every listener (issue 30, item 5): random, truncated, zero and corrupted frames at the
ground-station vehicle endpoint (UDP and TCP), the PX4 HIL link (TCP) and the ArduPilot JSON
endpoint, a bounded count each, seeded: no crash, every bad frame counted exactly, every good
one delivered. The corpus is built so that each bad unit is exactly one bad frame to the
parser: garbage without a MAVLink start byte (one BAD_DATA), all-zero payloads, a frame with
its CRC broken, and (datagrams only: on a stream a truncated frame swallows bytes of the next)
a frame cut short. Loopback only."""

from __future__ import annotations

import socket
import struct
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from telemetry.autopilots.ardupilot_json import JsonSitlEndpoint
from telemetry.mavlink.transport import MavlinkLink

SEED = 30
N_UNITS = 400
MAGICS = (0xFD, 0xFE)


def _frames(rng, n):
    """``n`` valid MAVLink 2 frames of a ground station or an autopilot, varied."""
    enc = M.MAVLink(None, 255, 190)
    messages = [
        M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
        M.MAVLink_param_request_read_message(1, 1, b"NHSF_WSU", -1),
        M.MAVLink_command_long_message(1, 1, 511, 0, 33, 1e6, 0, 0, 0, 0, 0),
        M.MAVLink_hil_actuator_controls_message(1, [0.1] * 16, 0, 0),
    ]
    return [bytes(messages[int(k)].pack(enc)) for k in rng.integers(0, len(messages), n)]


def _garbage(rng) -> bytes:
    n = int(rng.integers(1, 280))
    return bytes(b for b in rng.integers(0, 256, n).tolist() if b not in MAGICS) or b"\x00"


def _bad(rng, frame: bytes, datagram: bool) -> tuple[str, bytes]:
    """One bad unit and its kind."""
    kinds = ("garbage", "zeros", "crc", "truncated") if datagram else ("garbage", "zeros", "crc")
    kind = kinds[int(rng.integers(0, len(kinds)))]
    if kind == "garbage":
        return kind, _garbage(rng)
    if kind == "zeros":
        return kind, bytes(int(rng.integers(1, 280)))
    if kind == "crc":
        return kind, frame[:-2] + bytes([frame[-2] ^ 0x5A, frame[-1]])
    return kind, frame[: int(rng.integers(1, len(frame)))]


def _corpus(datagram: bool):
    """``(units, bad kinds)``: a seeded mix, a third bad; on a stream each bad unit is
    followed by a good frame (which ends it: two garbage runs in a row are one BAD_DATA)."""
    rng = np.random.default_rng(SEED)
    frames = _frames(rng, N_UNITS)
    units, kinds = [], []
    for frame in frames:
        if rng.random() < 1 / 3:
            kind, unit = _bad(rng, frame, datagram)
            units.append(unit)
            kinds.append(kind)
            if not datagram:
                units.append(frame)
        else:
            units.append(frame)
    return units, kinds


def _vehicle_endpoint(url):
    from auvsim.runs.gcs_vehicle import SimulatedVehicle, vehicle_endpoint

    return vehicle_endpoint(SimulatedVehicle(start_position_ned_m=(0.0, 0.0, 5.0)), url)


def _drain(receive, done, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        receive()
        time.sleep(0.002)


def test_vehicle_endpoint_counts_every_bad_datagram_exactly():
    units, kinds = _corpus(datagram=True)
    good = len(units) - len(kinds)
    endpoint = _vehicle_endpoint("udpin:127.0.0.1:0")
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
            for k, unit in enumerate(units):
                gcs.sendto(unit, ("127.0.0.1", endpoint.port))
                if k % 50 == 49:  # within the socket buffer
                    endpoint.receive()
            stats = endpoint.stats
            _drain(endpoint.receive, lambda: stats.frames_received + stats.bad_frames == len(units))
    finally:
        endpoint.close()
    assert {"garbage", "zeros", "crc", "truncated"} <= set(kinds)
    assert (stats.bad_frames, stats.frames_received) == (len(kinds), good)


def test_vehicle_endpoint_on_tcp_counts_every_bad_run_between_frames():
    units, kinds = _corpus(datagram=False)
    endpoint = _vehicle_endpoint("tcpin:127.0.0.1:0")
    try:
        with socket.create_connection(("127.0.0.1", endpoint.port), timeout=5.0) as gcs:
            for unit in units:
                gcs.sendall(unit)
            stats = endpoint.stats
            _drain(endpoint.receive, lambda: stats.frames_received == len(units) - len(kinds))
    finally:
        endpoint.close()
    assert (stats.bad_frames, stats.frames_received) == (len(kinds), len(units) - len(kinds))


def test_the_hil_link_drops_and_counts_every_bad_run_and_delivers_every_frame():
    units, kinds = _corpus(datagram=False)
    link = MavlinkLink("tcpin:127.0.0.1:0")
    got = []
    try:
        with socket.create_connection(("127.0.0.1", link.local_port), timeout=5.0) as px4:
            assert link.accept(5.0)
            for unit in units:
                px4.sendall(unit)
            _drain(lambda: got.extend(link.receive(0.01)),
                   lambda: len(got) == len(units) - len(kinds))  # fmt: skip
    finally:
        link.close()
    assert len(got) == len(units) - len(kinds)
    assert (link.bad_frames, link.unknown_frames) == (len(kinds), 0)
    assert {m.get_type() for m in got} <= {"HEARTBEAT", "PARAM_REQUEST_READ", "COMMAND_LONG",
                                           "HIL_ACTUATOR_CONTROLS"}  # fmt: skip


def test_a_udp_mavlink_link_counts_a_truncated_datagram_and_keeps_the_next_frame():
    units, kinds = _corpus(datagram=True)
    link = MavlinkLink("udpin:127.0.0.1:0")
    got = []
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as px4:
            for k, unit in enumerate(units):
                px4.sendto(unit, ("127.0.0.1", link.local_port))
                if k % 50 == 49:
                    got += link.receive()
            _drain(lambda: got.extend(link.receive()), lambda: len(got) == len(units) - len(kinds))
    finally:
        link.close()
    assert (len(got), link.bad_frames) == (len(units) - len(kinds), len(kinds))


def _servo(rng, frame_count):
    return struct.pack("<HHI16H", 18458, 400, frame_count, *[int(v) for v in
                       rng.integers(1100, 1900, 16)])  # fmt: skip


def test_json_endpoint_counts_every_packet_that_is_no_servo_packet():
    rng = np.random.default_rng(SEED)
    units, bad = [], 0
    for k in range(N_UNITS):
        good = _servo(rng, k)
        if rng.random() < 1 / 3:
            kind = int(rng.integers(0, 5))
            units.append(
                [
                    bytes(int(rng.integers(0, 100))),  # zeros, of any length
                    bytes(40),  # zeros of a servo packet's length: magic 0
                    good[: int(rng.integers(0, 40))],  # truncated
                    good[:8] + struct.pack("<H", int(rng.integers(2601, 65535))) + good[10:],  # PWM
                    bytes(rng.integers(0, 256, int(rng.integers(1, 100))).tolist()),  # random
                ][kind]
            )
            bad += 1
        units.append(good)
    with (
        pytest.warns(RuntimeWarning, match="ignored a UDP packet"),
        JsonSitlEndpoint("127.0.0.1", 0, timeout_s=1.0) as endpoint,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sitl,
    ):
        sitl.bind(("127.0.0.1", 0))
        frames = []
        for unit in units:
            sitl.sendto(unit, ("127.0.0.1", endpoint.port))
            if unit[:2] == b"\x1aH" and len(unit) == 40 and len(frames) < N_UNITS:
                got = endpoint.receive(2.0)
                if got is not None:
                    frames.append(got[0].frame_count)
        while len(frames) < N_UNITS and (got := endpoint.receive(0.5)) is not None:
            frames.append(got[0].frame_count)
    assert frames == list(range(N_UNITS))
    assert endpoint.bad_packets == bad and endpoint.foreign_packets == 0


@pytest.mark.parametrize("listener", ["vehicle", "json"])
def test_random_datagrams_never_crash_a_listener(listener):
    """Anything at all, start bytes included: each datagram ends as at least one counted
    outcome (a bad frame or a message), nothing raises."""
    rng = np.random.default_rng(SEED + 1)
    datagrams = [bytes(rng.integers(0, 256, int(rng.integers(0, 600))).tolist())
                 for _ in range(N_UNITS)]  # fmt: skip
    datagrams = [d or b"\xfd" for d in datagrams]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        if listener == "vehicle":
            endpoint = _vehicle_endpoint("udpin:127.0.0.1:0")
            try:
                for k, d in enumerate(datagrams):
                    sender.sendto(d, ("127.0.0.1", endpoint.port))
                    if k % 50 == 49:
                        endpoint.receive()
                endpoint.receive()
                s = endpoint.stats
                # every datagram ends as a bad frame or a message (maybe of an unknown id)
                assert s.bad_frames + s.frames_received >= len(datagrams)
            finally:
                endpoint.close()
        else:
            with pytest.warns(RuntimeWarning), JsonSitlEndpoint("127.0.0.1", 0) as endpoint:
                for k, d in enumerate(datagrams):
                    sender.sendto(d, ("127.0.0.1", endpoint.port))
                    if k % 25 == 24:  # within the socket buffer
                        assert endpoint.receive(0.05) is None
                assert endpoint.receive(0.2) is None
            assert endpoint.bad_packets == len(datagrams)
