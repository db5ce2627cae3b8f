"""MAVLink message builders of a state row: the fields a ground station watches.

Imports nothing from :mod:`auvsim`. A row is plain floats by channel name (the
:data:`telemetry.record.STATE_CHANNELS` names). The GCS stream
(:class:`telemetry.gcs.stream.MavlinkSink`) and the vehicle endpoint
(:mod:`telemetry.gcs.vehicle_endpoint`) send, from these builders:

=====================  ===================================================================
HEARTBEAT              1 Hz; ``MAV_TYPE_SUBMARINE``, ``MAV_AUTOPILOT_GENERIC``, armed, active
ATTITUDE               roll/pitch/yaw [rad] (ZYX Euler, body FRD -> NED) and p/q/r [rad/s]
LOCAL_POSITION_NED     north/east/down [m]; NED velocity = R(roll, pitch, yaw) (u, v, w)
GLOBAL_POSITION_INT    flat-earth lat/lon from the origin
                       (:func:`telemetry.mavlink.geodesy.flat_earth_lat_lon`);
                       alt = origin_alt - down [mm AMSL], relative_alt = -down [mm]
VFR_HUD                airspeed = |(u, v, w)|, groundspeed = horizontal NED speed [m/s],
                       heading [deg], throttle = forward thrust / thrust_forward_n [%]
SERVO_OUTPUT_RAW       servo1 rudder, servo2 stern plane, servo3 thrust, PWM [us]
                       (:class:`ActuatorScaling`)
SCALED_PRESSURE        absolute hydrostatic pressure at the depth [hPa]
                       (:func:`telemetry.mavlink.geodesy.water_pressure_pa`)
=====================  ===================================================================

Frames (docs/design.md §2): world NED, body FRD -- MAVLink's own, so no axis flips anywhere.
Message times are simulation time (``time_boot_ms`` = t_s in ms).

The mapping row -> message fields is a set of pure functions (``*_fields``) returning the
keyword arguments of the pymavlink ``<message>_encode`` call. Shared by every MAVLink user
of :mod:`telemetry`: the one HEARTBEAT builder (:func:`heartbeat`), the one sim time ->
``time_usec`` (:func:`time_usec`), the one int16 packing (:func:`int16`), the actuator
<-> normalised <-> PWM scaling (:class:`ActuatorScaling`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from telemetry.attitude import attitude_matrix
from telemetry.mavlink.geodesy import (
    DEFAULT_ORIGIN,
    flat_earth_lat_lon,
    heading_deg,
    water_pressure_pa,
)
from telemetry.record import STATE_CHANNELS

WATER_TEMPERATURE_CDEG = 1500  # 15 degC, SCALED_PRESSURE.temperature [cdegC]

#: State channels every row must carry.
REQUIRED_CHANNELS = STATE_CHANNELS

PWM_NEUTRAL_US = 1500
PWM_HALF_RANGE_US = 500


# ============================================================================ scaling
@dataclass(frozen=True)
class ActuatorScaling:
    """Actuator <-> normalised [-1, 1] <-> PWM [us] scaling, shared with the HIL bridge.

    normalised fin = angle / ``fin_limit_rad``; normalised thrust = thrust /
    ``thrust_forward_n`` if thrust >= 0 else thrust / ``thrust_reverse_n``; both clipped
    to [-1, 1]. PWM = 1500 + 500 * normalised [us] (1000..2000 us, 1 us = 0.09 deg of fin
    at the default 45 deg limit). The defaults are the ``ctrlrange`` of the fin servos
    (+-45 deg) and of the thruster (-500..1500 N) in ``model/infante.xml``.
    """

    fin_limit_rad: float = math.radians(45.0)
    thrust_forward_n: float = 1500.0
    thrust_reverse_n: float = 500.0

    def __post_init__(self):
        for name in ("fin_limit_rad", "thrust_forward_n", "thrust_reverse_n"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"ActuatorScaling.{name} = {value!r}: expected a finite value > 0")

    def fin_normalised(self, angle_rad: float) -> float:
        return _clip1(angle_rad / self.fin_limit_rad)

    def fin_angle_rad(self, normalised: float) -> float:
        return _clip1(normalised) * self.fin_limit_rad

    def thrust_normalised(self, thrust_n: float) -> float:
        scale = self.thrust_forward_n if thrust_n >= 0 else self.thrust_reverse_n
        return _clip1(thrust_n / scale)

    def thrust_n(self, normalised: float) -> float:
        normalised = _clip1(normalised)
        return normalised * (self.thrust_forward_n if normalised >= 0 else self.thrust_reverse_n)


DEFAULT_SCALING = ActuatorScaling()


def _clip1(x: float) -> float:
    if not math.isfinite(x):
        return 0.0
    return max(-1.0, min(1.0, float(x)))


def pwm_from_normalised(value: float) -> int:
    """PWM pulse width [us] of a normalised command in [-1, 1] (clipped)."""
    return int(round(PWM_NEUTRAL_US + PWM_HALF_RANGE_US * _clip1(value)))


def normalised_from_pwm(pwm_us: float) -> float:
    """Normalised command in [-1, 1] of a PWM pulse width [us] (clipped)."""
    return _clip1((pwm_us - PWM_NEUTRAL_US) / PWM_HALF_RANGE_US)


# ============================================================================ geometry
def ned_velocity_m_s(row: Mapping[str, float]) -> np.ndarray:
    """Velocity over ground in NED [m/s] from the body velocity (u, v, w) and the attitude."""
    uvw = np.array([row["u_m_s"], row["v_m_s"], row["w_m_s"]], dtype=float)
    return attitude_matrix(row) @ uvw  # = attitude(row).apply(uvw), bit for bit


# ============================================================================ messages
def check_row(row: Mapping[str, float], required=REQUIRED_CHANNELS) -> None:
    """Raise ``KeyError`` naming every required channel that ``row`` lacks."""
    missing = [name for name in required if name not in row]
    if missing:
        raise KeyError(f"MAVLink row lacks channel(s) {missing}; rows need {list(required)}")


def time_boot_ms(t_s: float) -> int:
    """Simulation time as MAVLink ``time_boot_ms`` (uint32, wraps after 49.7 days)."""
    return int(round(t_s * 1000.0)) % 2**32


def time_usec(t_s: float, offset_s: float = 0.0) -> int:
    """Simulation time ``t_s`` + ``offset_s`` [s] as a uint64 ``time_usec`` [us]."""
    return int(round((t_s + offset_s) * 1e6)) % 2**64


def int16(x: float) -> int:
    """``x`` rounded and saturated to an int16 field (-32768..32767)."""
    return int(max(-32768, min(32767, round(x))))


def deg_e7(angle_deg: float) -> int:
    """An angle [deg] as a MAVLink ``degE7`` integer (latitude, longitude)."""
    return int(round(angle_deg * 1e7))


def heartbeat(
    mav_type: int = mavlink.MAV_TYPE_SUBMARINE,
    autopilot: int = mavlink.MAV_AUTOPILOT_GENERIC,
    base_mode: int = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_AUTO_ENABLED,
    custom_mode: int = 0,
    system_status: int = mavlink.MAV_STATE_ACTIVE,
):
    """HEARTBEAT message (MAVLink 2, ``mavlink_version`` 3); the defaults are a running
    (armed, active, auto-mode) generic-autopilot submarine, the GCS stream's."""
    return mavlink.MAVLink_heartbeat_message(
        int(mav_type), int(autopilot), int(base_mode), int(custom_mode), int(system_status), 3
    )


def attitude_fields(t_s: float, row: Mapping[str, float]) -> dict:
    """ATTITUDE: Euler angles [rad] (yaw wrapped to [-pi, pi]) and body rates [rad/s]."""
    return {
        "time_boot_ms": time_boot_ms(t_s),
        "roll": float(row["roll_rad"]),
        "pitch": float(row["pitch_rad"]),
        "yaw": math.remainder(float(row["yaw_rad"]), math.tau),
        "rollspeed": float(row["p_rad_s"]),
        "pitchspeed": float(row["q_rad_s"]),
        "yawspeed": float(row["r_rad_s"]),
    }


def local_position_ned_fields(t_s: float, row: Mapping[str, float]) -> dict:
    """LOCAL_POSITION_NED: position [m] and velocity over ground [m/s], both NED."""
    vn, ve, vd = ned_velocity_m_s(row).tolist()
    return {
        "time_boot_ms": time_boot_ms(t_s),
        "x": float(row["north_m"]),
        "y": float(row["east_m"]),
        "z": float(row["down_m"]),
        "vx": vn,
        "vy": ve,
        "vz": vd,
    }


def global_position_int_fields(t_s: float, row: Mapping[str, float], origin=DEFAULT_ORIGIN) -> dict:
    """GLOBAL_POSITION_INT: lat/lon [degE7], alt [mm AMSL], relative_alt [mm], v [cm/s], hdg.

    ``origin`` = (lat [deg], lon [deg], alt [m AMSL]) of the NED origin; depth is negative
    altitude: alt = origin_alt - down.
    """
    lat0, lon0, alt0 = origin
    lat, lon = flat_earth_lat_lon(row["north_m"], row["east_m"], lat0, lon0, alt0)
    vn, ve, vd = ned_velocity_m_s(row).tolist()
    return {
        "time_boot_ms": time_boot_ms(t_s),
        "lat": deg_e7(lat),
        "lon": deg_e7(lon),
        "alt": int(round((alt0 - row["down_m"]) * 1000.0)),
        "relative_alt": int(round(-row["down_m"] * 1000.0)),
        "vx": int16(vn * 100.0),
        "vy": int16(ve * 100.0),
        "vz": int16(vd * 100.0),
        "hdg": int(round(heading_deg(row["yaw_rad"]) * 100.0)) % 36000,
    }


def vfr_hud_fields(
    row: Mapping[str, float], origin_alt_m: float = 0.0, scaling=DEFAULT_SCALING
) -> dict:
    """VFR_HUD: water speed |(u, v, w)| (no current), ground speed, heading, throttle, alt.

    throttle [%] = 100 * forward thrust / ``scaling.thrust_forward_n`` (0 when reversing,
    the field is unsigned); alt = origin_alt - down [m]; climb = -v_down [m/s].
    """
    speed = math.sqrt(row["u_m_s"] ** 2 + row["v_m_s"] ** 2 + row["w_m_s"] ** 2)
    vn, ve, vd = ned_velocity_m_s(row).tolist()
    return {
        "airspeed": speed,
        "groundspeed": math.hypot(vn, ve),
        "heading": int(round(heading_deg(row["yaw_rad"]))) % 360,
        "throttle": int(round(100.0 * max(0.0, scaling.thrust_normalised(row["thrust_n"])))),
        "alt": origin_alt_m - float(row["down_m"]),
        "climb": -vd,
    }


def servo_output_raw_fields(t_s: float, row: Mapping[str, float], scaling=DEFAULT_SCALING) -> dict:
    """SERVO_OUTPUT_RAW: servo1 rudder, servo2 stern plane, servo3 thrust [us PWM].

    See :class:`ActuatorScaling`; servos 4..8 are 0 (unused, per the MAVLink spec).
    """
    fields = {"time_usec": time_usec(t_s) % 2**32, "port": 0}
    fields["servo1_raw"] = pwm_from_normalised(scaling.fin_normalised(row["rudder_rad"]))
    fields["servo2_raw"] = pwm_from_normalised(scaling.fin_normalised(row["stern_rad"]))
    fields["servo3_raw"] = pwm_from_normalised(scaling.thrust_normalised(row["thrust_n"]))
    for i in range(4, 9):
        fields[f"servo{i}_raw"] = 0
    return fields


def scaled_pressure_fields(
    t_s: float, row: Mapping[str, float], density_kg_m3: float, gravity_m_s2: float
) -> dict:
    """SCALED_PRESSURE: absolute water pressure at the depth [hPa], 15 degC, in water of
    ``density_kg_m3`` under ``gravity_m_s2`` (the model's).

    Depth is clipped at 0 (above the surface the sensor reads the atmosphere).
    """
    pressure = water_pressure_pa(max(0.0, float(row["down_m"])), density_kg_m3, gravity_m_s2)
    return {
        "time_boot_ms": time_boot_ms(t_s),
        "press_abs": pressure / 100.0,
        "press_diff": 0.0,
        "temperature": WATER_TEMPERATURE_CDEG,
    }
