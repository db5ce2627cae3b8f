"""PX4 HIL messages of one state row: the sensor readings, GPS and ground truth, encoded.

Imports nothing from :mod:`auvsim`. What :class:`telemetry.autopilots.px4_hil.HilBridge`
sends to PX4's simulator MAVLink API (``simulator_mavlink``): keyword arguments of
HIL_SENSOR (:func:`hil_sensor_fields`), HIL_GPS (:func:`hil_gps_fields`) and
HIL_STATE_QUATERNION (:func:`hil_state_quaternion_fields`). Frames (docs/design.md §2): world
NED, body FRD.

**Sensors**: the bridge encodes readings, it does not model instruments. Its ``sensors``
(:class:`telemetry.autopilots.px4_hil.SensorModel`, e.g.
``auvsim.physics.inertial_sensors.SensorSuite``, handed in by the caller) reads a row;
without one the readings are the row's truth in a constant magnetic field
(:func:`truth_readings`). HIL_SENSOR carries the IMU's angular rate [rad/s] and specific
force [m/s^2] in body FRD, the magnetometer [gauss], and the depth sensor's depth as
the ICAO standard-atmosphere pressure [hPa] of altitude ``origin_alt - depth`` (PX4
turns baro into altitude with the ISA: its altitude is then minus the measured depth);
``pressure_alt`` [m], 15 degC. PX4 flags a value that repeats 100 times as stale, so
PX4 needs noisy sensors (``auvsim.physics.inertial_sensors.TYPICAL``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from telemetry.attitude import attitude_matrix, attitude_quaternion
from telemetry.autopilots.autopilot_io import specific_force_body
from telemetry.mavlink.geodesy import (
    DEFAULT_ORIGIN,
    STANDARD_GRAVITY_M_S2,
    flat_earth_lat_lon,
    isa_pressure_pa,
)
from telemetry.mavlink.messages import deg_e7, int16, ned_velocity_m_s, time_usec

#: A fixed Earth field [gauss, NED] for truth readings without a sensor model (about the
#: WMM2025 field off Lisbon).
DEFAULT_FIELD_NED_GAUSS = (0.27, -0.01, 0.34)
#: HIL_SENSOR.fields_updated: accel, gyro, mag (bits 0-8), abs/diff pressure, pressure
#: altitude, temperature (bits 9-12).
HIL_SENSOR_ALL_FIELDS = 0x1FFF


class SensorReadings(Protocol):
    """What HIL_SENSOR encodes of one sample (body FRD; SI units, field in gauss)."""

    gyro_rad_s: np.ndarray  # angular rate [rad/s], shape (3,)
    accel_m_s2: np.ndarray  # specific force [m/s^2], shape (3,)
    mag_gauss: np.ndarray  # magnetic field [gauss], shape (3,)
    depth_m: float  # measured depth [m]


@dataclass
class TruthReadings:
    """Noise-free :class:`SensorReadings` of a row (see :func:`truth_readings`)."""

    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    mag_gauss: np.ndarray
    depth_m: float


def truth_readings(row: Mapping[str, float], field_ned_gauss=DEFAULT_FIELD_NED_GAUSS):
    """The row's true rates, specific force (:func:`specific_force_body`), depth, and the
    NED field ``field_ned_gauss`` [gauss] seen in the body."""
    return TruthReadings(
        gyro_rad_s=np.array([row["p_rad_s"], row["q_rad_s"], row["r_rad_s"]], dtype=float),
        accel_m_s2=specific_force_body(row),
        mag_gauss=attitude_matrix(row, transposed=True) @ np.asarray(field_ned_gauss, float),
        depth_m=float(row["down_m"]),
    )


def hil_sensor_fields(
    t_s: float,
    row: Mapping[str, float],
    origin=DEFAULT_ORIGIN,
    field_ned_gauss=DEFAULT_FIELD_NED_GAUSS,
    sample: SensorReadings | None = None,
    time_offset_s: float = 0.0,
) -> dict:
    """HIL_SENSOR keyword arguments of one row (module docstring).

    ``sample`` holds the measured readings (:class:`SensorReadings`); without it the
    readings are the truth of ``row`` in a field ``field_ned_gauss`` [gauss].
    """
    if sample is None:
        sample = truth_readings(row, field_ned_gauss)
    altitude = origin[2] - sample.depth_m
    return {
        "time_usec": time_usec(t_s, time_offset_s),
        "xacc": float(sample.accel_m_s2[0]),
        "yacc": float(sample.accel_m_s2[1]),
        "zacc": float(sample.accel_m_s2[2]),
        "xgyro": float(sample.gyro_rad_s[0]),
        "ygyro": float(sample.gyro_rad_s[1]),
        "zgyro": float(sample.gyro_rad_s[2]),
        "xmag": float(sample.mag_gauss[0]),
        "ymag": float(sample.mag_gauss[1]),
        "zmag": float(sample.mag_gauss[2]),
        "abs_pressure": isa_pressure_pa(altitude) / 100.0,
        "diff_pressure": 0.0,
        "pressure_alt": altitude,
        "temperature": 15.0,
        "fields_updated": HIL_SENSOR_ALL_FIELDS,
    }


def hil_gps_fields(
    t_s: float, row: Mapping[str, float], origin=DEFAULT_ORIGIN, time_offset_s: float = 0.0
) -> dict:
    """HIL_GPS keyword arguments: 3-D fix, HDOP/VDOP 1.0, 10 satellites."""
    lat, lon = flat_earth_lat_lon(row["north_m"], row["east_m"], *origin)
    vn, ve, vd = ned_velocity_m_s(row).tolist()
    speed = math.hypot(vn, ve)
    course = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0)) % 36000
    return {
        "time_usec": time_usec(t_s, time_offset_s),
        "fix_type": 3,
        "lat": deg_e7(lat),
        "lon": deg_e7(lon),
        "alt": int(round((origin[2] - row["down_m"]) * 1000.0)),
        "eph": 100,
        "epv": 100,
        "vel": int(min(65534, round(speed * 100.0))),
        "vn": int16(vn * 100.0),
        "ve": int16(ve * 100.0),
        "vd": int16(vd * 100.0),
        "cog": course if speed > 0.01 else 65535,
        "satellites_visible": 10,
    }


def hil_state_quaternion_fields(
    t_s: float, row: Mapping[str, float], origin=DEFAULT_ORIGIN, time_offset_s: float = 0.0
) -> dict:
    """HIL_STATE_QUATERNION keyword arguments: the true state (ground truth)."""
    lat, lon = flat_earth_lat_lon(row["north_m"], row["east_m"], *origin)
    vn, ve, vd = ned_velocity_m_s(row).tolist()
    speed = math.sqrt(row["u_m_s"] ** 2 + row["v_m_s"] ** 2 + row["w_m_s"] ** 2)
    acc_mg = specific_force_body(row) / STANDARD_GRAVITY_M_S2 * 1000.0  # mG: standard g
    x, y, z, w = attitude_quaternion(row)
    return {
        "time_usec": time_usec(t_s, time_offset_s),
        "attitude_quaternion": [w, x, y, z],
        "rollspeed": float(row["p_rad_s"]),
        "pitchspeed": float(row["q_rad_s"]),
        "yawspeed": float(row["r_rad_s"]),
        "lat": deg_e7(lat),
        "lon": deg_e7(lon),
        "alt": int(round((origin[2] - row["down_m"]) * 1000.0)),
        "vx": int16(vn * 100.0),
        "vy": int16(ve * 100.0),
        "vz": int16(vd * 100.0),
        "ind_airspeed": int(min(65535, round(speed * 100.0))),
        "true_airspeed": int(min(65535, round(speed * 100.0))),
        "xacc": int16(acc_mg[0]),
        "yacc": int16(acc_mg[1]),
        "zacc": int16(acc_mg[2]),
    }
