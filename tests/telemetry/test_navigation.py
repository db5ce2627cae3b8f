"""Underwater navigation (issue 17): the DVL and USBL models against their stated statistics
(auvsim.physics.navigation_sensors), and their MAVLink encodings against the autopilots' own field
definitions (telemetry.autopilots.navigation): decoded by pymavlink, read as ArduPilot's
AP_VisualOdom / AP_GPS_MAV and PX4's SimulatorMavlink read them."""

from __future__ import annotations

import datetime
import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from auvsim.errors import ConfigError
from auvsim.physics.navigation_sensors import (
    DVL_A50,
    USBL_UGPS_G2,
    DvlModel,
    DvlSpec,
    NavigationSuite,
    UsblModel,
    UsblSpec,
)
from auvsim.scenarios.bridged import load_bridged_scenario, parse_bridged_scenario
from telemetry.autopilots import navigation as nav
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
from telemetry.mavlink.transport import MavlinkLink, free_port
from telemetry.record import STATE_CHANNELS

QUIET = DvlSpec(0.5, 50.0, 3.0, 5.0, 0.01, 0.002, 0.0)  # A50 geometry, no dropouts


def make_row(**changes) -> dict:
    row = dict.fromkeys(STATE_CHANNELS, 0.0)
    row.update(changes)
    return row


# ============================================================================ DVL
def test_the_dvl_locks_on_the_worlds_seafloor_only():
    """The suite reads the row's altitude (the simulator's, over the world's floor): a
    sample in range is valid, one with no floor (None or NaN) or out of range is not."""
    from auvsim.physics.ocean import OceanConfig, SeafloorConfig
    from auvsim.physics.simulator import Simulator

    sim = Simulator(ocean=OceanConfig(seafloor=SeafloorConfig(depth_m=30.0)))
    sim.reset(position_ned_m=(0.0, 0.0, 7.0))
    assert sim.altitude_m() == pytest.approx(23.0, abs=1e-12)  # floor depth - depth
    quiet = NavigationSuite(0, dvl=QUIET, usbl=None)
    for k, (altitude, valid) in enumerate(((sim.altitude_m(), True), (None, False),
                                           (math.nan, False), (60.0, False))):  # fmt: skip
        reading = quiet.sample(k * 1.0, make_row(down_m=7.0, u_m_s=2.0, altitude_m=altitude))
        assert reading.dvl.valid is valid, altitude
    reading = quiet.sample(10.0, make_row(down_m=7.0, u_m_s=2.0))  # a row without altitude
    assert not reading.dvl.valid


def test_dvl_noise_is_a_fraction_of_speed_plus_a_floor():
    dvl = DvlModel(QUIET, 3)
    v = np.array([2.0, 0.1, -0.05])
    speed = np.linalg.norm(v)
    samples = np.array([dvl.measure(0.0, v, 10.0).velocity_body_m_s for _ in range(6000)])
    expected = math.sqrt((0.01 * speed) ** 2 + 0.002**2)  # quadrature sum, the spec's model
    # 6000 samples: a std's standard error is sigma / sqrt(2 N) = 0.9 %.
    assert samples.std(axis=0) == pytest.approx(np.full(3, expected), rel=0.05)
    assert np.abs(samples.mean(axis=0) - v).max() < 4 * expected / math.sqrt(6000)
    still = np.array([dvl.measure(0.0, [0, 0, 0], 10.0).velocity_body_m_s for _ in range(6000)])
    assert still.std(axis=0) == pytest.approx(np.full(3, 0.002), rel=0.05)  # the floor


def test_dvl_drops_out_at_its_rate_and_outside_its_altitude_and_speed_range():
    dvl = DvlModel(DVL_A50, 11)
    valid = [dvl.measure(0.0, [2.0, 0, 0], 10.0).valid for _ in range(20000)]
    p = 1.0 - np.mean(valid)
    # Binomial: sigma of the share is sqrt(p (1 - p) / N) = 0.1 % at p = 2 %.
    assert p == pytest.approx(DVL_A50.dropout_probability, abs=4 * math.sqrt(0.02 * 0.98 / 20000))
    gate = DvlModel(QUIET, 0)
    for altitude, ok in ((0.49, False), (0.5, True), (50.0, True), (50.01, False), (-1.0, False)):
        reading = gate.measure(0.0, [2.0, 0.0, 0.0], altitude)
        assert reading.valid is ok, altitude
        assert bool(np.all(np.isnan(reading.velocity_body_m_s))) is (not ok)
    assert not gate.measure(0.0, [3.1, 0.0, 0.0], 10.0).valid  # faster than it can lock


def test_dvl_samples_at_its_rate():
    dvl = DvlModel(QUIET, 0)
    times = [k * 0.0025 for k in range(4001)]  # 10 s at SITL's 400 Hz
    sampled = [t for t in times if dvl.sample(t, [2.0, 0, 0], 10.0) is not None]
    assert len(sampled) == 51  # 5 Hz over 10 s, both ends
    assert np.diff(sampled) == pytest.approx(np.full(50, 0.2), abs=0.0026)


def test_dvl_spec_refuses_bad_values():
    with pytest.raises(ValueError, match="min_altitude_m < max_altitude_m"):
        DvlSpec(5.0, 1.0, 3.0, 5.0, 0.01, 0.0, 0.0)
    with pytest.raises(ValueError, match="noise_fraction"):
        DvlSpec(0.1, 1.0, 3.0, 5.0, -0.01, 0.0, 0.0)


# ============================================================================ USBL
def test_usbl_noise_grows_with_slant_range():
    spec = UsblSpec(1.0, 0.01, 0.1, 300.0, 1500.0, 0.2, 0.0)
    usbl = UsblModel(spec, 5)
    truth = np.array([60.0, 80.0, 0.0])  # 100 m from the transceiver at the origin
    errors = np.array([usbl.ping(0.0, truth).position_ned_m - truth for _ in range(5000)])
    sigma = math.hypot(0.01 * 100.0, 0.1)
    assert errors.std(axis=0) == pytest.approx(np.full(3, sigma), rel=0.05)
    near = np.array([usbl.ping(0.0, [3.0, 4.0, 0.0]).position_ned_m for _ in range(5000)])
    assert near.std(axis=0) == pytest.approx(np.full(3, math.hypot(0.05, 0.1)), rel=0.05)
    assert usbl.ping(0.0, [301.0, 0.0, 0.0]) is None  # out of range


def test_usbl_fixes_come_every_interval_late_by_the_travel_time():
    spec = UsblSpec(1.0, 0.0, 0.0, 300.0, 1500.0, 0.2, 0.0)
    usbl = UsblModel(spec, 0, transceiver_ned_m=(0.0, 0.0, 0.0))
    delivered = []
    for k in range(1001):  # 10 s at 100 Hz, the vehicle 150 m away, 7 m deep
        t = k * 0.01
        for fix in usbl.update(t, [150.0, 0.0, 7.0]):
            delivered.append((t, fix))
    slant = math.hypot(150.0, 7.0)
    latency = 2 * slant / 1500.0 + 0.2  # two-way travel time + processing = 0.4004 s
    assert len(delivered) == 10  # pings at 0..9 s; the one at 10 s is still in the water
    for t, fix in delivered:
        assert fix.available_s - fix.t_s == pytest.approx(latency)
        assert fix.t_s + latency <= t + 1e-9 < fix.t_s + latency + 0.01  # first step after
        assert fix.position_ned_m.tolist() == [150.0, 0.0, 7.0]
    assert np.diff([f.t_s for _, f in delivered]) == pytest.approx(np.ones(9))


def test_usbl_dropouts_at_the_stated_rate():
    usbl = UsblModel(USBL_UGPS_G2, 2)
    lost = np.mean([usbl.ping(0.0, [50.0, 0.0, 5.0]) is None for _ in range(20000)])
    sigma = math.sqrt(0.05 * 0.95 / 20000)
    assert lost == pytest.approx(USBL_UGPS_G2.dropout_probability, abs=4 * sigma)


def test_navigation_suite_is_seeded_and_gates_gps_at_the_surface():
    def readings(seed):
        suite = NavigationSuite(seed)
        out = []
        for k in range(400):
            row = make_row(north_m=2.0 * k * 0.01, down_m=6.0, u_m_s=2.0, altitude_m=24.0)
            r = suite.sample(k * 0.01, row)
            if r.dvl is not None:
                out.append(r.dvl.velocity_body_m_s.tolist())
            out.extend(f.position_ned_m.tolist() for f in r.usbl)
        return np.array(out)

    np.testing.assert_array_equal(readings(4), readings(4))  # NaN (a dropout) equals NaN
    assert readings(4).shape == readings(5).shape and not np.allclose(readings(4), readings(5))
    suite = NavigationSuite(0)
    assert suite.sample(0.0, make_row(down_m=0.2)).gps_surface
    assert not suite.sample(0.01, make_row(down_m=5.0)).gps_surface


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
    a, e2 = 6378137.0, 6.69437999014e-3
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


def test_ardusub_navigation_link_sends_dvl_and_usbl_to_a_mavlink_port():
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


# ============================================================================ scenarios
def test_shipped_scenarios_turn_the_navigation_on_over_the_worlds_floor():
    for name in ("px4_infante", "ardusub_infante", "ardusub_mission"):
        s = load_bridged_scenario(name)
        assert s.navigation.dvl == "a50" and s.navigation.usbl == "ugps_g2"
        assert s.ocean.seafloor.depth_m == 30.0  # [ocean.seafloor] of the file


def test_navigation_table_refuses_bad_values():
    base = '[autopilot]\nkind = "px4"\n[navigation]\n'
    with pytest.raises(ConfigError, match=r"\[navigation\] dvl"):
        parse_bridged_scenario(base + 'dvl = "a500"\n')
    with pytest.raises(ConfigError, match=r"seafloor_depth_m: the seafloor is the world's; set "
                                          r"\[ocean.seafloor\] depth_m"):
        parse_bridged_scenario(base + "seafloor_depth_m = 30\n")  # the old key, moved
    with pytest.raises(ConfigError, match="url"):
        parse_bridged_scenario(base + 'url = "tcp:127.0.0.1:5762"\n')  # px4: its HIL link
    settings = parse_bridged_scenario(base + 'dvl = "a50"\n').navigation
    with pytest.raises(ConfigError, match=r"locks on the seafloor: set \[ocean.seafloor\]"):
        settings.suite(0, None)
    usbl_only = parse_bridged_scenario(base + 'usbl = "ugps_g2"\n').navigation
    assert usbl_only.suite(0, None).dvl is None  # a USBL needs no floor


def test_cli_refuses_a_dvl_without_a_seafloor_before_opening_any_port(tmp_path, capsys):
    from auvsim.cli import main

    assert main(["hil", "--dvl", "a50", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[ocean.seafloor] depth_m" in err[0] and "--seafloor-depth" in err[0]
    assert err[0].startswith("auvsim hil: error: [navigation] dvl")
