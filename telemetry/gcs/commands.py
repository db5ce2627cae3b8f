"""MAVLink commands -> typed vehicle requests, pure (https://mavlink.io/en/services/command.html).

Imports nothing from :mod:`auvsim`. :func:`decode_command` turns a COMMAND_LONG or
COMMAND_INT (``params`` = param1..param7; for COMMAND_INT x, y, z are params 5..7) into
one of the request dataclasses below, or a :class:`Refusal` carrying the MAV_RESULT:

=============================  ==================  ==========================================
command                        request             refused with MAV_RESULT_DENIED when
=============================  ==================  ==========================================
COMPONENT_ARM_DISARM (400)     :class:`Arm`        param1 not 0 or 1
DO_SET_MODE (176)              :class:`SetMode`    a mode the INFANTE does not fly
                                                   (:func:`telemetry.gcs.identity.
                                                   requested_mode`: PX4 main/sub modes or
                                                   base-mode flags)
NAV_RETURN_TO_LAUNCH (20)      :class:`SetMode`    (never): the RTL mode
CONDITION_YAW (115)            :class:`SetHeading` angle outside 0..360 deg, rate < 0,
                                                   direction not -1/0/1, param4 not 0/1
DO_CHANGE_SPEED (178)          :class:`SetSpeed`   speed type not 0/1 (water speed), speed
                                                   outside ``speed_range_m_s`` (-1: no change)
DO_CHANGE_ALTITUDE (186)       :class:`SetDepth`   param2 frame not GLOBAL(_INT) or
                                                   GLOBAL_RELATIVE_ALT(_INT); depth = -alt
                                                   outside 0..``max_depth_m``
SET_MESSAGE_INTERVAL (511)     :class:`SetMessage  message not streamed, interval < -1 us
                               Interval`
REQUEST_MESSAGE (512)          :class:`Request     message not one the vehicle can send
                               Message`
REQUEST_AUTOPILOT_CAPA-        :class:`Request     (never)
BILITIES (520)                 Message`
GET_HOME_POSITION (410)        :class:`Request     (never)
                               Message`
MISSION_START (300)            :class:`Start       first/last not whole numbers >= 0
                               Mission`            (the vehicle refuses an empty mission)
DO_SET_MISSION_CURRENT (224)   :class:`SetMission  seq not a whole number >= 0 (the vehicle
                               Current`            refuses one past the mission's end)
anything else                  --                  MAV_RESULT_UNSUPPORTED
=============================  ==================  ==========================================

A depth setpoint also comes as SET_POSITION_TARGET_LOCAL_NED in ``MAV_FRAME_LOCAL_NED``
with only z (and optionally yaw) used: :func:`decode_position_target`.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from telemetry.gcs.identity import MODE_RTL, requested_mode


@dataclass(frozen=True)
class Arm:
    armed: bool


@dataclass(frozen=True)
class SetMode:
    custom_mode: int


@dataclass(frozen=True)
class SetHeading:
    """Absolute yaw (``relative`` False, ``yaw_rad`` in [0, 2 pi]) or a turn by ``yaw_rad``
    (>= 0) clockwise (``direction`` 1 or 0) or counter-clockwise (-1)."""

    yaw_rad: float
    relative: bool = False
    direction: int = 1


@dataclass(frozen=True)
class SetSpeed:
    speed_m_s: float | None  # None: no change


@dataclass(frozen=True)
class SetDepth:
    depth_m: float


@dataclass(frozen=True)
class SetMessageInterval:
    message_id: int
    interval_us: int  # -1 disable, 0 default


@dataclass(frozen=True)
class RequestMessage:
    message_id: int


@dataclass(frozen=True)
class StartMission:
    first: int
    last: int  # 0: to the end


@dataclass(frozen=True)
class SetMissionCurrent:
    seq: int


@dataclass(frozen=True)
class Refusal:
    result: int
    reason: str


Request = (
    Arm | SetMode | SetHeading | SetSpeed | SetDepth | SetMessageInterval | RequestMessage
    | StartMission | SetMissionCurrent
)  # fmt: skip

DEFAULT_SPEED_RANGE_M_S = (1.0, 3.0)
DEFAULT_MAX_DEPTH_M = 100.0


def _denied(reason: str) -> Refusal:
    return Refusal(mavlink.MAV_RESULT_DENIED, reason)


def _whole(x: float) -> bool:
    return math.isfinite(x) and x == round(x)


def decode_command(
    command: int,
    params,
    *,
    streamed: Collection[int] = (),
    requestable: Collection[int] = (),
    speed_range_m_s: tuple[float, float] = DEFAULT_SPEED_RANGE_M_S,
    max_depth_m: float = DEFAULT_MAX_DEPTH_M,
    origin_alt_m: float = 0.0,
) -> Request | Refusal:
    """The request a command makes, or why it is refused (see the module table).

    Parameters
    ----------
    command : int
        ``MAV_CMD_*``.
    params : sequence of 7 floats
        param1..param7.
    streamed : collection of int
        Message ids whose interval SET_MESSAGE_INTERVAL may set.
    requestable : collection of int
        Message ids REQUEST_MESSAGE may ask for.
    speed_range_m_s, max_depth_m, origin_alt_m
        Limits of the vehicle; the altitude of the origin [m AMSL] for AMSL depths.
    """
    p = [float(v) for v in params] + [0.0] * (7 - len(params))
    if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
        if p[0] not in (0.0, 1.0):
            return _denied(f"arm param1 = {p[0]:g}: expected 0 (disarm) or 1 (arm)")
        return Arm(p[0] == 1.0)
    if command == mavlink.MAV_CMD_DO_SET_MODE:
        mode, problem = requested_mode(p[0], p[1], p[2])
        return _denied(problem) if mode is None else SetMode(mode)
    if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return SetMode(MODE_RTL)
    if command == mavlink.MAV_CMD_CONDITION_YAW:
        angle, rate, direction, relative = p[:4]
        if not (math.isfinite(angle) and 0.0 <= angle <= 360.0):
            return _denied(f"CONDITION_YAW angle {angle:g} deg: expected 0..360")
        if not (math.isfinite(rate) and rate >= 0.0):
            return _denied(f"CONDITION_YAW rate {rate:g} deg/s: expected >= 0")
        if direction not in (-1.0, 0.0, 1.0) or relative not in (0.0, 1.0):
            return _denied("CONDITION_YAW: direction must be -1/0/1 and param4 0/1")
        return SetHeading(math.radians(angle), relative == 1.0, -1 if direction < 0 else 1)
    if command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        kind, speed = p[0], p[1]
        if kind not in (0.0, 1.0):
            return _denied(f"DO_CHANGE_SPEED type {kind:g}: only 0/1 (water speed)")
        if speed == -1.0:
            return SetSpeed(None)
        lo, hi = speed_range_m_s
        if not (math.isfinite(speed) and lo <= speed <= hi):
            return _denied(f"speed {speed:g} m/s outside {lo:g}..{hi:g}")
        return SetSpeed(speed)
    if command == mavlink.MAV_CMD_DO_CHANGE_ALTITUDE:
        alt, frame = p[0], p[1]
        if frame in (
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ):
            depth = -alt
        elif frame in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT):
            depth = origin_alt_m - alt
        else:
            return _denied(f"DO_CHANGE_ALTITUDE frame {frame:g}: expected 0, 3, 5 or 6")
        if not (math.isfinite(depth) and 0.0 <= depth <= max_depth_m):
            return _denied(f"depth {depth:g} m outside 0..{max_depth_m:g} (alt = -depth)")
        return SetDepth(depth)
    if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
        msg_id, interval = p[0], p[1]
        if not _whole(msg_id) or int(msg_id) not in streamed:
            return _denied(f"message {msg_id:g} is not streamed; streamed: {sorted(streamed)}")
        if not _whole(interval) or interval < -1:
            return _denied(f"interval {interval:g} us: expected -1, 0 or > 0")
        return SetMessageInterval(int(msg_id), int(interval))
    if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
        if not _whole(p[0]) or int(p[0]) not in requestable:
            return _denied(f"message {p[0]:g} cannot be requested")
        return RequestMessage(int(p[0]))
    if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        return RequestMessage(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    if command == mavlink.MAV_CMD_GET_HOME_POSITION:
        return RequestMessage(mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    if command == mavlink.MAV_CMD_MISSION_START:
        if not (_whole(p[0]) and _whole(p[1]) and p[0] >= 0 and p[1] >= 0):
            return _denied("MISSION_START: first/last items must be whole numbers >= 0")
        return StartMission(int(p[0]), int(p[1]))
    if command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
        if not (_whole(p[0]) and p[0] >= 0):
            return _denied(f"DO_SET_MISSION_CURRENT seq {p[0]:g}: expected a whole number >= 0")
        return SetMissionCurrent(int(p[0]))
    name = getattr(mavlink.enums["MAV_CMD"].get(command), "name", str(command))
    return Refusal(mavlink.MAV_RESULT_UNSUPPORTED, f"command {name} unsupported")


def command_params(msg) -> list[float]:
    """param1..param7 of a COMMAND_LONG, or of a COMMAND_INT (x, y, z as floats)."""
    if msg.get_type() == "COMMAND_INT":
        return [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
    return [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]


#: type_mask bits of SET_POSITION_TARGET_LOCAL_NED (POSITION_TARGET_TYPEMASK).
_IGNORE_X, _IGNORE_Y, _IGNORE_Z = 1, 2, 4
_IGNORE_VEL_ACC = 8 | 16 | 32 | 64 | 128 | 256
_IGNORE_YAW, _IGNORE_YAW_RATE = 1024, 2048


def decode_position_target(
    msg, max_depth_m: float = DEFAULT_MAX_DEPTH_M
) -> list[Request] | Refusal:
    """SET_POSITION_TARGET_LOCAL_NED with only z (and yaw) -> ``[SetDepth, SetHeading?]``.

    Accepted: ``MAV_FRAME_LOCAL_NED``; x, y, velocities, accelerations (and yaw rate)
    ignored by ``type_mask``; z = depth [m] in 0..``max_depth_m``; yaw [rad] if not ignored.
    """
    mask = int(msg.type_mask)
    if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
        return _denied(f"position target frame {msg.coordinate_frame}: only LOCAL_NED (1)")
    if not (mask & _IGNORE_X and mask & _IGNORE_Y and (mask & _IGNORE_VEL_ACC) == _IGNORE_VEL_ACC):
        return _denied("position target: only z (depth) and yaw are supported")
    requests: list[Request] = []
    if not mask & _IGNORE_Z:
        depth = float(msg.z)
        if not (math.isfinite(depth) and 0.0 <= depth <= max_depth_m):
            return _denied(f"depth {depth:g} m outside 0..{max_depth_m:g}")
        requests.append(SetDepth(depth))
    if not mask & _IGNORE_YAW:
        yaw = float(msg.yaw)
        if not math.isfinite(yaw):
            return _denied("position target yaw not finite")
        requests.append(SetHeading(yaw % (2 * math.pi)))
    if not requests:
        return _denied("position target: neither z nor yaw set")
    return requests


def denied(reason: str) -> Refusal:
    """A request the vehicle understood and will not carry out (``MAV_RESULT_DENIED``)."""
    return Refusal(mavlink.MAV_RESULT_DENIED, reason)


def unsupported(reason: str) -> Refusal:
    """A request the vehicle does not implement (``MAV_RESULT_UNSUPPORTED``)."""
    return Refusal(mavlink.MAV_RESULT_UNSUPPORTED, reason)
