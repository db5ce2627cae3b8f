"""The ground-station telemetry sink (telemetry.gcs.stream.MavlinkSink): loopback round trips
decoded by pymavlink.

Network: loopback only, socket timeouts <= 2 s.
"""

from __future__ import annotations

import math
import socket
import time
import warnings

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from telemetry.gcs.stream import MavlinkSink
from telemetry.mavlink.geodesy import depth_from_pressure_m
from telemetry.mavlink.transport import MavlinkUnavailableWarning, free_port
from tests.oracles import ned_to_geodetic

#: The model's water (model/infante.xml rho_kg_m3, <option gravity>) for SCALED_PRESSURE.
RHO_G = (1025.0, 9.81)
WATER = {"water_density_kg_m3": RHO_G[0], "gravity_m_s2": RHO_G[1]}

ORIGIN = (38.6916, -9.2160, 0.0)


# ============================================================================ loopback
def listener(port):
    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="common")


def drain(connection, timeout_s=0.5):
    messages = []
    while (m := connection.recv_match(blocking=True, timeout=timeout_s)) is not None:
        messages.append(m)
    return messages


def test_sink_udp_round_trip_decodes_the_row_at_the_configured_rate(make_row):
    port = free_port(kind=socket.SOCK_DGRAM)
    gcs = listener(port)
    row = make_row(
        north_m=12.0, east_m=-7.5, down_m=4.25, roll_rad=0.05, pitch_rad=-0.1, yaw_rad=1.2
    )
    row.update(u_m_s=1.9, v_m_s=0.1, w_m_s=-0.05, r_rad_s=0.02, rudder_rad=0.1, thrust_n=300.0)
    try:
        with MavlinkSink(f"udpout:127.0.0.1:{port}", system_id=7, rate_hz=5.0, **WATER) as sink:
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
    assert depth_from_pressure_m(
        by_type["SCALED_PRESSURE"].press_abs * 100, *RHO_G
    ) == pytest.approx(4.25, abs=1e-3)


def test_sink_udpin_answers_the_ground_station_that_spoke_first(make_row):
    port = free_port(kind=socket.SOCK_DGRAM)
    with MavlinkSink(f"udpin:127.0.0.1:{port}", **WATER) as sink:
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


def test_sink_unreachable_endpoint_warns_once_and_keeps_going(make_row):
    port = free_port(kind=socket.SOCK_DGRAM)  # nobody listens: ICMP port unreachable on loopback
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with MavlinkSink(f"udpout:127.0.0.1:{port}", **WATER) as sink:
            for k in range(40):
                sink.log_row(k * 0.1, make_row())
        with MavlinkSink(f"tcp:127.0.0.1:{free_port(kind=socket.SOCK_STREAM)}", **WATER) as sink:
            for k in range(5):
                sink.log_row(k * 0.1, make_row())
    unavailable = [w for w in caught if issubclass(w.category, MavlinkUnavailableWarning)]
    assert len(unavailable) == 2, [str(w.message) for w in caught]
    assert "udpout:127.0.0.1" in str(unavailable[0].message)
    assert unavailable[0].filename == __file__  # points at the caller, not at pymavlink
