"""A stand-in autopilot that answers at once: the baseline of ``auvsim bench --lockstep``.

Run as its own process (``python -m auvsim.bench.echo_peer px4 PORT SECONDS`` or ``ardusub
PORT SECONDS``), so that it takes no time from auvsim's interpreter. It does the least an
autopilot must: ``px4`` connects to auvsim's TCP port as PX4's ``simulator_mavlink`` does,
finds each HIL_SENSOR frame in the byte stream from the MAVLink 2 header alone and answers
it with one fixed HIL_ACTUATOR_CONTROLS (armed, motor at 0.5, fins over: the hull turns, so
its attitude changes every step); ``ardusub`` sends ArduSub's servo packets at 400 Hz, one per
JSON reply (motors 1 and 2 apart: a turn). A lockstep run against it measures auvsim's
own ceiling: the wait is only the loopback latency and the peer's few microseconds.
"""

from __future__ import annotations

import struct
import sys
import time

from pymavlink.dialects.v20 import common as mavlink

from telemetry.autopilots.ardupilot_json import servo_packet_bytes
from telemetry.mavlink.transport import Transport, parse_url

HIL_SENSOR_ID = mavlink.MAVLINK_MSG_ID_HIL_SENSOR
SERVO_PWM = (1600, 1700, 1550) + (1500,) * 13


def _actuator_frame() -> bytes:
    mav = mavlink.MAVLink(None, 1, 1)
    controls = [0.0] * 16
    controls[1], controls[2], controls[3] = 0.05, 0.2, 0.5  # stern, rudder, motor: a turn
    return mav.hil_actuator_controls_encode(1, controls, 128, 0).pack(mav)


def _hil_sensor_frames(buffer: bytes) -> tuple[int, bytes]:
    """HIL_SENSOR frames at the start of ``buffer`` (MAVLink 2 headers only) and the rest."""
    count = 0
    while len(buffer) >= 12 and buffer[0] == 0xFD:
        size = 12 + buffer[1] + (13 if buffer[2] & 1 else 0)
        if len(buffer) < size:
            break
        (msgid,) = struct.unpack("<I", buffer[7:10] + b"\0")
        count += msgid == HIL_SENSOR_ID
        buffer = buffer[size:]
    if buffer and buffer[0] != 0xFD:  # resynchronise on the next start byte
        start = buffer.find(b"\xfd")
        buffer = b"" if start < 0 else buffer[start:]
    return count, buffer


def px4(port: int, seconds: float) -> None:
    """Answer every HIL_SENSOR on a TCP connection to 127.0.0.1:``port`` for ``seconds``."""
    deadline = time.monotonic() + seconds
    url = parse_url(f"tcp:127.0.0.1:{port}")
    while True:
        try:
            transport = Transport(url)
            break
        except OSError:
            if time.monotonic() > deadline:
                return
            time.sleep(0.05)
    reply = _actuator_frame()
    buffer = b""
    while time.monotonic() < deadline and transport.connections:
        transport.wait(0.5)
        for _, data in transport.receive():
            count, buffer = _hil_sensor_frames(buffer + data)
            if count:
                transport.send(reply * count)
    transport.close()


def ardusub(port: int, seconds: float) -> None:
    """Send servo packets to 127.0.0.1:``port``, one per reply, for ``seconds``."""
    deadline = time.monotonic() + seconds
    transport = Transport(parse_url(f"udpout:127.0.0.1:{port}"))
    frame = 0
    while time.monotonic() < deadline:
        frame += 1
        transport.send(servo_packet_bytes(400, frame, SERVO_PWM))
        transport.wait(0.2)  # unanswered (auvsim not listening yet): the next frame goes out
        transport.receive()
    transport.close()


def main(argv: list[str]) -> int:
    kind, port, seconds = argv[0], int(argv[1]), float(argv[2])
    {"px4": px4, "ardusub": ardusub}[kind](port, seconds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
