"""What every autopilot bridge shares: IMU quantities of a state row, output -> actuator map.

Imports nothing from :mod:`auvsim`. Used by the PX4 MAVLink HIL bridge
(:mod:`telemetry.autopilots.px4_hil`) and the ArduPilot JSON SITL backend
(:mod:`telemetry.autopilots.ardupilot_json`).
Frames (docs/design.md §2): world NED, body FRD, as MAVLink and ArduPilot use them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from telemetry.attitude import attitude_matrix
from telemetry.mavlink.geodesy import STANDARD_GRAVITY_M_S2
from telemetry.mavlink.messages import DEFAULT_SCALING

ACCEL_CHANNELS = ("acc_x_m_s2", "acc_y_m_s2", "acc_z_m_s2")
_GRAVITY_NED = np.array([0.0, 0.0, STANDARD_GRAVITY_M_S2])


# ============================================================================ IMU
def specific_force_body(row: Mapping[str, float]) -> np.ndarray:
    """Accelerometer reading, body FRD [m/s^2].

    The row's ``acc_x_m_s2``, ``acc_y_m_s2``, ``acc_z_m_s2`` if present (e.g. MuJoCo's
    accelerometer), else the quasi-static value ``-R^T g`` with standard gravity (level and still:
    (0, 0, -9.80665)).
    """
    if all(name in row for name in ACCEL_CHANNELS):
        return np.array([row[name] for name in ACCEL_CHANNELS], dtype=float)
    return -(attitude_matrix(row, transposed=True) @ _GRAVITY_NED)


# ============================================================================ actuators
@dataclass(frozen=True)
class ChannelMap:
    """Autopilot output index (0-based) and sign of each INFANTE actuator.

    A sign of -1 on the rudder makes a positive autopilot output (yaw right, nose to
    starboard in PX4 and ArduPilot) a negative INFANTE rudder angle (docs/design.md §2: a
    positive rudder turns the nose to port).
    """

    rudder: int
    stern: int
    thrust: int
    rudder_sign: float = -1.0
    stern_sign: float = 1.0
    thrust_sign: float = 1.0
    #: Number of outputs the indices may address.
    max_channels: ClassVar[int] = 32

    def __post_init__(self):
        indices = (self.rudder, self.stern, self.thrust)
        n = self.max_channels
        if len(set(indices)) != 3 or not all(isinstance(i, int) and 0 <= i < n for i in indices):
            raise ValueError(
                f"{type(self).__name__} indices (rudder, stern, thrust) = {indices}: expected "
                f"three different integers in 0..{n - 1}"
            )
        for name in ("rudder_sign", "stern_sign", "thrust_sign"):
            if getattr(self, name) not in (1.0, -1.0):
                raise ValueError(
                    f"{type(self).__name__}.{name} = {getattr(self, name)!r}: expected +-1"
                )


def command_from_controls(
    controls: Sequence[float],
    armed: bool,
    channel_map: ChannelMap,
    scaling=DEFAULT_SCALING,
    previous=None,
) -> tuple[float, float, float]:
    """(rudder [rad], stern [rad], thrust [N]) of normalised autopilot outputs in [-1, 1].

    A NaN output keeps that actuator's ``previous`` command (default 0); disarmed gives
    thrust 0. ``scaling`` is a :class:`telemetry.mavlink.messages.ActuatorScaling`.
    """
    old = previous or (0.0, 0.0, 0.0)
    m, finite = channel_map, math.isfinite
    r, s, t = controls[m.rudder], controls[m.stern], controls[m.thrust]
    rudder = scaling.fin_angle_rad(m.rudder_sign * r) if finite(r) else old[0]
    stern = scaling.fin_angle_rad(m.stern_sign * s) if finite(s) else old[1]
    thrust = scaling.thrust_n(m.thrust_sign * t) if finite(t) else old[2]
    return rudder, stern, thrust if armed else 0.0
