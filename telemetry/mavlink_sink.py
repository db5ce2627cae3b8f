"""MAVLink telemetry sink: the simulated vehicle as a submarine a ground station can watch.

Imports nothing from :mod:`auvsim`. :meth:`MavlinkSink.log_row` takes one row of plain
floats (channel name -> value, the ``auvsim.runs.loop.STATE_CHANNELS`` names) and, at
``rate_hz`` of *simulation* time, sends:

=====================  ===================================================================
HEARTBEAT              1 Hz; ``MAV_TYPE_SUBMARINE``, ``MAV_AUTOPILOT_GENERIC``, armed, active
ATTITUDE               roll/pitch/yaw [rad] (ZYX Euler, body FRD -> NED) and p/q/r [rad/s]
LOCAL_POSITION_NED     north/east/down [m]; NED velocity = R(roll, pitch, yaw) (u, v, w)
GLOBAL_POSITION_INT    flat-earth lat/lon from the origin (:func:`flat_earth_lat_lon`);
                       alt = origin_alt - down [mm AMSL], relative_alt = -down [mm]
VFR_HUD                airspeed = |(u, v, w)|, groundspeed = horizontal NED speed [m/s],
                       heading [deg], throttle = forward thrust / thrust_forward_n [%]
SERVO_OUTPUT_RAW       servo1 rudder, servo2 stern plane, servo3 thrust, PWM [us]
                       (:class:`ActuatorScaling`)
SCALED_PRESSURE        absolute hydrostatic pressure at the depth [hPa]
                       (:func:`water_pressure_pa`; :func:`depth_from_pressure_m` inverts it)
=====================  ===================================================================

Frames (DESIGN.md §2): world NED, body FRD -- MAVLink's own, so no axis flips anywhere.
Message times are simulation time (``time_boot_ms`` = t_s in ms).

The mapping row -> message fields is a set of pure functions (``*_fields``) returning the
keyword arguments of the pymavlink ``<message>_encode`` call; :class:`MavlinkSink` is the
thin adapter that schedules and sends them over a :class:`telemetry.mavlink_link.MavlinkLink`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from telemetry.mavlink_link import MavlinkLink
from telemetry.record import STATE_CHANNELS, attitude

DEFAULT_URL = "udpout:127.0.0.1:14550"
#: Default geodetic origin of the NED frame: the Tagus estuary off Lisbon (INFANTE was
#: built and trialled by IST Lisbon), on the sea surface [deg, deg, m AMSL].
DEFAULT_ORIGIN = (38.6916, -9.2160, 0.0)

#: WGS84 semi-major axis [m] and first eccentricity squared.
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3
SEA_WATER_DENSITY_KG_M3 = 1025.0
GRAVITY_M_S2 = 9.81  # model/infante.xml <option gravity="0 0 9.81">
ATMOSPHERE_PA = 101325.0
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
    return attitude(row).apply([row["u_m_s"], row["v_m_s"], row["w_m_s"]])


def heading_deg(yaw_rad: float) -> float:
    """Compass heading in [0, 360) [deg] of a yaw angle (NED, 0 = north, clockwise)."""
    return math.degrees(yaw_rad) % 360.0


def wgs84_radii_m(lat_deg: float) -> tuple[float, float]:
    """Meridian and prime-vertical radii of curvature of WGS84 at ``lat_deg`` [m]."""
    s2 = math.sin(math.radians(lat_deg)) ** 2
    w = math.sqrt(1.0 - WGS84_E2 * s2)
    return WGS84_A_M * (1.0 - WGS84_E2) / w**3, WGS84_A_M / w


def flat_earth_lat_lon(
    north_m: float, east_m: float, origin_lat_deg: float, origin_lon_deg: float, origin_alt_m=0.0
) -> tuple[float, float]:
    """Latitude and longitude [deg] of a small NED offset from a geodetic origin.

    First-order (flat-earth) map with the WGS84 radii of curvature at the origin:
    ``lat = lat0 + north / (M + h0)``, ``lon = lon0 + east / ((N + h0) cos lat0)``. Its error
    against the exact ellipsoid grows as offset^2 / R: about 1 mm (1e-8 deg) at 100 m,
    0.1 m at 1 km. Longitude is wrapped to [-180, 180).
    """
    meridian, prime = wgs84_radii_m(origin_lat_deg)
    lat = origin_lat_deg + math.degrees(north_m / (meridian + origin_alt_m))
    coslat = math.cos(math.radians(origin_lat_deg))
    lon = origin_lon_deg + math.degrees(east_m / ((prime + origin_alt_m) * max(coslat, 1e-9)))
    return lat, (lon + 180.0) % 360.0 - 180.0


def water_pressure_pa(
    depth_m: float,
    density_kg_m3: float = SEA_WATER_DENSITY_KG_M3,
    gravity_m_s2: float = GRAVITY_M_S2,
    surface_pa: float = ATMOSPHERE_PA,
) -> float:
    """Absolute hydrostatic pressure at ``depth_m`` below the surface [Pa] (p0 + rho g z)."""
    return surface_pa + density_kg_m3 * gravity_m_s2 * depth_m


def depth_from_pressure_m(
    pressure_pa: float,
    density_kg_m3: float = SEA_WATER_DENSITY_KG_M3,
    gravity_m_s2: float = GRAVITY_M_S2,
    surface_pa: float = ATMOSPHERE_PA,
) -> float:
    """Depth below the surface [m] of an absolute pressure [Pa]; inverse of
    :func:`water_pressure_pa` (what a depth sensor driver such as ArduSub's computes)."""
    return (pressure_pa - surface_pa) / (density_kg_m3 * gravity_m_s2)


# ============================================================================ messages
def check_row(row: Mapping[str, float], required=REQUIRED_CHANNELS) -> None:
    """Raise ``KeyError`` naming every required channel that ``row`` lacks."""
    missing = [name for name in required if name not in row]
    if missing:
        raise KeyError(f"MAVLink row lacks channel(s) {missing}; rows need {list(required)}")


def time_boot_ms(t_s: float) -> int:
    """Simulation time as MAVLink ``time_boot_ms`` (uint32, wraps after 49.7 days)."""
    return int(round(t_s * 1000.0)) % 2**32


def time_usec(t_s: float) -> int:
    """Simulation time as a uint64 ``time_usec`` [us]."""
    return int(round(t_s * 1e6)) % 2**64


def heartbeat_fields(mav_type: int = mavlink.MAV_TYPE_SUBMARINE) -> dict:
    """HEARTBEAT of a running (armed, active, auto-mode) generic-autopilot vehicle."""
    return {
        "type": mav_type,
        "autopilot": mavlink.MAV_AUTOPILOT_GENERIC,
        "base_mode": mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_AUTO_ENABLED,
        "custom_mode": 0,
        "system_status": mavlink.MAV_STATE_ACTIVE,
    }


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


def _int16(x: float) -> int:
    return int(max(-32768, min(32767, round(x))))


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
        "lat": int(round(lat * 1e7)),
        "lon": int(round(lon * 1e7)),
        "alt": int(round((alt0 - row["down_m"]) * 1000.0)),
        "relative_alt": int(round(-row["down_m"] * 1000.0)),
        "vx": _int16(vn * 100.0),
        "vy": _int16(ve * 100.0),
        "vz": _int16(vd * 100.0),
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
    t_s: float, row: Mapping[str, float], density_kg_m3: float = SEA_WATER_DENSITY_KG_M3
) -> dict:
    """SCALED_PRESSURE: absolute water pressure at the depth [hPa], 15 degC.

    Depth is clipped at 0 (above the surface the sensor reads the atmosphere).
    """
    pressure = water_pressure_pa(max(0.0, float(row["down_m"])), density_kg_m3)
    return {
        "time_boot_ms": time_boot_ms(t_s),
        "press_abs": pressure / 100.0,
        "press_diff": 0.0,
        "temperature": WATER_TEMPERATURE_CDEG,
    }


# ============================================================================ sink
class MavlinkSink:
    """Stream rows of a run as MAVLink 2 telemetry (see the module docstring).

    Parameters
    ----------
    url : str
        ``udpout:HOST:PORT`` (default: QGroundControl on this machine, 14550),
        ``udpin:HOST:PORT`` or ``tcp:HOST:PORT``. A bad URL raises
        :class:`telemetry.mavlink_link.MavlinkUrlError` (a ``ValueError``); an unreachable
        peer gives one :class:`telemetry.mavlink_link.MavlinkUnavailableWarning`.
    system_id, component_id : int
        MAVLink ids of the simulated vehicle (1..255).
    rate_hz : float
        Telemetry rate in simulation time [Hz]; HEARTBEAT is always 1 Hz.
    origin_lat_deg, origin_lon_deg, origin_alt_m : float
        Geodetic position of the NED origin (WGS84 [deg], [m AMSL]).
    scaling : ActuatorScaling
        Fin/thrust -> PWM scaling of SERVO_OUTPUT_RAW.
    water_density_kg_m3 : float
        For SCALED_PRESSURE.
    """

    def __init__(
        self,
        url: str = DEFAULT_URL,
        *,
        system_id: int = 1,
        component_id: int = 1,
        rate_hz: float = 10.0,
        origin_lat_deg: float = DEFAULT_ORIGIN[0],
        origin_lon_deg: float = DEFAULT_ORIGIN[1],
        origin_alt_m: float = DEFAULT_ORIGIN[2],
        scaling: ActuatorScaling | None = None,
        water_density_kg_m3: float = SEA_WATER_DENSITY_KG_M3,
    ):
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz = {rate_hz!r}: expected a finite value > 0 Hz")
        if not (-90.0 < origin_lat_deg < 90.0 and -180.0 <= origin_lon_deg <= 180.0):
            raise ValueError(
                f"origin = ({origin_lat_deg!r}, {origin_lon_deg!r}) deg: expected latitude in "
                "(-90, 90) and longitude in [-180, 180]"
            )
        self.rate_hz = float(rate_hz)
        self.origin = (float(origin_lat_deg), float(origin_lon_deg), float(origin_alt_m))
        self.scaling = scaling or ActuatorScaling()
        self.water_density_kg_m3 = float(water_density_kg_m3)
        self.link = MavlinkLink(url, system_id=system_id, component_id=component_id)
        self._last_tick = -1
        self._last_heartbeat = -1
        self._last_t = -math.inf
        self.rows_sent = 0
        #: The latest messages from the ground station (at most ``keep_received``).
        self.received: list = []
        self.keep_received = 100

    @property
    def url(self) -> str:
        return str(self.link.url)

    def log_row(self, t_s: float, row: Mapping[str, float]) -> None:
        """Send the row's messages if a ``1 / rate_hz`` tick of sim time has passed.

        The first row is always sent; simulation time running backwards (a new run)
        restarts the schedule.
        """
        check_row(row)
        if t_s < self._last_t:
            self._last_tick = self._last_heartbeat = -1
        self._last_t = t_s
        mav = self.link.mav
        second = math.floor(t_s + 1e-9)
        if second > self._last_heartbeat:
            self._last_heartbeat = second
            mav.heartbeat_send(**heartbeat_fields())
        tick = math.floor(t_s * self.rate_hz + 1e-6)
        if tick <= self._last_tick:
            return
        self._last_tick = tick
        self.send_row(t_s, row)

    def send_row(self, t_s: float, row: Mapping[str, float]) -> None:
        """Send every telemetry message of one row now (no rate limiting, no heartbeat)."""
        mav = self.link.mav
        self.received.extend(self.link.receive(0.0))  # udpin: learn the ground station
        del self.received[: -self.keep_received]
        mav.attitude_send(**attitude_fields(t_s, row))
        mav.local_position_ned_send(**local_position_ned_fields(t_s, row))
        mav.global_position_int_send(**global_position_int_fields(t_s, row, self.origin))
        mav.vfr_hud_send(**vfr_hud_fields(row, self.origin[2], self.scaling))
        mav.servo_output_raw_send(**servo_output_raw_fields(t_s, row, self.scaling))
        mav.scaled_pressure_send(**scaled_pressure_fields(t_s, row, self.water_density_kg_m3))
        self.rows_sent += 1

    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> MavlinkSink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
