"""PX4 HIL actuator messages: the autopilot's outputs as (rudder, stern plane, thrust).

Imports nothing from :mod:`auvsim`. What :class:`telemetry.autopilots.px4_hil.HilBridge`
reads back from the autopilot.

Actuators come from whichever of these arrives: ``HIL_ACTUATOR_CONTROLS`` (``controls[i]``
is PX4 output ``i`` as assigned by ``PWM_MAIN_FUNC{i+1}``: reversible outputs in [-1, 1],
motors in [0, 1], thrust 0 when ``mode`` lacks ``MAV_MODE_FLAG_SAFETY_ARMED``),
``SERVO_OUTPUT_RAW`` / ``RC_CHANNELS_OVERRIDE`` (PWM, (pwm - 1500) / 500; 0 and 65535 mean
"no value", the actuator keeps its previous command).

Channel map (:class:`HilChannelMap`, 0-based output index, per-channel sign): by default
the shipped INFANTE airframe's (``telemetry/autopilots/px4/``): output 1 elevator -> stern
plane, 2 rudder -> rudder, 3 motor -> thrust, the rudder sign flipped so that a positive
output turns the nose to starboard (PX4's yaw sign; a positive INFANTE rudder turns it to
port, docs/design.md §2). Scaling (:class:`telemetry.mavlink.messages.ActuatorScaling`): fin [rad] =
value * 45 deg, thrust [N] = value * 1500 N (value >= 0) or value * 500 N (value < 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from pymavlink.dialects.v20 import common as mavlink

from telemetry.autopilots.autopilot_io import ChannelMap
from telemetry.autopilots.autopilot_io import command_from_controls as _command_from_controls
from telemetry.mavlink.messages import DEFAULT_SCALING, normalised_from_pwm

N_CONTROLS = 16
ACTUATOR_MESSAGES = ("HIL_ACTUATOR_CONTROLS", "SERVO_OUTPUT_RAW", "RC_CHANNELS_OVERRIDE")
_PWM_UNUSED = (0, 65535)


@dataclass(frozen=True)
class HilChannelMap(ChannelMap):
    """:class:`telemetry.autopilots.autopilot_io.ChannelMap` of the MAVLink HIL outputs.

    Index ``i`` is ``HIL_ACTUATOR_CONTROLS.controls[i]``, ``SERVO_OUTPUT_RAW.servo{i+1}_raw``
    or ``RC_CHANNELS_OVERRIDE.chan{i+1}_raw``. Defaults: the shipped INFANTE airframe (see
    the module docstring).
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
    """:func:`telemetry.autopilots.autopilot_io.command_from_controls` with the PX4 default map."""
    return _command_from_controls(controls, armed, channel_map, scaling, previous)
