"""Underwater navigation (issue 17) on the autopilot links: the DVL and USBL MAVLink
encodings (telemetry.autopilots.navigation) against the autopilots' own field definitions,
decoded by pymavlink and read as ArduPilot's AP_VisualOdom / AP_GPS_MAV and PX4's
SimulatorMavlink read them."""

from __future__ import annotations

import datetime
import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from auvsim.physics.navigation_sensors import (
    NavigationSuite,
    UsblSpec,
)
from telemetry.autopilots import navigation as nav
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
from telemetry.mavlink.transport import MavlinkLink, free_port
from tests.oracles import WGS84_A_M, WGS84_E2


# ============================================================================ encodings
def _decode(message, dialect=mavlink):
    mav = dialect.MAVLink(None, 1, 1)
    (decoded,) = [m for m in [mav.parse_char(message.pack(mav))] if m is not None]
    return decoded


def test_vision_position_delta_is_the_body_frame_displacement():
    """Heading east (yaw 90 deg), pitched, at 7 m: position_delta is still (forward, right,
    down) = v dt in the body -- AP_VisualOdom passes it on unrotated (orientation NONE) and
    EKF3's body-frame odometry divides by time_delta_usec."""
    v = np.array([1.98, 0.05, -0.02])
    fields = nav.vision_position_delta_fields(12.0, 0.2, v, (0.001, -0.002, 0.02), 0.02)
    msg = _decode(nav.vision_position_delta(**fields), apm)
    assert msg.get_type() == "VISION_POSITION_DELTA"
    delta = np.array(msg.position_delta)
    assert delta / (msg.time_delta_usec * 1e-6) == pytest.approx(v, rel=1e-6)  # EKF3's velocity
    assert msg.time_delta_usec == 200000 and msg.time_usec == 12_000_000
    assert msg.angle_delta == pytest.approx([0.001, -0.002, 0.02])
    # EKF3: err = VERR_MIN + (VERR_MAX - VERR_MIN)(1 - conf / 100); 0.02 m/s is below the min.
    assert msg.confidence == 100
    assert nav.confidence_pct(0.5) == 50 and nav.confidence_pct(2.0) == 0


def test_gps_input_carries_the_fix_as_ap_gps_mav_reads_it():
    north, east, down = 60.0, -80.0, 7.0
    fields = nav.gps_input_fields(100.0, (north, east, down), 1.2, origin=DEFAULT_ORIGIN)
    msg = _decode(mavlink.MAVLink_gps_input_message(**fields))
    # WGS84 radii of curvature at the origin (meridian M, prime vertical N), written out here.
    a, e2 = WGS84_A_M, WGS84_E2
    phi = math.radians(DEFAULT_ORIGIN[0])
    w = 1.0 - e2 * math.sin(phi) ** 2
    meridian, prime = a * (1 - e2) / w**1.5, a / math.sqrt(w)
    n = math.radians(msg.lat * 1e-7 - DEFAULT_ORIGIN[0]) * meridian
    e = math.radians(msg.lon * 1e-7 - DEFAULT_ORIGIN[1]) * prime * math.cos(phi)
    assert (n, e) == pytest.approx((north, east), abs=0.02)  # degE7 = 1.1 cm of latitude
    assert msg.alt == pytest.approx(-7.0)  # AMSL [m]: 7 m below the surface
    assert msg.horiz_accuracy == pytest.approx(1.2) and msg.fix_type == 3
    flags = msg.ignore_flags
    assert flags & mavlink.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ
    assert flags & mavlink.GPS_INPUT_IGNORE_FLAG_VEL_VERT
    assert not flags & mavlink.GPS_INPUT_IGNORE_FLAG_HORIZONTAL_ACCURACY
    assert not flags & mavlink.GPS_INPUT_IGNORE_FLAG_ALT
    # GPS time: 2026-01-01 00:00 UTC is 16,797 days after the GPS epoch 1980-01-06 (a
    # Sunday): week 2399, day 4 (Thursday); no leap seconds in GPS time.
    days = (datetime.date(2026, 1, 1) - datetime.date(1980, 1, 6)).days
    assert (msg.time_week, msg.time_week_ms) == (days // 7, ((days % 7) * 86400 + 100) * 1000)


def test_odometry_is_a_body_frame_velocity_for_ekf2():
    """PX4's SimulatorMavlink: child_frame_id BODY_FRD -> VELOCITY_FRAME_BODY_FRD, the
    variances from velocity_covariance[0], [6], [11], estimator VISION -> visual odometry;
    NaN position and quaternion are ignored (isAllFinite)."""
    fields = nav.odometry_velocity_fields(3.0, (1.9, -0.1, 0.05), 0.03, time_offset_s=1.0)
    msg = _decode(mavlink.MAVLink_odometry_message(**fields))
    assert msg.child_frame_id == mavlink.MAV_FRAME_BODY_FRD
    assert msg.estimator_type == mavlink.MAV_ESTIMATOR_TYPE_VISION
    assert (msg.vx, msg.vy, msg.vz) == pytest.approx((1.9, -0.1, 0.05), rel=1e-6)
    cov = np.array(msg.velocity_covariance)
    assert cov[[0, 6, 11]] == pytest.approx(np.full(3, 0.03**2), rel=1e-5)
    assert np.count_nonzero(cov) == 3
    assert all(math.isnan(x) for x in (msg.x, msg.y, msg.z, *msg.q))
    assert msg.time_usec == 4_000_000


def test_usbl_hil_gps_is_a_degraded_fix():
    fields = nav.usbl_hil_gps_fields(5.0, (10.0, 20.0, 6.0), 1.5)
    msg = _decode(mavlink.MAVLink_hil_gps_message(**fields))
    assert msg.eph == 150 and msg.epv == 150  # PX4: gps.eph = eph * 1e-2 [m]
    assert msg.alt == -6000 and msg.vel == 65535 and msg.cog == 65535


def test_fix_repeater_resends_the_latest_fix_at_its_rate_until_stale():
    class Fix:
        t_s = 0.0

    repeater = nav.FixRepeater(rate_hz=5.0, max_age_s=2.0)
    repeater.new(Fix())
    sent = [t for t in np.arange(0.0, 3.0, 0.01) if repeater.due(float(t)) is not None]
    assert len(sent) == 11  # 0, 0.2, ..., 2.0 s: then older than 2 s
    assert np.diff(sent) == pytest.approx(np.full(10, 0.2), abs=0.011)


def test_ardusub_navigation_link_sends_dvl_and_usbl_to_a_mavlink_port(make_row):
    """auvsim's companion link against a MAVLink TCP server (as SITL's SERIAL1): it connects
    lazily, sends VISION_POSITION_DELTA at the DVL's rate and GPS_INPUT at 5 Hz."""
    port = free_port()
    link = nav.ArduSubNavigationLink(f"tcp:127.0.0.1:{port}")
    suite = NavigationSuite(1, usbl=UsblSpec(1.0, 0.01, 0.1, 300.0, 1500.0, 0.2, 0.0))
    row = make_row(north_m=40.0, down_m=6.0, u_m_s=2.0, yaw_rad=1.0, altitude_m=24.0)
    link.send(0.0, suite.sample(0.0, row), row)  # no server yet: nothing, no error
    assert not link.connected
    server = MavlinkLink(f"tcpin:127.0.0.1:{port}")
    received = []
    try:
        for k in range(1, 301):  # 3 s at 100 Hz
            t = k * 0.01
            link.send(t, suite.sample(t, row), row)
            server.accept(0.0)
            received.extend(server.receive(0.0))
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and len(received) < 20:
            received.extend(server.receive(0.1))
    finally:
        link.close()
        server.close()
    kinds = [m.get_type() for m in received]
    # The common-dialect server cannot decode VISION_POSITION_DELTA (id 11011): count GPS.
    gps = [m for m in received if m.get_type() == "GPS_INPUT"]
    assert link.counts["vision_position_delta"] >= 9  # 5 Hz over the 2 s after connecting
    assert 8 <= len(gps) <= 11, kinds  # 5 Hz after connecting at t = 1 s
    assert gps[-1].alt == pytest.approx(-6.0, abs=1.0)
    assert "HEARTBEAT" in kinds
