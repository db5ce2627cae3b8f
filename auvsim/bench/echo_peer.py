"""A stand-in autopilot that answers at once: the baseline of ``auvsim bench --lockstep``.

Run as its own process (``python -m auvsim.bench.echo_peer px4 PORT SECONDS`` or ``ardusub
PORT SECONDS``), so that it takes no time from auvsim's interpreter. It does the least an
autopilot must: ``px4`` connects to auvsim's TCP port as PX4's ``simulator_mavlink`` does,
finds each HIL_SENSOR frame in the byte stream from the MAVLink 2 header alone and answers
it with one fixed HIL_ACTUATOR_CONTROLS (armed, motor at 0.5); ``ardusub`` sends ArduSub's
servo packets at 400 Hz, one per JSON reply. A lockstep run against it measures auvsim's
own ceiling: the wait is only the loopback latency and the peer's few microseconds.
"""

from __future__ import annotations

import socket
import struct
import sys
import time

from pymavlink.dialects.v20 import common as mavlink

from telemetry.autopilots.ardupilot_json import servo_packet_bytes

HIL_SENSOR_ID = mavlink.MAVLINK_MSG_ID_HIL_SENSOR
SERVO_PWM = (1500, 1500, 1500) + (1500,) * 13


def _actuator_frame() -> bytes:
    mav = mavlink.MAVLink(None, 1, 1)
    controls = [0.0] * 16
    controls[3] = 0.5
    return mav.hil_actuator_controls_encode(1, controls, 128, 0).pack(mav)


def px4(port: int, seconds: float) -> None:
    """Answer every HIL_SENSOR on a TCP connection to 127.0.0.1:``port`` for ``seconds``."""
    deadline = time.monotonic() + seconds
    while True:
        try:
            conn = socket.create_connection(("127.0.0.1", port), timeout=1.0)
            break
        except OSError:
            if time.monotonic() > deadline:
                return
            time.sleep(0.05)
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    reply = _actuator_frame()
    buffer = b""
    with conn:
        while time.monotonic() < deadline:
            try:
                data = conn.recv(65535)
            except (TimeoutError, OSError):
                return
            if not data:
                return
            buffer += data
            answers = 0
            while len(buffer) >= 12 and buffer[0] == 0xFD:
                size = 12 + buffer[1] + (13 if buffer[2] & 1 else 0)
                if len(buffer) < size:
                    break
                (msgid,) = struct.unpack("<I", buffer[7:10] + b"\0")
                answers += msgid == HIL_SENSOR_ID
                buffer = buffer[size:]
            if buffer and buffer[0] != 0xFD:  # resynchronise on the next start byte
                start = buffer.find(b"\xfd")
                buffer = b"" if start < 0 else buffer[start:]
            if answers:
                conn.sendall(reply * answers)


def ardusub(port: int, seconds: float) -> None:
    """Send servo packets to 127.0.0.1:``port``, one per reply, for ``seconds``."""
    deadline = time.monotonic() + seconds
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(0.2)
        frame = 0
        while time.monotonic() < deadline:
            frame += 1
            sock.sendto(servo_packet_bytes(400, frame, SERVO_PWM), ("127.0.0.1", port))
            try:
                sock.recvfrom(65535)
            except TimeoutError:
                pass  # not answered (auvsim not listening yet): the next frame goes out
            except ConnectionRefusedError:
                time.sleep(0.05)


def main(argv: list[str]) -> int:
    kind, port, seconds = argv[0], int(argv[1]), float(argv[2])
    {"px4": px4, "ardusub": ardusub}[kind](port, seconds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
