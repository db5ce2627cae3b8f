"""Hardware-in-the-loop bridge: the simulated vehicle as the sensors of a real autopilot.

Imports nothing from :mod:`auvsim`. PX4's simulator MAVLink API (``simulator_mavlink``,
``src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp`` in PX4):

- **Connection.** PX4 SITL is a TCP *client* of 127.0.0.1:4560, so the bridge listens
  (default ``tcpin:127.0.0.1:4560``) and :meth:`HilBridge.connect` waits for it; with
  ``simulator_mavlink start -u PORT`` PX4 binds a UDP port and waits for the simulator's
  first datagram instead (``udpout:127.0.0.1:PORT``). A real board behind a serial bridge
  is ``tcp:`` or ``udpin:``. Never heard within ``connect_timeout_s``:
  :class:`AutopilotNotHeardError`.
- **Start rule** (Gazebo's): PX4's clock advances only on HIL_SENSOR and it sends no
  HIL_ACTUATOR_CONTROLS until its actuator outputs exist (seconds of sensor data after
  boot), so until the first actuator message every exchange sends the sensors and returns
  the *initial* command without waiting (:attr:`HilBridge.started` is False; the caller
  paces these steps to wall-clock time). No actuator message within
  ``startup_timeout_s`` of the connection: :class:`AutopilotSilentError`.
- **Lockstep** (``lockstep=True``, default) from the first actuator message on: every
  HIL_SENSOR waits up to ``timeout_s`` for its HIL_ACTUATOR_CONTROLS. ``lockstep=False``
  (a real board in real time) never waits. Silent longer than ``timeout_s``: one
  :class:`HilTimeoutWarning` and the fail-safe command, ``"zero"`` (fins 0, thrust 0) or
  ``"hold"``, until the next actuator message.
- **Time.** ``time_usec`` = (sim time + ``time_offset_s``) [us]: PX4 rejects 0, so the
  default offset is 1 s; PX4's ``time_boot_ms`` then reads sim time + 1 s.
- **Messages and rates** (sim time), changed by MAV_CMD_SET_MESSAGE_INTERVAL from the
  autopilot (answered with COMMAND_ACK; PX4 asks for HIL_STATE_QUATERNION every 5 ms):
  HIL_SENSOR every exchange (the lockstep clock; its interval cannot be changed);
  HIL_GPS at ``gps_rate_hz`` (10 Hz), and with ``gps="surface"`` only while the antenna
  is out of the water (``down_m <= gps_max_depth_m``; ``"always"``, ``"off"``);
  HIL_STATE_QUATERNION (ground truth) off unless asked for or ``send_ground_truth``;
  HEARTBEAT at 1 Hz.

What goes out is encoded by :mod:`telemetry.autopilots.px4_hil_messages` (the sensor
readings, GPS, ground truth); what comes back is read by
:mod:`telemetry.autopilots.px4_hil_actuators` (the channel map and the actuator messages).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink

from telemetry.autopilots.autopilot_io import specific_force_body
from telemetry.autopilots.navigation import (
    FixRepeater,
    odometry_velocity_fields,
    usbl_hil_gps_fields,
)
from telemetry.autopilots.px4_hil_actuators import (
    ACTUATOR_MESSAGES,
    HilChannelMap,
    command_from_controls,
    controls_from_message,
)
from telemetry.autopilots.px4_hil_messages import (
    DEFAULT_FIELD_NED_GAUSS,
    SensorReadings,
    hil_gps_fields,
    hil_sensor_fields,
    hil_state_quaternion_fields,
    truth_readings,
)
from telemetry.mavlink.fast_frames import FramePacker
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
from telemetry.mavlink.messages import ActuatorScaling, check_row, heartbeat
from telemetry.mavlink.transport import DEFAULT_PX4_SIMULATOR_URL, MavlinkLink
from telemetry.warn_once import WarnOnce

FAILSAFES = ("zero", "hold")
GPS_MODES = ("surface", "always", "off")
DEFAULT_TIME_OFFSET_S = 1.0
DEFAULT_GPS_RATE_HZ = 10.0
DEFAULT_GPS_MAX_DEPTH_M = 0.3
_MSG_SENSOR = mavlink.MAVLINK_MSG_ID_HIL_SENSOR
_MSG_GPS = mavlink.MAVLINK_MSG_ID_HIL_GPS
_MSG_TRUTH = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
_PACK_SENSOR = FramePacker(mavlink.MAVLink_hil_sensor_message)
_PACK_GPS = FramePacker(mavlink.MAVLink_hil_gps_message)
_PACK_TRUTH = FramePacker(mavlink.MAVLink_hil_state_quaternion_message)
_PACK_ODOMETRY = FramePacker(mavlink.MAVLink_odometry_message)


class HilTimeoutWarning(RuntimeWarning):
    """The autopilot sent no actuator message within the timeout; fail-safe command used."""


class AutopilotNotHeardError(RuntimeError):
    """No autopilot connected (or spoke) within the connection timeout."""


class AutopilotSilentError(RuntimeError):
    """The autopilot connected but sent no actuator message within the start-up timeout."""


# ============================================================================ instruments
class SensorModel(Protocol):
    """The instruments the bridge reads (``auvsim.physics.inertial_sensors.SensorSuite``)."""

    def sample(self, row: Mapping[str, float], accel_m_s2, dt_s: float) -> SensorReadings:
        """Read every sensor at a state row, given the true specific force [m/s^2] and the
        sample interval [s]."""

    def reset(self) -> None:
        """Restart the noise streams (a new run)."""


class NavigationModel(Protocol):
    """The navigation instruments (``auvsim.physics.navigation_sensors.NavigationSuite``): DVL
    samples and acoustic fixes of a row (see :mod:`telemetry.autopilots.navigation`)."""

    def sample(self, t_s: float, row: Mapping[str, float]):
        """``NavigationReadings``: ``dvl`` (None or a reading with ``t_s``, ``valid``,
        ``velocity_body_m_s``, ``sigma_m_s``), ``usbl`` (fixes with ``t_s``,
        ``position_ned_m``, ``sigma_m``), ``gps_surface``."""

    def reset(self) -> None:
        """Restart the noise streams (a new run)."""


# ============================================================================ rates
class MessageSchedule:
    """Which sensor messages go out at a sim time: intervals [s] per MAVLink message id.

    ``None`` = off, 0 = every exchange. :meth:`set_interval` applies
    MAV_CMD_SET_MESSAGE_INTERVAL's ``param2`` [us] (-1 off, 0 the default).
    """

    CHANGEABLE = (_MSG_GPS, _MSG_TRUTH)

    def __init__(self, defaults: Mapping[int, float | None]):
        self.defaults = dict(defaults)
        self.intervals = dict(defaults)
        self._last: dict[int, float] = {}

    def reset(self) -> None:
        self._last.clear()

    def set_interval(self, message_id: int, interval_us: float) -> bool:
        """Apply a requested interval; False (refused) for messages not in CHANGEABLE."""
        if message_id not in self.CHANGEABLE:
            return False
        if interval_us < 0:
            self.intervals[message_id] = None
        elif interval_us == 0:
            self.intervals[message_id] = self.defaults.get(message_id)
        else:
            self.intervals[message_id] = interval_us * 1e-6
        return True

    def due(self, message_id: int, t_s: float) -> bool:
        """True if ``message_id`` is due at ``t_s`` (and then counts it as sent)."""
        interval = self.intervals.get(message_id)
        if interval is None:
            return False
        last = self._last.get(message_id)
        if last is not None and t_s - last < interval - 1e-9:
            return False
        self._last[message_id] = t_s
        return True


# ============================================================================ bridge
class HilBridge:
    """Exchange sim state for autopilot actuator commands over MAVLink (module docstring).

    Parameters
    ----------
    url : str
        Autopilot endpoint (default ``tcpin:127.0.0.1:4560``, where PX4 SITL connects).
    timeout_s : float
        Silence [s, wall clock] after which the fail-safe applies; in lockstep also the
        wait per step once started.
    lockstep : bool
        From the first actuator message on, wait for a reply to every HIL_SENSOR.
    connect_timeout_s : float
        Wait for the autopilot to connect / speak [s, wall clock].
    startup_timeout_s : float
        Wait, after connecting, for the first actuator message [s, wall clock].
    failsafe : {"zero", "hold"}
    channel_map, scaling
        :class:`HilChannelMap`, :class:`telemetry.mavlink.messages.ActuatorScaling`.
    origin : (lat [deg], lon [deg], alt [m AMSL])
    sensors : SensorModel, optional
        The instruments read at every exchange (e.g. ``auvsim.physics.inertial_sensors.
        SensorSuite(TYPICAL, wmm_field_ned_gauss(*origin), seed)``: PX4 rejects noise-free
        baro and mag); reset with the bridge. None: the truth of
        each row in ``magnetic_field_ned_gauss``.
    magnetic_field_ned_gauss : array_like
        Earth field [gauss, NED] of the truth readings (without ``sensors``).
    gps : {"surface", "always", "off"}
    gps_rate_hz, gps_max_depth_m : float
    navigation : NavigationModel, optional
        DVL and USBL (``auvsim.physics.navigation_sensors.NavigationSuite``): each valid DVL
        sample goes out as ODOMETRY (body-frame velocity), and below the surface
        (``gps="surface"``) the latest acoustic fix as HIL_GPS with its sigma as
        ``eph``/``epv``, repeated at :data:`telemetry.autopilots.navigation.GPS_REPEAT_HZ`
        (:mod:`telemetry.autopilots.navigation`). None: neither.
    send_ground_truth : bool
        Send HIL_STATE_QUATERNION every exchange from the start.
    time_offset_s : float
        Added to sim time in ``time_usec`` (> 0: PX4 rejects 0).
    system_id, component_id : int
    clock : callable
        Monotonic wall clock [s] (replaceable in tests).
    impairment : telemetry.mavlink.impairment.LinkImpairment, optional
        The HIL link's latency and jitter (TCP: what PX4 sends arrives in order; loss,
        duplication and reordering only of what this side sends).

    Attributes
    ----------
    command : (float, float, float)
        Last (rudder [rad], stern [rad], thrust [N]) returned.
    started : bool
        An actuator message has arrived (lockstep runs from then on).
    started_at_s : float or None
        Sim time of the exchange that got the first actuator message.
    link_ok : bool
        False while the fail-safe applies.
    startup_steps, silent_steps, replies : int
        Exchanges before the first actuator message; exchanges answered by the fail-safe;
        actuator messages received.
    """

    def __init__(
        self,
        url: str = DEFAULT_PX4_SIMULATOR_URL,
        *,
        timeout_s: float = 1.0,
        lockstep: bool = True,
        connect_timeout_s: float = 60.0,
        startup_timeout_s: float = 60.0,
        failsafe: str = "zero",
        channel_map: HilChannelMap | None = None,
        scaling: ActuatorScaling | None = None,
        origin=DEFAULT_ORIGIN,
        sensors: SensorModel | None = None,
        magnetic_field_ned_gauss=DEFAULT_FIELD_NED_GAUSS,
        gps: str = "surface",
        gps_rate_hz: float = DEFAULT_GPS_RATE_HZ,
        gps_max_depth_m: float = DEFAULT_GPS_MAX_DEPTH_M,
        navigation: NavigationModel | None = None,
        send_ground_truth: bool = False,
        time_offset_s: float = DEFAULT_TIME_OFFSET_S,
        system_id: int = 1,
        component_id: int = mavlink.MAV_COMP_ID_USER1,
        clock: Callable[[], float] = time.monotonic,
        impairment=None,
    ):
        for name, value in (
            ("timeout_s", timeout_s),
            ("connect_timeout_s", connect_timeout_s),
            ("startup_timeout_s", startup_timeout_s),
            ("gps_rate_hz", gps_rate_hz),
            ("time_offset_s", time_offset_s),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: expected a finite value > 0")
        if failsafe not in FAILSAFES:
            raise ValueError(f"failsafe = {failsafe!r}: expected one of {FAILSAFES}")
        if gps not in GPS_MODES:
            raise ValueError(f"gps = {gps!r}: expected one of {GPS_MODES}")
        self.timeout_s = float(timeout_s)
        self.connect_timeout_s = float(connect_timeout_s)
        self.startup_timeout_s = float(startup_timeout_s)
        self.lockstep = bool(lockstep)
        self.failsafe = failsafe
        self.channel_map = channel_map or HilChannelMap()
        self.scaling = scaling or ActuatorScaling()
        self.origin = tuple(float(v) for v in origin)
        self.magnetic_field_ned_gauss = tuple(float(v) for v in magnetic_field_ned_gauss)
        self.sensors = sensors
        self.navigation = navigation
        self.usbl_repeater = FixRepeater()
        self.gps = gps
        self.gps_max_depth_m = float(gps_max_depth_m)
        self.time_offset_s = float(time_offset_s)
        self.schedule = MessageSchedule(
            {
                _MSG_SENSOR: 0.0,
                _MSG_GPS: None if gps == "off" else 1.0 / gps_rate_hz,
                _MSG_TRUTH: 0.0 if send_ground_truth else None,
            }
        )
        self._clock = clock
        self.link = MavlinkLink(url, system_id=system_id, component_id=component_id,
                                impairment=impairment)  # fmt: skip
        self.heard = False
        self.reset()

    @property
    def url(self) -> str:
        return str(self.link.url)

    def reset(self) -> None:
        """Forget the last command, the link history and the sensor state (a new run)."""
        self.command = (0.0, 0.0, 0.0)
        self.link_ok = True
        self.started = False
        self.started_at_s: float | None = None
        self.startup_steps = 0
        self.silent_steps = 0
        self.replies = 0
        self.gps_messages = 0
        self.odometry_messages = 0
        self.usbl_messages = 0
        self.usbl_repeater.reset()
        self._warn = WarnOnce()
        self._connected_at = self._clock()
        self._last_reply = self._clock()
        self._last_heartbeat = -1
        self._last_t_s: float | None = None
        self.schedule.reset()
        if self.sensors is not None:
            self.sensors.reset()
        if self.navigation is not None:
            self.navigation.reset()

    def hold(self, command) -> None:
        """The command returned until the first actuator message (the initial one)."""
        self.command = tuple(float(c) for c in command)

    # ------------------------------------------------------------------ connection
    def connect(self, timeout_s: float | None = None) -> None:
        """Wait for the autopilot: a TCP client to connect (``tcpin``) or, on the other
        schemes, its first message (heartbeats are sent meanwhile, so that a UDP
        autopilot learns our address).

        Raises
        ------
        AutopilotNotHeardError
            Naming the endpoint and how long we waited.
        """
        timeout = self.connect_timeout_s if timeout_s is None else timeout_s
        deadline = self._clock() + timeout
        if self.link.url.scheme == "tcpin":
            ok = self.link.accept(timeout)
        else:
            ok = False
            while not ok and self.link.available:
                self._send_heartbeat()
                messages = self.link.receive(min(0.5, max(0.0, deadline - self._clock())))
                self._apply(messages)
                ok = bool(messages)
                if self._clock() >= deadline:
                    break
        if not ok:
            self.close()
            raise AutopilotNotHeardError(
                f"no autopilot on {self.url} within {timeout:.3g} s (start PX4 SITL against "
                "it: see docs/px4.md, 'PX4 SITL')"
            )
        self.heard = True
        self._connected_at = self._last_reply = self._clock()

    def _send_heartbeat(self) -> None:
        self.link.send(heartbeat(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))

    # ------------------------------------------------------------------ exchange
    def send_state(self, t_s: float, row: Mapping[str, float], dt_s: float | None = None) -> None:
        """Send the due sensor messages of one row (and a heartbeat each second of sim time).

        ``dt_s`` is the time since the previous exchange [s] (the IMU noise is per sample);
        default the difference of successive ``t_s``, or 4 ms for the first.
        """
        check_row(row)
        if dt_s is None:
            dt_s = (
                0.004 if self._last_t_s is None or t_s <= self._last_t_s else t_s - self._last_t_s
            )
        self._last_t_s = t_s
        second = math.floor(t_s + 1e-9)
        if second != self._last_heartbeat:
            self._last_heartbeat = second
            self._send_heartbeat()
        if self.sensors is None:
            sample = truth_readings(row, self.magnetic_field_ned_gauss)
        else:
            sample = self.sensors.sample(row, specific_force_body(row), dt_s)
        self.link.profile.lap("sensors")
        off = self.time_offset_s
        link = self.link
        if self.schedule.due(_MSG_SENSOR, t_s):
            fields = hil_sensor_fields(t_s, row, self.origin, sample=sample, time_offset_s=off)
            link.send_fields(_PACK_SENSOR, fields)
        gps_ok = self.gps == "always" or row["down_m"] <= self.gps_max_depth_m
        if gps_ok and self.schedule.due(_MSG_GPS, t_s):
            link.send_fields(_PACK_GPS, hil_gps_fields(t_s, row, self.origin, off))
            self.gps_messages += 1
        if self.navigation is not None:
            self._send_navigation(t_s, row, gps_ok)
        if self.schedule.due(_MSG_TRUTH, t_s):
            link.send_fields(_PACK_TRUTH, hil_state_quaternion_fields(t_s, row, self.origin, off))

    def _send_navigation(self, t_s: float, row, gps_ok: bool) -> None:
        readings = self.navigation.sample(t_s, row)
        self.link.profile.lap("sensors")
        off = self.time_offset_s
        dvl = readings.dvl
        if dvl is not None and dvl.valid:
            self.link.send_fields(
                _PACK_ODOMETRY,
                odometry_velocity_fields(dvl.t_s, dvl.velocity_body_m_s, dvl.sigma_m_s, off),
            )
            self.odometry_messages += 1
        for fix in readings.usbl:
            self.usbl_repeater.new(fix)
        if self.gps == "surface" and not gps_ok:
            fix = self.usbl_repeater.due(t_s)
            if fix is not None:
                self.link.send_fields(
                    _PACK_GPS,
                    usbl_hil_gps_fields(fix.t_s, fix.position_ned_m, fix.sigma_m,
                                        origin=self.origin, time_offset_s=off),
                )  # fmt: skip
                self.usbl_messages += 1

    def _apply(self, messages) -> bool:
        got = False
        for message in messages:
            kind = message.get_type()
            if kind in ACTUATOR_MESSAGES:
                controls, armed = controls_from_message(message)
                self.command = command_from_controls(
                    controls, armed, self.channel_map, self.scaling, self.command
                )
                self.replies += 1
                got = True
            elif kind == "COMMAND_LONG":
                self._command(message)
        self.link.profile.lap("decode")
        return got

    def _command(self, message) -> None:
        if message.command != mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        elif self.schedule.set_interval(int(message.param1), float(message.param2)):
            result = mavlink.MAV_RESULT_ACCEPTED
        else:
            result = mavlink.MAV_RESULT_DENIED
        self.link.mav.command_ack_send(
            message.command, result, 0, 0, message.get_srcSystem(), message.get_srcComponent()
        )

    def _wait_for_reply(self, timeout_s: float) -> bool:
        deadline = self._clock() + timeout_s
        while True:
            remaining = deadline - self._clock()
            if self._apply(self.link.receive(max(0.0, remaining))):
                return True
            if remaining <= 0 or not self.link.available:
                return False

    def exchange(
        self, t_s: float, row: Mapping[str, float], dt_s: float | None = None
    ) -> tuple[float, float, float]:
        """Send the state of ``row`` at sim time ``t_s`` [s], return the autopilot's command.

        Returns
        -------
        (rudder_rad, stern_rad, thrust_n)
            Before the first actuator message the held initial command; then the latest
            actuator message's, or the fail-safe when the autopilot has been silent longer
            than ``timeout_s``.

        Raises
        ------
        AutopilotSilentError
            No actuator message within ``startup_timeout_s`` of the connection.
        """
        self.send_state(t_s, row, dt_s)
        if not self.started:
            got = self._apply(self.link.receive(0.0))
            if got:
                self.started, self.started_at_s = True, t_s
                self._last_reply = self._clock()
            else:
                self.startup_steps += 1
                waited = self._clock() - self._connected_at
                if waited > self.startup_timeout_s or not self.link.available:
                    raise AutopilotSilentError(
                        f"autopilot {self.url} sent no actuator message within "
                        f"{waited:.3g} s of connecting ({self.startup_steps} sensor messages; "
                        "is its airframe's output mapped, e.g. PWM_MAIN_FUNCn?)"
                    )
            return self.command
        if self.lockstep and self.link_ok:
            got = self._wait_for_reply(self.timeout_s)
        else:
            got = self._apply(self.link.receive(0.0))
        now = self._clock()
        if got:
            self._last_reply = now
            self.link_ok = True
        elif self.link_ok and not self.link.available:
            self._silent("the link is down")
        elif self.lockstep and self.link_ok:
            self._silent(
                f"no actuator message within {self.timeout_s:.3g} s of HIL_SENSOR at "
                f"t = {t_s:.3f} s"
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
        action = "fins and thrust zero" if self.failsafe == "zero" else "holding last command"
        self._warn(f"autopilot {self.url} silent: {reason}; fail-safe: {action}", HilTimeoutWarning)

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> HilBridge:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
