"""Navigation messages: a DVL and acoustic fixes fed to the autopilots as real vehicles feed them.

Imports nothing from :mod:`auvsim`; the instrument models are
``auvsim.physics.navigation_sensors`` (``DvlModel``, ``UsblModel``), this module only encodes
their readings (docs/design.md §1, §7). Frames (docs/design.md §2): world NED, body FRD,
MAVLink's own.

ArduSub (ArduPilot), over a MAVLink port of SITL (a second link beside the JSON backend,
:class:`ArduSubNavigationLink`):

- **DVL -> VISION_POSITION_DELTA** (ardupilotmega dialect), as the Water Linked DVL A50's
  BlueOS integration feeds ArduSub. ArduPilot's ``AP_VisualOdom_Backend::
  handle_vision_position_delta_msg`` hands ``position_delta`` [m, body FRD: "0=forward,
  1=right, 2=down"], ``angle_delta`` [rad, body] and ``time_delta_usec`` to
  ``AP_AHRS::writeBodyFrameOdom``; EKF3 divides the delta by the time into a body-frame
  velocity and sets its noise from ``confidence`` [%] between ``EK3_VIS_VERR_MIN`` (100 %)
  and ``EK3_VIS_VERR_MAX`` (0 %). Needs ``VISO_TYPE 1`` (MAVLink) and an EKF3 source
  ``EK3_SRC1_VELXY 6`` (ExternalNav). :func:`vision_position_delta_fields`.
- **USBL / surface GPS -> GPS_INPUT**, as underwater-GPS integrations feed ArduSub
  (``GPS1_TYPE 14``, MAV). ``AP_GPS_MAV::handle_msg``: ``lat``/``lon`` [degE7], ``alt``
  [m AMSL, float], ``horiz_accuracy``/``vert_accuracy`` [m] used unless flagged in
  ``ignore_flags``; an acoustic fix has no velocity, so the velocity and speed-accuracy
  fields are flagged ignored. ``AP_GPS`` calls a receiver unhealthy when its messages are
  more than 245 ms apart (``GPS_MAX_DELTA_MS`` in ``AP_GPS.cpp``), so the latest fix is
  repeated at :data:`GPS_REPEAT_HZ` between acoustic updates (its ``time_week_ms`` stays
  the fix's time of validity). :func:`gps_input_fields`.

PX4, over its simulator link (``SimulatorMavlink.cpp``, which handles ODOMETRY and HIL_GPS):

- **DVL -> ODOMETRY** with ``child_frame_id = MAV_FRAME_BODY_FRD`` (velocity in the body
  frame, ``VELOCITY_FRAME_BODY_FRD``), position and quaternion NaN (unknown),
  ``velocity_covariance[0, 6, 11]`` the variances [m^2/s^2] (the entries PX4 reads),
  ``estimator_type = MAV_ESTIMATOR_TYPE_VISION`` (PX4 routes VISION/VIO/NAIVE/UNKNOWN to
  ``vehicle_visual_odometry``, errors on others). EKF2 fuses it with ``EKF2_EV_CTRL`` bit
  2 (velocity). :func:`odometry_velocity_fields`.
- **USBL -> HIL_GPS**, a degraded GPS: ``eph``/``epv`` [cm] from the fix's sigma (PX4 reads
  them as ``gps.eph = eph * 1e-2``), velocity unknown (0, ``vel = 65535``; fuse position
  only, ``EKF2_GPS_CTRL 1``), repeated like GPS_INPUT. :func:`usbl_hil_gps_fields`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as apm
from pymavlink.dialects.v20 import common as mavlink

from telemetry.mavlink.geodesy import DEFAULT_ORIGIN, flat_earth_lat_lon
from telemetry.mavlink.messages import deg_e7, time_usec

#: Rate at which the latest acoustic fix is re-sent as GPS [Hz] (> 1 / 245 ms, see above).
GPS_REPEAT_HZ = 5.0
#: GPS_INPUT.ignore_flags of an acoustic fix: no velocity, no speed accuracy.
USBL_IGNORE_FLAGS = (
    mavlink.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ
    | mavlink.GPS_INPUT_IGNORE_FLAG_VEL_VERT
    | mavlink.GPS_INPUT_IGNORE_FLAG_SPEED_ACCURACY
)
#: ArduPilot's EK3_VIS_VERR_MIN / EK3_VIS_VERR_MAX defaults [m/s] (AP_NavEKF3.cpp: 0.1, 0.9).
EK3_VIS_VERR_MIN_M_S, EK3_VIS_VERR_MAX_M_S = 0.1, 0.9
#: GPS epoch (1980-01-06) to the 2026-01-01 00:00 UTC at which sim time 0 is put [s]
#: (GPS time, no leap seconds: 16,797 days).
GPS_EPOCH_TO_T0_S = 16797 * 86400.0
SECONDS_PER_WEEK = 604800.0


def confidence_pct(sigma_m_s: float) -> int:
    """VISION_POSITION_DELTA ``confidence`` [%] whose EKF3 velocity noise is ``sigma_m_s``.

    EKF3: ``err = VERR_MIN + (VERR_MAX - VERR_MIN) * (1 - confidence / 100)``, inverted
    and clipped to 0..100 with the default limits.
    """
    span = EK3_VIS_VERR_MAX_M_S - EK3_VIS_VERR_MIN_M_S
    value = 100.0 * (1.0 - (sigma_m_s - EK3_VIS_VERR_MIN_M_S) / span)
    return int(round(min(100.0, max(0.0, value))))


def vision_position_delta_fields(
    t_s: float,
    dt_s: float,
    velocity_body_m_s: Sequence[float],
    angle_delta_rad: Sequence[float] = (0.0, 0.0, 0.0),
    sigma_m_s: float = EK3_VIS_VERR_MIN_M_S,
    time_offset_s: float = 0.0,
) -> dict:
    """VISION_POSITION_DELTA keyword arguments of one DVL sample.

    Parameters
    ----------
    t_s, dt_s : float
        Sim time of the sample and time since the previous one [s].
    velocity_body_m_s : 3 floats
        Measured velocity over the seafloor, body FRD [m/s]; the delta is ``v * dt``.
    angle_delta_rad : 3 floats
        Rotation since the previous sample, body frame (roll, pitch, yaw) [rad].
    sigma_m_s : float
        1-sigma noise of the velocity [m/s] (-> ``confidence``).
    """
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s = {dt_s!r}: expected the time since the previous sample > 0 s")
    v = np.asarray(velocity_body_m_s, dtype=float)
    return {
        "time_usec": time_usec(t_s, time_offset_s),
        "time_delta_usec": int(round(dt_s * 1e6)),
        "angle_delta": [float(a) for a in angle_delta_rad],
        "position_delta": (v * dt_s).tolist(),
        "confidence": float(confidence_pct(sigma_m_s)),
    }


def vision_position_delta(**fields):
    """The VISION_POSITION_DELTA message object (ardupilotmega dialect) of ``fields``."""
    return apm.MAVLink_vision_position_delta_message(**fields)


def gps_week(t_s: float) -> tuple[int, int]:
    """(GPS week, ms of the week) of sim time ``t_s`` [s] (sim time 0 = 2026-01-01 UTC)."""
    gps_s = GPS_EPOCH_TO_T0_S + t_s
    week = int(gps_s // SECONDS_PER_WEEK)
    return week, int(round((gps_s - week * SECONDS_PER_WEEK) * 1000.0))


def _fix_geodetic(position_ned_m: Sequence[float], origin) -> tuple[float, float, float]:
    """(lat [deg], lon [deg], alt [m AMSL]) of a fix ``position_ned_m`` [m] from the NED
    ``origin`` (lat, lon [deg], alt [m AMSL])."""
    north, east, down = (float(x) for x in position_ned_m)
    lat, lon = flat_earth_lat_lon(north, east, *origin)
    return lat, lon, origin[2] - down


def gps_input_fields(
    t_s: float,
    position_ned_m: Sequence[float],
    sigma_h_m: float,
    sigma_v_m: float | None = None,
    origin=DEFAULT_ORIGIN,
    gps_id: int = 0,
    satellites: int = 10,
    time_offset_s: float = 0.0,
) -> dict:
    """GPS_INPUT keyword arguments of a position fix valid at ``t_s`` [s].

    ``position_ned_m`` [m] from the NED ``origin`` (lat, lon [deg], alt [m AMSL]);
    ``sigma_h_m``/``sigma_v_m`` the 1-sigma errors [m] (``horiz_accuracy``,
    ``vert_accuracy``; HDOP/VDOP = sigma / 1 m, at least 1). Velocity ignored
    (:data:`USBL_IGNORE_FLAGS`).
    """
    sigma_v = sigma_h_m if sigma_v_m is None else sigma_v_m
    lat, lon, alt_m = _fix_geodetic(position_ned_m, origin)
    week, week_ms = gps_week(t_s)
    return {
        "time_usec": time_usec(t_s, time_offset_s),
        "gps_id": int(gps_id),
        "ignore_flags": USBL_IGNORE_FLAGS,
        "time_week_ms": week_ms,
        "time_week": week,
        "fix_type": 3,
        "lat": deg_e7(lat),
        "lon": deg_e7(lon),
        "alt": float(alt_m),
        "hdop": max(1.0, float(sigma_h_m)),
        "vdop": max(1.0, float(sigma_v)),
        "vn": 0.0,
        "ve": 0.0,
        "vd": 0.0,
        "speed_accuracy": 0.0,
        "horiz_accuracy": float(sigma_h_m),
        "vert_accuracy": float(sigma_v),
        "satellites_visible": int(satellites),
        "yaw": 0,
    }


def odometry_velocity_fields(
    t_s: float, velocity_body_m_s: Sequence[float], sigma_m_s: float, time_offset_s: float = 0.0
) -> dict:
    """ODOMETRY keyword arguments carrying only a body-frame (FRD) velocity [m/s] and its
    1-sigma noise [m/s] (module docstring)."""
    nan = math.nan
    var = float(sigma_m_s) ** 2
    velocity_covariance = [0.0] * 21
    for i in (0, 6, 11):  # vx, vy, vz on the diagonal of the upper triangle
        velocity_covariance[i] = var
    v = [float(x) for x in velocity_body_m_s]
    return {
        "time_usec": time_usec(t_s, time_offset_s),
        "frame_id": mavlink.MAV_FRAME_LOCAL_NED,
        "child_frame_id": mavlink.MAV_FRAME_BODY_FRD,
        "x": nan,
        "y": nan,
        "z": nan,
        "q": [nan, nan, nan, nan],
        "vx": v[0],
        "vy": v[1],
        "vz": v[2],
        "rollspeed": nan,
        "pitchspeed": nan,
        "yawspeed": nan,
        "pose_covariance": [nan] + [0.0] * 20,
        "velocity_covariance": velocity_covariance,
        "reset_counter": 0,
        "estimator_type": mavlink.MAV_ESTIMATOR_TYPE_VISION,
        "quality": 100,
    }


def usbl_hil_gps_fields(
    t_s: float,
    position_ned_m: Sequence[float],
    sigma_h_m: float,
    sigma_v_m: float | None = None,
    origin=DEFAULT_ORIGIN,
    time_offset_s: float = 0.0,
) -> dict:
    """HIL_GPS keyword arguments of an acoustic fix (a degraded GPS for PX4): ``eph`` /
    ``epv`` = sigma [cm], velocity unknown (0 and ``vel`` = ``cog`` = 65535)."""
    sigma_v = sigma_h_m if sigma_v_m is None else sigma_v_m
    lat, lon, alt_m = _fix_geodetic(position_ned_m, origin)
    return {
        "time_usec": time_usec(t_s, time_offset_s),
        "fix_type": 3,
        "lat": deg_e7(lat),
        "lon": deg_e7(lon),
        "alt": int(round(alt_m * 1000.0)),
        "eph": int(min(65534, round(sigma_h_m * 100.0))),
        "epv": int(min(65534, round(sigma_v * 100.0))),
        "vel": 65535,
        "vn": 0,
        "ve": 0,
        "vd": 0,
        "cog": 65535,
        "satellites_visible": 10,
    }


class FixRepeater:
    """The latest position fix, re-sent at ``rate_hz`` [Hz] of sim time (module docstring).

    :meth:`new` stores a fix; :meth:`due` returns it when a send is due, else None. A fix
    older than ``max_age_s`` [s] is no longer sent (the acoustic link was lost).
    """

    def __init__(self, rate_hz: float = GPS_REPEAT_HZ, max_age_s: float = 5.0):
        self.period_s = 1.0 / float(rate_hz)
        self.max_age_s = float(max_age_s)
        self.reset()

    def reset(self) -> None:
        self.fix = None
        self._last_sent_s: float | None = None

    def new(self, fix) -> None:
        """Store ``fix`` (anything with ``t_s``) and make it due at once."""
        self.fix = fix
        self._last_sent_s = None

    def due(self, t_s: float):
        if self.fix is None or t_s - self.fix.t_s > self.max_age_s:
            return None
        if self._last_sent_s is not None and t_s - self._last_sent_s < self.period_s - 1e-9:
            return None
        self._last_sent_s = t_s
        return self.fix


#: Where auvsim's navigation link reaches ArduSub SITL: its SERIAL1 (TCP 5762; the ground
#: station takes SERIAL0 on 5760).
DEFAULT_ARDUSUB_NAV_URL = "tcp:127.0.0.1:5762"
#: 1-sigma of the surface GPS [m] (HIL_GPS's eph of 1 m).
SURFACE_GPS_SIGMA_M = 1.0


class ArduSubNavigationLink:
    """A companion computer's MAVLink link to ArduSub: DVL samples as VISION_POSITION_DELTA,
    USBL fixes (and the surface GPS) as GPS_INPUT, a HEARTBEAT each second.

    The link opens lazily (SITL's TCP ports exist only once ArduSub runs): :meth:`send`
    tries to connect at most once per ``retry_s`` of sim time until it succeeds.

    Parameters
    ----------
    url : str
        ``tcp:HOST:PORT`` of a SITL serial port (default :data:`DEFAULT_ARDUSUB_NAV_URL`)
        or any :func:`telemetry.mavlink.transport.parse_url` form.
    origin : (lat [deg], lon [deg], alt [m AMSL])
    system_id, component_id : int
        Ours (a companion: same system as the vehicle, component MAV_COMP_ID_ONBOARD_COMPUTER).
    """

    def __init__(
        self,
        url: str = DEFAULT_ARDUSUB_NAV_URL,
        origin=DEFAULT_ORIGIN,
        *,
        system_id: int = 1,
        component_id: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER,
        retry_s: float = 1.0,
    ):
        from telemetry.mavlink.transport import parse_url

        self.url = str(parse_url(url))
        self.origin = tuple(float(v) for v in origin)
        self.system_id, self.component_id = int(system_id), int(component_id)
        self.retry_s = float(retry_s)
        self.link = None
        self.repeater = FixRepeater()
        self.counts = {"vision_position_delta": 0, "gps_input": 0, "usbl_fixes": 0}
        self._last_try_s: float | None = None
        self._last_heartbeat_s: float | None = None
        self._last_dvl_s: float | None = None

    def reset(self) -> None:
        self.repeater.reset()
        self._last_dvl_s = None

    @property
    def connected(self) -> bool:
        return self.link is not None and self.link.available

    def _ensure(self, t_s: float) -> bool:
        if self.connected:
            return True
        if self._last_try_s is not None and t_s - self._last_try_s < self.retry_s:
            return False
        self._last_try_s = t_s
        import warnings

        from telemetry.mavlink.transport import MavlinkLink, MavlinkUnavailableWarning

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MavlinkUnavailableWarning)  # retried
            link = MavlinkLink(
                self.url,
                system_id=self.system_id,
                component_id=self.component_id,
                connect_timeout_s=0.5,
            )
        if link.available:
            self.link = link
            return True
        link.close()
        return False

    def send(self, t_s: float, readings, row) -> None:
        """Encode one instant's navigation readings (``auvsim.physics.navigation_sensors.
        NavigationReadings``) at sim time ``t_s`` [s]; ``row`` the state (surface GPS and
        the DVL's angle delta from its body rates)."""
        dvl = readings.dvl
        for fix in readings.usbl:
            self.repeater.new(fix)
            self.counts["usbl_fixes"] += 1
        if readings.gps_surface:
            self.repeater.new(_SurfaceFix(t_s, row))
        if not self._ensure(t_s):
            return
        mav = self.link.mav
        if self._last_heartbeat_s is None or t_s - self._last_heartbeat_s >= 1.0:
            self._last_heartbeat_s = t_s
            mav.heartbeat_send(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
            )
        if dvl is not None:
            dt = None if self._last_dvl_s is None else dvl.t_s - self._last_dvl_s
            self._last_dvl_s = dvl.t_s
            if dvl.valid and dt is not None and dt > 0:
                rates = np.array([row["p_rad_s"], row["q_rad_s"], row["r_rad_s"]], dtype=float)
                fields = vision_position_delta_fields(
                    dvl.t_s, dt, dvl.velocity_body_m_s, (rates * dt).tolist(), dvl.sigma_m_s
                )
                self.link.send(vision_position_delta(**fields))
                self.counts["vision_position_delta"] += 1
        fix = self.repeater.due(t_s)
        if fix is not None:
            mav.gps_input_send(**gps_input_fields(fix.t_s, fix.position_ned_m, fix.sigma_m,
                                                  origin=self.origin))  # fmt: skip
            self.counts["gps_input"] += 1

    def close(self) -> None:
        if self.link is not None:
            self.link.close()


class _SurfaceFix:
    """The surface GPS fix: the true position with :data:`SURFACE_GPS_SIGMA_M`."""

    def __init__(self, t_s, row):
        self.t_s = float(t_s)
        self.position_ned_m = np.array([row["north_m"], row["east_m"], row["down_m"]], float)
        self.sigma_m = SURFACE_GPS_SIGMA_M
