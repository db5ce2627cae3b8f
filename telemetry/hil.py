"""Hardware-in-the-loop bridge: the simulated vehicle as the sensors of a real autopilot.

Imports nothing from :mod:`auvsim`. PX4's MAVLink HIL/SITL simulator convention
(``simulator_mavlink``): every :meth:`HilBridge.exchange` sends, stamped with simulation
time,

- ``HIL_SENSOR``: specific force [m/s^2] and angular rate [rad/s] in body FRD, magnetic
  field [gauss] (a constant NED field rotated into the body), barometric pressure [hPa]
  of the standard atmosphere at altitude ``origin_alt - down`` (PX4 turns baro into
  altitude with the ISA; :func:`isa_pressure_pa`), ``pressure_alt`` [m], 15 degC;
- ``HIL_GPS``: 3-D fix, flat-earth lat/lon [degE7] (:func:`telemetry.mavlink_sink.
  flat_earth_lat_lon`), alt [mm], NED velocity [cm/s], course [cdeg] (a simulator's
  convenience: a real submerged vehicle has no GPS);
- ``HIL_STATE_QUATERNION`` (``send_ground_truth``): the true state, for logging;
- ``HEARTBEAT`` at 1 Hz of simulation time (so that a ``udpin`` autopilot learns our address);

and takes the autopilot's actuator outputs from whichever of these arrives last:

- ``HIL_ACTUATOR_CONTROLS``: ``controls[i]`` normalised in [-1, 1]; when ``mode`` lacks
  ``MAV_MODE_FLAG_SAFETY_ARMED`` the thrust is 0 (disarmed), the fins still follow;
- ``SERVO_OUTPUT_RAW`` / ``RC_CHANNELS_OVERRIDE``: PWM ``servo{i+1}_raw`` /
  ``chan{i+1}_raw`` [us], normalised as (pwm - 1500) / 500; 0 and 65535 mean "no value"
  (that channel keeps its previous value).

Channel map (:class:`HilChannelMap`, 0-based output index ``i``): by default PX4's
fixed-wing output order AERT -- 1 elevator -> stern plane, 2 rudder -> rudder, 3 throttle
-> thrust -- with the rudder sign flipped so that a positive output turns the nose to
starboard (PX4's yaw sign; the INFANTE rudder's positive angle turns it to port,
DESIGN.md §2), and a positive elevator output pitches the nose up (positive stern plane).
Scaling (:class:`telemetry.mavlink_sink.ActuatorScaling`): fin [rad] = value * 45 deg,
thrust [N] = value * 1500 N (value >= 0) or value * 500 N (value < 0).

Timeouts are wall clock. ``lockstep=True`` waits up to ``timeout_s`` for an actuator
message after each sensor message (the autopilot sets the pace, as PX4 SITL lockstep).
If the autopilot stays silent longer than ``timeout_s``, one :class:`HilTimeoutWarning`
is given and the command becomes the fail-safe: ``"zero"`` (fins 0, thrust 0) or
``"hold"`` (last command). While silent, lockstep stops waiting (it polls each step, so a
dead autopilot cannot stall a run); the first actuator message ends the fail-safe.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from telemetry.autopilot_io import ChannelMap, specific_force_body
from telemetry.autopilot_io import command_from_controls as _command_from_controls
from telemetry.mavlink_link import MavlinkLink, caller_stacklevel
from telemetry.mavlink_sink import (
    DEFAULT_ORIGIN,
    DEFAULT_SCALING,
    GRAVITY_M_S2,
    ActuatorScaling,
    check_row,
    flat_earth_lat_lon,
    ned_velocity_m_s,
    normalised_from_pwm,
    time_usec,
)
from telemetry.record import attitude

DEFAULT_URL = "tcp:127.0.0.1:4560"  # PX4 SITL's simulator port (PX4 is the server)
#: Earth field in NED [gauss]; roughly Lisbon (WMM: 0.27 north, -0.01 east, 0.34 down).
DEFAULT_MAGNETIC_FIELD_NED_GAUSS = (0.27, -0.01, 0.34)
N_CONTROLS = 16
#: HIL_SENSOR.fields_updated: accel, gyro, mag (bits 0-8), abs/diff pressure, pressure
#: altitude, temperature (bits 9-12).
HIL_SENSOR_ALL_FIELDS = 0x1FFF
FAILSAFES = ("zero", "hold")
ACTUATOR_MESSAGES = ("HIL_ACTUATOR_CONTROLS", "SERVO_OUTPUT_RAW", "RC_CHANNELS_OVERRIDE")
_PWM_UNUSED = (0, 65535)


class HilTimeoutWarning(RuntimeWarning):
    """The autopilot sent no actuator message within the timeout; fail-safe command used."""


# ============================================================================ sensors
def isa_pressure_pa(altitude_m: float) -> float:
    """Pressure of the ICAO standard atmosphere at a geopotential altitude [Pa] (troposphere)."""
    return 101325.0 * (1.0 - 2.25577e-5 * altitude_m) ** 5.25588


def magnetic_field_body(row: Mapping[str, float], field_ned_gauss) -> np.ndarray:
    """A constant NED magnetic field seen in body FRD [gauss]."""
    return attitude(row).inv().apply(np.asarray(field_ned_gauss, dtype=float))


def hil_sensor_fields(
    t_s: float,
    row: Mapping[str, float],
    origin=DEFAULT_ORIGIN,
    field_ned_gauss=DEFAULT_MAGNETIC_FIELD_NED_GAUSS,
) -> dict:
    """HIL_SENSOR keyword arguments of one row (see the module docstring)."""
    acc = specific_force_body(row)
    mag = magnetic_field_body(row, field_ned_gauss)
    altitude = origin[2] - float(row["down_m"])
    return {
        "time_usec": time_usec(t_s),
        "xacc": acc[0],
        "yacc": acc[1],
        "zacc": acc[2],
        "xgyro": float(row["p_rad_s"]),
        "ygyro": float(row["q_rad_s"]),
        "zgyro": float(row["r_rad_s"]),
        "xmag": mag[0],
        "ymag": mag[1],
        "zmag": mag[2],
        "abs_pressure": isa_pressure_pa(altitude) / 100.0,
        "diff_pressure": 0.0,
        "pressure_alt": altitude,
        "temperature": 15.0,
        "fields_updated": HIL_SENSOR_ALL_FIELDS,
    }


def hil_gps_fields(t_s: float, row: Mapping[str, float], origin=DEFAULT_ORIGIN) -> dict:
    """HIL_GPS keyword arguments: 3-D fix, HDOP/VDOP 1.0, 10 satellites."""
    lat, lon = flat_earth_lat_lon(row["north_m"], row["east_m"], *origin)
    vn, ve, vd = ned_velocity_m_s(row).tolist()
    speed = math.hypot(vn, ve)
    course = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0)) % 36000
    return {
        "time_usec": time_usec(t_s),
        "fix_type": 3,
        "lat": int(round(lat * 1e7)),
        "lon": int(round(lon * 1e7)),
        "alt": int(round((origin[2] - row["down_m"]) * 1000.0)),
        "eph": 100,
        "epv": 100,
        "vel": int(min(65534, round(speed * 100.0))),
        "vn": _int16(vn * 100.0),
        "ve": _int16(ve * 100.0),
        "vd": _int16(vd * 100.0),
        "cog": course if speed > 0.01 else 65535,
        "satellites_visible": 10,
    }


def hil_state_quaternion_fields(
    t_s: float, row: Mapping[str, float], origin=DEFAULT_ORIGIN
) -> dict:
    """HIL_STATE_QUATERNION keyword arguments: the true state (ground truth)."""
    lat, lon = flat_earth_lat_lon(row["north_m"], row["east_m"], *origin)
    vn, ve, vd = ned_velocity_m_s(row).tolist()
    speed = math.sqrt(row["u_m_s"] ** 2 + row["v_m_s"] ** 2 + row["w_m_s"] ** 2)
    acc_mg = specific_force_body(row) / GRAVITY_M_S2 * 1000.0
    return {
        "time_usec": time_usec(t_s),
        "attitude_quaternion": attitude(row).as_quat(scalar_first=True).tolist(),
        "rollspeed": float(row["p_rad_s"]),
        "pitchspeed": float(row["q_rad_s"]),
        "yawspeed": float(row["r_rad_s"]),
        "lat": int(round(lat * 1e7)),
        "lon": int(round(lon * 1e7)),
        "alt": int(round((origin[2] - row["down_m"]) * 1000.0)),
        "vx": _int16(vn * 100.0),
        "vy": _int16(ve * 100.0),
        "vz": _int16(vd * 100.0),
        "ind_airspeed": int(min(65535, round(speed * 100.0))),
        "true_airspeed": int(min(65535, round(speed * 100.0))),
        "xacc": _int16(acc_mg[0]),
        "yacc": _int16(acc_mg[1]),
        "zacc": _int16(acc_mg[2]),
    }


def _int16(x: float) -> int:
    return int(max(-32768, min(32767, round(x))))


# ============================================================================ actuators
@dataclass(frozen=True)
class HilChannelMap(ChannelMap):
    """:class:`telemetry.autopilot_io.ChannelMap` of the MAVLink HIL outputs.

    Index ``i`` is ``HIL_ACTUATOR_CONTROLS.controls[i]``, ``SERVO_OUTPUT_RAW.servo{i+1}_raw``
    or ``RC_CHANNELS_OVERRIDE.chan{i+1}_raw``. Defaults: PX4 fixed-wing AERT order (see the
    module docstring).
    """

    rudder: int = 2
    stern: int = 1
    thrust: int = 3
    max_channels: ClassVar[int] = N_CONTROLS


DEFAULT_CHANNEL_MAP = HilChannelMap()


def controls_from_message(message) -> tuple[list[float], bool]:
    """Normalised outputs (``N_CONTROLS`` values, NaN = no value) and the armed flag.

    Accepts HIL_ACTUATOR_CONTROLS, SERVO_OUTPUT_RAW or RC_CHANNELS_OVERRIDE; PWM messages
    count as armed.
    """
    kind = message.get_type()
    if kind == "HIL_ACTUATOR_CONTROLS":
        values = [float(c) if math.isfinite(c) else math.nan for c in message.controls]
        armed = bool(message.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        return (values + [math.nan] * N_CONTROLS)[:N_CONTROLS], armed
    prefix = {"SERVO_OUTPUT_RAW": "servo{}_raw", "RC_CHANNELS_OVERRIDE": "chan{}_raw"}.get(kind)
    if prefix is None:
        raise ValueError(f"{kind} is not an actuator message; expected one of {ACTUATOR_MESSAGES}")
    values = []
    for i in range(1, N_CONTROLS + 1):
        pwm = getattr(message, prefix.format(i), 0)
        values.append(math.nan if pwm in _PWM_UNUSED else normalised_from_pwm(pwm))
    return values, True


def command_from_controls(
    controls, armed: bool, channel_map=DEFAULT_CHANNEL_MAP, scaling=DEFAULT_SCALING, previous=None
) -> tuple[float, float, float]:
    """:func:`telemetry.autopilot_io.command_from_controls` with the PX4 default map."""
    return _command_from_controls(controls, armed, channel_map, scaling, previous)


# ============================================================================ bridge
class HilBridge:
    """Exchange sim state for autopilot actuator commands over MAVLink (module docstring).

    Parameters
    ----------
    url : str
        Autopilot endpoint (``tcp:``, ``udpout:``, ``udpin:``; default PX4 SITL's TCP 4560).
    timeout_s : float
        Silence [s, wall clock] after which the fail-safe applies; in lockstep also the
        wait per step. At most a few seconds.
    lockstep : bool
        Wait for an actuator reply to every sensor message.
    startup_timeout_s : float, optional
        Lockstep wait for the very first reply [s] (an autopilot booting); default
        ``timeout_s``.
    failsafe : {"zero", "hold"}
    channel_map, scaling
        :class:`HilChannelMap`, :class:`telemetry.mavlink_sink.ActuatorScaling`.
    origin : (lat [deg], lon [deg], alt [m AMSL])
    send_ground_truth : bool
        Also send HIL_STATE_QUATERNION.
    system_id, component_id : int
        Our ids (default 1 / ``MAV_COMP_ID_USER1``, so that ground stations do not take
        the bridge for a second autopilot).
    clock : callable
        Monotonic wall clock [s] (replaceable in tests).

    Attributes
    ----------
    command : (float, float, float)
        Last (rudder [rad], stern [rad], thrust [N]) returned.
    link_ok : bool
        False while the fail-safe applies.
    silent_steps, replies : int
        Exchanges answered by the fail-safe; actuator messages received.
    """

    def __init__(
        self,
        url: str = DEFAULT_URL,
        *,
        timeout_s: float = 1.0,
        lockstep: bool = False,
        startup_timeout_s: float | None = None,
        failsafe: str = "zero",
        channel_map: HilChannelMap | None = None,
        scaling: ActuatorScaling | None = None,
        origin=DEFAULT_ORIGIN,
        magnetic_field_ned_gauss=DEFAULT_MAGNETIC_FIELD_NED_GAUSS,
        send_ground_truth: bool = True,
        system_id: int = 1,
        component_id: int = mavlink.MAV_COMP_ID_USER1,
        clock: Callable[[], float] = time.monotonic,
    ):
        for name, value in (("timeout_s", timeout_s), ("startup_timeout_s", startup_timeout_s)):
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a finite value > 0 s")
        if failsafe not in FAILSAFES:
            raise ValueError(f"failsafe = {failsafe!r}: expected one of {FAILSAFES}")
        self.timeout_s = float(timeout_s)
        self.startup_timeout_s = float(startup_timeout_s or timeout_s)
        self.lockstep = bool(lockstep)
        self.failsafe = failsafe
        self.channel_map = channel_map or HilChannelMap()
        self.scaling = scaling or ActuatorScaling()
        self.origin = tuple(float(v) for v in origin)
        self.magnetic_field_ned_gauss = tuple(float(v) for v in magnetic_field_ned_gauss)
        self.send_ground_truth = bool(send_ground_truth)
        self._clock = clock
        self.link = MavlinkLink(url, system_id=system_id, component_id=component_id)
        self.reset()

    @property
    def url(self) -> str:
        return str(self.link.url)

    def reset(self) -> None:
        """Forget the last command and the link history (a new run)."""
        self.command = (0.0, 0.0, 0.0)
        self.link_ok = True
        self.silent_steps = 0
        self.replies = 0
        self.warned = False
        self._heard = False
        self._last_reply = self._clock()
        self._last_heartbeat = -1

    # ------------------------------------------------------------------ exchange
    def send_state(self, t_s: float, row: Mapping[str, float]) -> None:
        """Send the sensor messages of one row (and a heartbeat each second of sim time)."""
        check_row(row)
        mav = self.link.mav
        second = math.floor(t_s + 1e-9)
        if second != self._last_heartbeat:
            self._last_heartbeat = second
            mav.heartbeat_send(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        mav.hil_sensor_send(
            **hil_sensor_fields(t_s, row, self.origin, self.magnetic_field_ned_gauss)
        )
        mav.hil_gps_send(**hil_gps_fields(t_s, row, self.origin))
        if self.send_ground_truth:
            mav.hil_state_quaternion_send(**hil_state_quaternion_fields(t_s, row, self.origin))

    def _apply(self, messages) -> bool:
        got = False
        for message in messages:
            if message.get_type() in ACTUATOR_MESSAGES:
                controls, armed = controls_from_message(message)
                self.command = command_from_controls(
                    controls, armed, self.channel_map, self.scaling, self.command
                )
                self.replies += 1
                got = True
        return got

    def _wait_for_reply(self, timeout_s: float) -> bool:
        deadline = self._clock() + timeout_s
        while True:
            remaining = deadline - self._clock()
            if self._apply(self.link.receive(max(0.0, remaining))):
                return True
            if remaining <= 0 or not self.link.available:
                return False

    def exchange(self, t_s: float, row: Mapping[str, float]) -> tuple[float, float, float]:
        """Send the state of ``row`` at sim time ``t_s`` [s], return the autopilot's command.

        Returns
        -------
        (rudder_rad, stern_rad, thrust_n)
            From the latest actuator message, or the fail-safe when the autopilot has
            been silent longer than ``timeout_s``.
        """
        self.send_state(t_s, row)
        if self.lockstep and self.link_ok:
            timeout = self.timeout_s if self._heard else self.startup_timeout_s
            got = self._wait_for_reply(timeout)
        else:
            got = self._apply(self.link.receive(0.0))
        now = self._clock()
        if got:
            self._heard = True
            self._last_reply = now
            self.link_ok = True
        elif self.link_ok and not self.link.available:
            self._silent("the link is down")
        elif self.lockstep and self.link_ok:
            self._silent(
                f"no actuator message within {timeout:.3g} s of HIL_SENSOR at t = {t_s:.3f} s"
            )
        elif self.link_ok and now - self._last_reply > self.timeout_s:
            self._silent(
                f"no actuator message for {now - self._last_reply:.3g} s (t = {t_s:.3f} s)"
            )
        if not self.link_ok:
            self.silent_steps += 1
            if self.failsafe == "zero":
                self.command = (0.0, 0.0, 0.0)
        return self.command

    def _silent(self, reason: str) -> None:
        self.link_ok = False
        if not self.warned:
            self.warned = True
            action = "fins and thrust zero" if self.failsafe == "zero" else "holding last command"
            warnings.warn(
                f"autopilot {self.url} silent: {reason}; fail-safe: {action}",
                HilTimeoutWarning,
                stacklevel=caller_stacklevel(),
            )

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> HilBridge:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class HilController:
    """The project's controller signature over the bridge: ``rudder = controller(t_s, x)``.

    The autopilot needs the whole state, not the error state ``x``, so the adapter takes a
    ``row_of()`` callable returning the current state row; ``x`` is ignored. The stern
    plane and thrust commands of the same exchange are in :attr:`command`.
    """

    def __init__(self, bridge: HilBridge, row_of: Callable[[], Mapping[str, float]]):
        self.bridge = bridge
        self.row_of = row_of
        self.command = (0.0, 0.0, 0.0)

    def __call__(self, t_s: float, x) -> float:
        self.command = self.bridge.exchange(t_s, self.row_of())
        return self.command[0]

    def reset(self) -> None:
        self.bridge.reset()
        self.command = (0.0, 0.0, 0.0)
