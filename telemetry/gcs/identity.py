"""Who the simulated vehicle says it is: HEARTBEAT modes, AUTOPILOT_VERSION, SYS_STATUS,
HOME_POSITION, STATUSTEXT. Pure message builders; imports nothing from :mod:`auvsim`.

Modes (HEARTBEAT ``custom_mode``, with ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``; set with
``MAV_CMD_DO_SET_MODE`` param1 = base mode with that flag, param2 = custom mode):

======  ================  =================================================================
 2      HOLD              holds the heading and depth it had when the mode was entered
 3      MISSION           flies the uploaded mission (Serret-Frenet guidance), then HOLD
 4      HEADING_DEPTH     follows the commanded heading (CONDITION_YAW) and depth
                          (SET_POSITION_TARGET_LOCAL_NED z, DO_CHANGE_ALTITUDE)
======  ================  =================================================================

The numbers are ArduSub's ALT_HOLD, AUTO and GUIDED, so that ground stations that name
submarine modes the ArduSub way (pymavlink's ``mode_mapping_bynumber``, MAVProxy's
``mode AUTO``) show and set sensible ones. The SET_MODE message works too.

``base_mode`` carries ``SAFETY_ARMED`` when armed, ``STABILIZE_ENABLED`` always,
``GUIDED_ENABLED`` in HEADING_DEPTH and ``AUTO_ENABLED`` in MISSION; ``system_status``
is ``MAV_STATE_ACTIVE`` when armed, ``MAV_STATE_STANDBY`` when not.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from telemetry.mavlink.messages import deg_e7, time_usec
from telemetry.mavlink.messages import heartbeat as heartbeat_message

MODE_HOLD = 2
MODE_MISSION = 3
MODE_HEADING_DEPTH = 4
MODE_NAMES = {MODE_HOLD: "HOLD", MODE_HEADING_DEPTH: "HEADING_DEPTH", MODE_MISSION: "MISSION"}

#: What AUTOPILOT_VERSION announces.
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
#: flight_sw_version: 0.1.0, FIRMWARE_VERSION_TYPE_DEV (major << 24 | minor << 16 | patch << 8).
FLIGHT_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 0
#: Sensors of SYS_STATUS: gyro, accelerometer, magnetometer, absolute pressure (depth).
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
)
STATUSTEXT_CHARS = 50


def base_mode(armed: bool, custom_mode: int) -> int:
    """HEARTBEAT ``base_mode`` flags for the arming state and custom mode."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if custom_mode == MODE_HEADING_DEPTH:
        flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if custom_mode == MODE_MISSION:
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    return flags


def heartbeat(armed: bool, custom_mode: int):
    """HEARTBEAT of the submarine (``MAV_TYPE_SUBMARINE``, ``MAV_AUTOPILOT_GENERIC``)."""
    return heartbeat_message(
        mavlink.MAV_TYPE_SUBMARINE,
        mavlink.MAV_AUTOPILOT_GENERIC,
        base_mode(armed, custom_mode),
        custom_mode,
        mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY,
    )


def autopilot_version(system_id: int = 1):
    """AUTOPILOT_VERSION with :data:`CAPABILITIES` (uid = system id)."""
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, int(system_id)
    )


def sys_status(errors_comm: int = 0, drop_rate_comm_cpct: int = 0, load_permille: int = 0):
    """SYS_STATUS: sensors present/enabled/healthy, no battery model (-1 / UINT16_MAX).

    ``errors_comm`` counts frames the vehicle dropped (bad CRC, garbage, bad signature).
    """
    return mavlink.MAVLink_sys_status_message(
        SENSORS, SENSORS, SENSORS, min(1000, load_permille), 65535, -1, -1,
        min(10000, drop_rate_comm_cpct), min(65535, errors_comm), 0, 0, 0, 0,
    )  # fmt: skip


def home_position(origin, t_s: float = 0.0):
    """HOME_POSITION at the NED origin on the surface: (lat, lon [deg], alt [m AMSL])."""
    lat, lon, alt = origin
    return mavlink.MAVLink_home_position_message(
        deg_e7(lat), deg_e7(lon), int(round(alt * 1000.0)),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec(t_s),
    )  # fmt: skip


def statustext(text: str, severity: int = mavlink.MAV_SEVERITY_WARNING):
    """STATUSTEXT (truncated to the 50 characters of one message)."""
    return mavlink.MAVLink_statustext_message(
        severity, text[:STATUSTEXT_CHARS].encode("ascii", "replace")
    )


#: MAVLink FTP opcodes and errors used by :func:`ftp_reply`.
FTP_ACK, FTP_NAK = 128, 129
FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS = 1, 2
FTP_ERR_FILE_NOT_FOUND = 10


def ftp_reply(request):
    """FILE_TRANSFER_PROTOCOL answer of a vehicle without files (it announces no FTP).

    Terminate/reset session: ACK; anything else (e.g. MAVProxy opening
    ``@PARAM/param.pck``): NAK with ``FileNotFound``, so the ground station falls back to
    the parameter and mission protocols at once instead of timing out.
    """
    payload = list(request.payload)
    seq = payload[0] | payload[1] << 8
    opcode = payload[3]
    ok = opcode in (FTP_TERMINATE_SESSION, FTP_RESET_SESSIONS)
    reply = [0] * 251
    reply[0], reply[1] = (seq + 1) & 0xFF, ((seq + 1) >> 8) & 0xFF
    reply[2] = payload[2]  # session
    reply[3] = FTP_ACK if ok else FTP_NAK
    reply[4] = 0 if ok else 1  # size of data
    reply[5] = opcode  # req_opcode
    if not ok:
        reply[12] = FTP_ERR_FILE_NOT_FOUND
    return mavlink.MAVLink_file_transfer_protocol_message(
        0, request.get_srcSystem(), request.get_srcComponent(), reply
    )


def notice(text: str):
    """STATUSTEXT at severity INFO (what the vehicle reports, not a warning)."""
    return statustext(text, mavlink.MAV_SEVERITY_INFO)
