"""The MAVLink message mapping of telemetry.mavlink (messages, geodesy, URL parsing): pure
functions of a state row, the flat-earth position against exact WGS84 (tests.oracles)."""

from __future__ import annotations

import math

import pytest

from telemetry.mavlink.geodesy import depth_from_pressure_m, flat_earth_lat_lon
from telemetry.mavlink.messages import (
    attitude_fields,
    global_position_int_fields,
    local_position_ned_fields,
    scaled_pressure_fields,
    servo_output_raw_fields,
    vfr_hud_fields,
)
from telemetry.mavlink.transport import MavlinkUrlError, parse_url
from tests.oracles import ned_to_geodetic

#: The model's water: model/infante.xml rho_kg_m3 and <option gravity>.
RHO_G = (1025.0, 9.81)

ORIGIN = (38.6916, -9.2160, 0.0)


# ============================================================================ mapping
def test_attitude_fields_carry_euler_angles_and_body_rates(make_row):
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


def test_local_position_ned_rotates_body_velocity_into_ned(make_row):
    # Heading east (yaw 90 deg) at u = 2 m/s: velocity 2 m/s east.
    f = local_position_ned_fields(
        0.0, make_row(north_m=5, east_m=-3, down_m=7, yaw_rad=math.pi / 2, u_m_s=2.0)
    )
    assert (f["x"], f["y"], f["z"]) == (5, -3, 7)
    assert (f["vx"], f["vy"], f["vz"]) == pytest.approx((0.0, 2.0, 0.0), abs=1e-12)
    # Nose up 30 deg at u = 1 m/s: climbing, v_down = -sin 30 deg; sway v = 1 heads east.
    f = local_position_ned_fields(0.0, make_row(pitch_rad=math.radians(30), u_m_s=1.0, v_m_s=1.0))
    assert (f["vx"], f["vy"], f["vz"]) == pytest.approx((math.cos(math.radians(30)), 1.0, -0.5))


@pytest.mark.parametrize("origin", [ORIGIN, (-45.0, 170.0, 10.0), (0.0, 0.0, 0.0)])
@pytest.mark.parametrize("north, east", [(300.0, 0.0), (0.0, -300.0), (-212.0, 212.0)])
def test_flat_earth_lat_lon_matches_exact_wgs84_to_1e7_deg(origin, north, east, make_row):
    lat, lon = flat_earth_lat_lon(north, east, *origin)
    ref_lat, ref_lon, _ = ned_to_geodetic(north, east, 0.0, *origin)
    assert abs(lat - ref_lat) < 1e-7 and abs(lon - ref_lon) < 1e-7
    # ... and the integer degE7 fields of GLOBAL_POSITION_INT round the same value.
    f = global_position_int_fields(0.0, make_row(north_m=north, east_m=east), origin)
    assert abs(f["lat"] - ref_lat * 1e7) <= 1.5 and abs(f["lon"] - ref_lon * 1e7) <= 1.5


def test_global_position_depth_is_negative_altitude_and_heading_in_cdeg(make_row):
    f = global_position_int_fields(0.0, make_row(down_m=12.5, yaw_rad=-math.pi / 2), (0, 0, 3.0))
    assert f["alt"] == -9500 and f["relative_alt"] == -12500  # mm: 3 m AMSL origin
    assert f["hdg"] == 27000  # yaw -90 deg = heading 270 deg
    hud = vfr_hud_fields(make_row(down_m=12.5, u_m_s=1.5, thrust_n=750.0), 3.0)
    assert hud["alt"] == -9.5 and hud["heading"] == 0 and hud["throttle"] == 50
    assert hud["airspeed"] == hud["groundspeed"] == 1.5


def test_servo_output_scaling_of_fins_and_thrust(make_row):
    row = make_row(rudder_rad=math.radians(45), stern_rad=math.radians(-22.5), thrust_n=-250.0)
    f = servo_output_raw_fields(0.0, row)
    # 1500 us + 500 us * angle / 45 deg; thrust / 1500 N forward, / 500 N reverse.
    assert (f["servo1_raw"], f["servo2_raw"], f["servo3_raw"]) == (2000, 1250, 1250)
    f = servo_output_raw_fields(0.0, make_row(rudder_rad=math.radians(60), thrust_n=1200.0))
    assert (f["servo1_raw"], f["servo2_raw"], f["servo3_raw"]) == (2000, 1500, 1900)


def test_scaled_pressure_is_hydrostatic_and_inverts_to_depth(make_row):
    f = scaled_pressure_fields(0.0, make_row(down_m=10.0), *RHO_G)
    assert f["press_abs"] == pytest.approx((101325.0 + 1025.0 * 9.81 * 10.0) / 100.0)
    assert depth_from_pressure_m(f["press_abs"] * 100.0, *RHO_G) == pytest.approx(10.0)
    assert scaled_pressure_fields(0.0, make_row(down_m=-1.0), *RHO_G)["press_abs"] == 1013.25


def test_bad_url_names_url_and_accepted_forms():
    for url in ("udp:127.0.0.1", "serial:/dev/ttyACM0", "udpout:127.0.0.1:99999", "tcp::5"):
        with pytest.raises(MavlinkUrlError, match="accepted forms") as info:
            parse_url(url)
        message = str(info.value)
        assert repr(url) in message and "udpout:HOST:PORT" in message and "tcp:HOST:PORT" in message
    assert str(parse_url("udpin:0.0.0.0:14550")) == "udpin:0.0.0.0:14550"
