"""Where a run starts: position, heading and speed, in straight level trimmed flight.

One definition serves every run: the single vehicle's stepping core
(:mod:`auvsim.runs.core`) resets its :class:`~auvsim.physics.simulator.Simulator` with
:meth:`VehicleStart.reset`, and the fleet (:mod:`auvsim.runs.fleet`) builds its N free
joints from :meth:`VehicleStart.free_joint`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics import frames
from auvsim.physics.trim import trim_thrust_n
from auvsim.physics.vehicle import VehicleParams


@dataclass(frozen=True)
class VehicleStart:
    """Initial state of a run: level (roll = pitch = 0), fins at 0.

    Attributes
    ----------
    position_ned_m : (north, east, down) [m]
    yaw_rad : float
        Heading [rad].
    speed_m_s : float
        Initial surge speed through the water [m/s] (the ocean's current at the start point
        added over ground); the initial thrust holds it (trim), unless ``at_rest``.
    at_rest : bool
        Start still in the water (drifting with its current) with zero thrust (e.g. an
        autopilot that boots on a quiet vehicle).
    """

    position_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    speed_m_s: float = 2.0
    at_rest: bool = False

    def __post_init__(self):
        position = tuple(float(v) for v in np.ravel(self.position_ned_m))
        values = (*position, self.yaw_rad, self.speed_m_s)
        if len(position) != 3 or not all(math.isfinite(v) for v in values):
            raise ConfigError(
                f"vehicle start {self!r}: expected a finite position (3 values [m]), "
                "yaw [rad] and speed [m/s]"
            )
        object.__setattr__(self, "position_ned_m", position)

    @property
    def initial_speed_m_s(self) -> float:
        """Surge speed at t = 0 [m/s] (0 at rest)."""
        return 0.0 if self.at_rest else float(self.speed_m_s)

    def thrust_n(self, params: VehicleParams) -> float:
        """Thrust at t = 0 [N]: the trim of :attr:`initial_speed_m_s`."""
        return trim_thrust_n(params, self.initial_speed_m_s)

    def free_joint(self, params: VehicleParams, current_ned_m_s=(0.0, 0.0, 0.0)):
        """``(position_ned_m (3,), quat_wxyz (4,), qvel (6,), act (3,))`` of the free joint
        and the (rudder, stern, thrust) actuator states at t = 0, in the water's
        ``current_ned_m_s`` at the start point (NED [m/s], added to qvel's linear part)."""
        nu = (self.initial_speed_m_s, 0.0, 0.0, 0.0, 0.0, 0.0)
        quat, qvel = frames.free_joint_pose((0.0, 0.0, self.yaw_rad), nu)
        if any(current_ned_m_s):
            qvel[:3] += current_ned_m_s
        act = np.array([0.0, 0.0, self.thrust_n(params)])
        return np.array(self.position_ned_m), quat, qvel, act

    def reset(self, sim):
        """Reset ``sim`` (a :class:`~auvsim.physics.simulator.Simulator`) to this start;
        returns ``(state, (rudder_rad, stern_rad, thrust_n))``, the initial command."""
        thrust = self.thrust_n(sim.params)
        state = sim.reset(
            position_ned_m=self.position_ned_m,
            euler_rad=(0.0, 0.0, self.yaw_rad),
            nu=(self.initial_speed_m_s, 0, 0, 0, 0, 0),
            thrust_n=thrust,
            through_water=True,
        )
        return state, (0.0, 0.0, thrust)
