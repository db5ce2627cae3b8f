"""The GCS telemetry stream: the simulated vehicle as a submarine a ground station can watch.

Imports nothing from :mod:`auvsim`. :meth:`MavlinkSink.log_row` takes one row of plain
floats (channel name -> value, the :data:`telemetry.record.STATE_CHANNELS` names) and, at
``rate_hz`` of *simulation* time, sends HEARTBEAT (1 Hz), ATTITUDE, LOCAL_POSITION_NED,
GLOBAL_POSITION_INT, VFR_HUD, SERVO_OUTPUT_RAW and SCALED_PRESSURE, whose fields
:mod:`telemetry.mavlink.messages` maps from the row; one way, over a
:class:`telemetry.mavlink.transport.MavlinkLink`. It is the ground-station side of
``auvsim run --mavlink``, hence here beside the two-way vehicle endpoint
(:mod:`telemetry.gcs.vehicle_endpoint`), which streams the same messages.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
from telemetry.mavlink.messages import (
    ActuatorScaling,
    attitude_fields,
    check_row,
    global_position_int_fields,
    heartbeat,
    local_position_ned_fields,
    scaled_pressure_fields,
    servo_output_raw_fields,
    vfr_hud_fields,
)
from telemetry.mavlink.transport import DEFAULT_GCS_URL, MavlinkLink


class MavlinkSink:
    """Stream rows of a run as MAVLink 2 telemetry (see the module docstring).

    Parameters
    ----------
    url : str
        ``udpout:HOST:PORT`` (default: QGroundControl on this machine, 14550),
        ``udpin:HOST:PORT`` or ``tcp:HOST:PORT``. A bad URL raises
        :class:`telemetry.mavlink.transport.MavlinkUrlError` (a ``ValueError``); an unreachable
        peer gives one :class:`telemetry.mavlink.transport.MavlinkUnavailableWarning`.
    system_id, component_id : int
        MAVLink ids of the simulated vehicle (1..255).
    rate_hz : float
        Telemetry rate in simulation time [Hz]; HEARTBEAT is always 1 Hz.
    origin_lat_deg, origin_lon_deg, origin_alt_m : float
        Geodetic position of the NED origin (WGS84 [deg], [m AMSL]).
    scaling : ActuatorScaling
        Fin/thrust -> PWM scaling of SERVO_OUTPUT_RAW.
    water_density_kg_m3, gravity_m_s2 : float
        For SCALED_PRESSURE: the model's water density [kg/m^3] and gravity [m/s^2].
    """

    def __init__(
        self,
        url: str = DEFAULT_GCS_URL,
        *,
        system_id: int = 1,
        component_id: int = 1,
        rate_hz: float = 10.0,
        origin_lat_deg: float = DEFAULT_ORIGIN[0],
        origin_lon_deg: float = DEFAULT_ORIGIN[1],
        origin_alt_m: float = DEFAULT_ORIGIN[2],
        scaling: ActuatorScaling | None = None,
        water_density_kg_m3: float,
        gravity_m_s2: float,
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
        self.gravity_m_s2 = float(gravity_m_s2)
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
        second = math.floor(t_s + 1e-9)
        if second > self._last_heartbeat:
            self._last_heartbeat = second
            self.link.send(heartbeat())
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
        mav.scaled_pressure_send(
            **scaled_pressure_fields(t_s, row, self.water_density_kg_m3, self.gravity_m_s2)
        )
        self.rows_sent += 1

    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> MavlinkSink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
