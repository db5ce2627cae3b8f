"""Who the simulated vehicle says it is: HEARTBEAT modes, AUTOPILOT_VERSION, SYS_STATUS,
EXTENDED_SYS_STATE, BATTERY_STATUS, HOME_POSITION, STATUSTEXT. Pure message builders;
imports nothing from :mod:`auvsim`.

Identity: ``MAV_TYPE_SUBMARINE`` with ``MAV_AUTOPILOT_PX4`` and PX4's mode encoding
(``custom_mode = main << 16 | sub << 24``), because every client decodes that one the same
way and each starts a mission through it: QGroundControl's ``PX4FirmwarePlugin`` and
MAVSDK (``mission_raw.start_mission``) send ``MAV_CMD_DO_SET_MODE`` (param1 custom-mode
flag, param2 main mode, param3 sub mode) AUTO / MISSION; pymavlink and MAVProxy look the
names up in ``mavutil.px4_map`` (``mode MISSION``). PX4's mission convention matches the
vehicle's too: item 0 is a mission item, not ArduPilot's home. The modes flown:

===========  ==============  ===============================================================
 PX4 mode     main / sub      what the INFANTE does
===========  ==============  ===============================================================
 LOITER       4 AUTO / 3      HOLD: holds the heading and depth it had when entering
 MISSION      4 AUTO / 4      flies the uploaded mission (Serret-Frenet guidance), then HOLD
 RTL          4 AUTO / 5      returns to home (the NED origin) rising to the surface, then
                              HOLD at the surface
 LAND         4 AUTO / 6      SURFACE: rises to the surface on its heading, then HOLD
 OFFBOARD     6 / 0           HEADING_DEPTH: follows the commanded heading (CONDITION_YAW)
                              and depth (SET_POSITION_TARGET_LOCAL_NED z, DO_CHANGE_ALTITUDE)
===========  ==============  ===============================================================

:func:`requested_mode` turns a mode request into one of these or a refusal: with
``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``, the PX4 main/sub pair above (any other PX4 mode --
MANUAL, ALTCTL, POSCTL, ACRO, STABILIZED, TAKEOFF, ... -- is refused by name); without
it, the standard base-mode flags: ``AUTO_ENABLED`` -> MISSION, else ``GUIDED_ENABLED`` ->
HEADING_DEPTH, else ``STABILIZE_ENABLED`` -> HOLD (``MAV_MODE_AUTO_ARMED``,
``MAV_MODE_GUIDED_ARMED``, ``MAV_MODE_STABILIZE_ARMED``); manual input alone is refused.
``SAFETY_ARMED`` in a mode request does not arm or disarm (COMPONENT_ARM_DISARM does).

``base_mode`` carries ``CUSTOM_MODE_ENABLED``, ``SAFETY_ARMED`` when armed,
``STABILIZE_ENABLED`` always, ``GUIDED_ENABLED`` in HEADING_DEPTH and the AUTO modes, and
``AUTO_ENABLED`` in the AUTO modes (as pymavlink's ``px4_map`` flags them);
``system_status`` is ``MAV_STATE_ACTIVE`` when armed, ``MAV_STATE_STANDBY`` when not.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from telemetry.mavlink.messages import deg_e7, time_usec
from telemetry.mavlink.messages import heartbeat as heartbeat_message

#: PX4 main modes (``px4_custom_mode.h``) and AUTO sub modes.
PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
            7: "STABILIZED", 8: "RATTITUDE", 9: "SIMPLE", 10: "TERMINATION"}  # fmt: skip
PX4_AUTO_SUB = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
                7: "RTGS", 8: "FOLLOW_TARGET", 9: "PRECLAND", 10: "VTOL_TAKEOFF"}  # fmt: skip
MAIN_AUTO, MAIN_OFFBOARD = 4, 6


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT ``custom_mode`` of a PX4 main/sub mode: ``main << 16 | sub << 24``."""
    return (int(main) << 16) | (int(sub) << 24)


def px4_main_sub(custom_mode: int) -> tuple[int, int]:
    """``(main, sub)`` of a PX4 ``custom_mode``."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


MODE_HOLD = px4_custom_mode(MAIN_AUTO, 3)
MODE_MISSION = px4_custom_mode(MAIN_AUTO, 4)
MODE_RTL = px4_custom_mode(MAIN_AUTO, 5)
MODE_SURFACE = px4_custom_mode(MAIN_AUTO, 6)
MODE_HEADING_DEPTH = px4_custom_mode(MAIN_OFFBOARD, 0)
MODE_NAMES = {MODE_HOLD: "HOLD", MODE_MISSION: "MISSION", MODE_RTL: "RTL",
              MODE_SURFACE: "SURFACE", MODE_HEADING_DEPTH: "HEADING_DEPTH"}  # fmt: skip
#: The PX4 name of each mode (what QGC, MAVSDK and MAVProxy show).
PX4_NAMES = {MODE_HOLD: "AUTO.LOITER", MODE_MISSION: "AUTO.MISSION", MODE_RTL: "AUTO.RTL",
             MODE_SURFACE: "AUTO.LAND", MODE_HEADING_DEPTH: "OFFBOARD"}  # fmt: skip
AUTO_MODES = (MODE_HOLD, MODE_MISSION, MODE_RTL, MODE_SURFACE)


def px4_mode_name(custom_mode: int) -> str:
    """``MAIN`` or ``AUTO.SUB`` of a PX4 custom mode (``"main 12"`` when unknown)."""
    main, sub = px4_main_sub(custom_mode)
    name = PX4_MAIN.get(main, f"main {main}")
    if main == MAIN_AUTO:
        return f"AUTO.{PX4_AUTO_SUB.get(sub, f'sub {sub}')}"
    return name


def requested_mode(base_mode: float, main_mode: float = 0.0, sub_mode: float = 0.0):
    """The mode a DO_SET_MODE (param1..3) or SET_MODE asks for: ``(mode, None)`` or
    ``(None, reason)``; see the module docstring."""
    flags = int(base_mode) if math.isfinite(base_mode) and base_mode >= 0 else -1
    if flags < 0 or flags != base_mode or flags > 255:
        return None, f"set mode: base mode {base_mode:g} is not a MAV_MODE_FLAG byte"
    if flags & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        if not all(math.isfinite(v) and v == round(v) for v in (main_mode, sub_mode)):
            return None, f"set mode: custom mode {main_mode:g}/{sub_mode:g} not whole numbers"
        main, sub = int(main_mode), int(sub_mode) if int(main_mode) == MAIN_AUTO else 0
        mode = px4_custom_mode(main, sub)
        if mode in MODE_NAMES:
            return mode, None
        flown = ", ".join(PX4_NAMES[m] for m in MODE_NAMES)
        return None, f"mode {px4_mode_name(mode)} unsupported; flown: {flown}"
    if flags & mavlink.MAV_MODE_FLAG_AUTO_ENABLED:
        return MODE_MISSION, None
    if flags & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED:
        return MODE_HEADING_DEPTH, None
    if flags & mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED:
        return MODE_HOLD, None
    return None, f"set mode: base mode {flags} asks for no mode the INFANTE flies (manual)"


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
    if custom_mode == MODE_HEADING_DEPTH or custom_mode in AUTO_MODES:
        flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if custom_mode in AUTO_MODES:
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    return flags


def heartbeat(armed: bool, custom_mode: int):
    """HEARTBEAT of the submarine (``MAV_TYPE_SUBMARINE``, ``MAV_AUTOPILOT_PX4``)."""
    return heartbeat_message(
        mavlink.MAV_TYPE_SUBMARINE,
        mavlink.MAV_AUTOPILOT_PX4,
        base_mode(armed, custom_mode),
        custom_mode,
        mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY,
    )


def autopilot_version(system_id: int = 1):
    """AUTOPILOT_VERSION with :data:`CAPABILITIES` (uid = system id)."""
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, int(system_id)
    )


#: Battery pack of :func:`battery_status`: voltage [V] from empty to full (linear in the
#: state of charge, a 12S lithium-ion pack).
PACK_EMPTY_V, PACK_FULL_V = 39.6, 50.4


def pack_voltage_v(remaining: float) -> float:
    """Pack voltage [V] at a state of charge ``remaining`` in 0..1."""
    return PACK_EMPTY_V + (PACK_FULL_V - PACK_EMPTY_V) * min(1.0, max(0.0, remaining))


def sys_status(
    errors_comm: int = 0,
    drop_rate_comm_cpct: int = 0,
    load_permille: int = 0,
    *,
    battery=None,
    fence: bool | None = None,
):
    """SYS_STATUS: the sensors that exist, present/enabled/healthy, and the battery.

    ``errors_comm`` counts frames the vehicle dropped (bad CRC, garbage, bad signature).
    ``battery``: ``(remaining 0..1, power [W], low)`` of the energy model, or None (no
    battery: -1 / UINT16_MAX as the spec says). ``fence``: None when no geofence is enabled
    (the GEOFENCE bit is then not present, but healthy: MAVProxy announces a "fence
    breach" from the health bit alone), else True while inside it. The battery
    bit is healthy unless low; ``PREARM_CHECK`` (QGroundControl's "Ready") is healthy while
    the battery is not low and the vehicle is inside its fence.
    """
    present = SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
    healthy = present
    voltage_mv, current_ca, remaining_pct = 65535, -1, -1
    if battery is not None:
        remaining, power_w, low = battery
        present |= mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
        healthy |= 0 if low else mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
        volts = pack_voltage_v(remaining)
        voltage_mv = int(round(volts * 1000))
        current_ca = int(round(100 * power_w / volts))
        remaining_pct = int(round(100 * remaining))
        if low:
            healthy &= ~mavlink.MAV_SYS_STATUS_PREARM_CHECK
    if fence is None:  # not present, and not breached: MAVProxy reads health alone
        healthy |= mavlink.MAV_SYS_STATUS_GEOFENCE
    else:
        present |= mavlink.MAV_SYS_STATUS_GEOFENCE
        healthy |= mavlink.MAV_SYS_STATUS_GEOFENCE if fence else 0
        if not fence:
            healthy &= ~mavlink.MAV_SYS_STATUS_PREARM_CHECK
    return mavlink.MAVLink_sys_status_message(
        present, present, healthy, min(1000, load_permille), voltage_mv, current_ca,
        remaining_pct, min(10000, drop_rate_comm_cpct), min(65535, errors_comm), 0, 0, 0, 0,
    )  # fmt: skip


#: Below this depth [m], or faster than :data:`UNDERWAY_M_S`, the vehicle is "in air".
SUBMERGED_M, UNDERWAY_M_S = 0.5, 0.2


def extended_sys_state(depth_m: float, speed_m_s: float):
    """EXTENDED_SYS_STATE: ``MAV_LANDED_STATE_IN_AIR`` while submerged (depth > 0.5 m) or
    underway (> 0.2 m/s), ``ON_GROUND`` at rest on the surface; no VTOL."""
    underway = depth_m > SUBMERGED_M or abs(speed_m_s) > UNDERWAY_M_S
    landed = mavlink.MAV_LANDED_STATE_IN_AIR if underway else mavlink.MAV_LANDED_STATE_ON_GROUND
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)


def battery_status(
    remaining: float, power_w: float, consumed_wh: float, capacity_wh: float, low: bool
):
    """BATTERY_STATUS of the energy model: pack voltage (cell 0 = the pack), current
    [cA] = power / voltage, consumed charge [mAh] and energy [hJ], remaining [%], time
    left at the present power [s], charge state OK or LOW."""
    volts = pack_voltage_v(remaining)
    nominal_v = pack_voltage_v(0.5)
    voltages = [int(round(volts * 1000))] + [65535] * 9
    left_s = max(0.0, remaining) * capacity_wh * 3600.0 / max(power_w, 1e-9)
    state = mavlink.MAV_BATTERY_CHARGE_STATE_LOW if low else mavlink.MAV_BATTERY_CHARGE_STATE_OK
    return mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_PROPULSION, mavlink.MAV_BATTERY_TYPE_LION, 32767,
        voltages, int(round(100 * power_w / volts)), int(round(consumed_wh / nominal_v * 1000)),
        int(round(consumed_wh * 36.0)), int(round(100 * remaining)),
        int(min(left_s, 2**31 - 1)), state,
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


def alarm(text: str):
    """STATUSTEXT at severity CRITICAL (a failsafe)."""
    return statustext(text, mavlink.MAV_SEVERITY_CRITICAL)
