"""The four tasks: which scenario each can use, what the policy commands, what it observes,
its tracking error and its envelope.

==========  ===================  ===================================  =====================
task        scenario             action [rad]                         law observation
==========  ===================  ===================================  =====================
heading     a yaw schedule       rudder (stern: the scenario's depth  [v, r, wrap(psi_m -
            (``[reference]``)    law, 0 without one)                  psi_d)]
depth       a path whose depth   stern plane (rudder: the scenario's  [w, q, theta, z - z_D]
            varies (3-D)         steering law)
path        any ``[path]``       rudder, stern plane                  the two above, then
                                                                      x_b/r, y_b/r
waypoints   ``[env]              rudder, stern plane                  as path
            waypoints_ned_m``
==========  ===================  ===================================  =====================

The law observation is what the designed laws get from :meth:`OnboardLaws.inputs
<auvsim.runs.loop.OnboardLaws.inputs>` (sway v, yaw rate r [rad/s], the measured yaw psi_m
= psi + C_s3 w2 minus the desired psi_d, wrapped; heave w [m/s], pitch rate q [rad/s],
pitch theta [rad], depth error [m], positive too deep; the Serret-Frenet errors of eq. 10
[m]); on a path with the turn feedforward, v and r are relative to the steady turn and the
rudder action is added to the feedforward rudder, as the laws' output is. The ``sensors``
observation is the instruments (:class:`auvsim.physics.inertial_sensors.SensorSuite`: gyro
[rad/s], accelerometer [m/s^2], magnetometer [gauss], depth [m]; the compass sees the
world's yaw noise) followed by the task's reference (:meth:`Task.reference`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from auvsim.errors import ConfigError
from auvsim.runs.controller_factory import is_3d
from auvsim.scenarios.env_table import EnvConfig, Envelope
from auvsim.scenarios.scenario import GuidanceConfig, Scenario
from controllers.angles import wrap_angle
from controllers.paths import PathError
from controllers.waypoint_path import WaypointPath

#: Bounds of the observations: beyond anything the hull does (the paper's runs stay below
#: 0.5 m/s of sway and 0.2 rad/s of yaw rate); an observation outside them ends the episode
#: as diverging (:meth:`auvsim.envs.tracking.TrackingEnv.step`).
SPEED_M_S, RATE_RAD_S, DISTANCE_M = 5.0, math.pi, 1.0e4
STEERING_OBS = (("v_m_s", -SPEED_M_S, SPEED_M_S), ("r_rad_s", -RATE_RAD_S, RATE_RAD_S),
                ("yaw_error_rad", -math.pi, math.pi))  # fmt: skip
DEPTH_OBS = (("w_m_s", -SPEED_M_S, SPEED_M_S), ("q_rad_s", -RATE_RAD_S, RATE_RAD_S),
             ("pitch_rad", -math.pi / 2, math.pi / 2),
             ("depth_error_m", -DISTANCE_M, DISTANCE_M))  # fmt: skip
PATH_OBS = (*STEERING_OBS, *DEPTH_OBS, ("x_error_m", -DISTANCE_M, DISTANCE_M),
            ("y_error_m", -DISTANCE_M, DISTANCE_M))  # fmt: skip
#: The instruments of the ``sensors`` observation, before the task's reference: gyro
#: [rad/s], accelerometer [m/s^2] (10 g), magnetometer [gauss], depth [m].
SENSOR_OBS = (
    *((f"gyro_{a}_rad_s", -RATE_RAD_S, RATE_RAD_S) for a in "pqr"),
    *((f"accel_{a}_m_s2", -100.0, 100.0) for a in "xyz"),
    *((f"mag_{a}_gauss", -1.0, 1.0) for a in "xyz"),
    ("depth_m", -DISTANCE_M, DISTANCE_M),
)
_ERRORS = (("x_error_m", -DISTANCE_M, DISTANCE_M), ("y_error_m", -DISTANCE_M, DISTANCE_M),
           ("depth_error_m", -DISTANCE_M, DISTANCE_M))  # fmt: skip


class Task:
    """One task (see the module docstring); subclasses fill in the class attributes."""

    name: str
    env_id: str
    #: Fins the policy commands, in action order.
    actions: tuple[str, ...]
    #: Law observation: (name, low, high) per component.
    law_observation: tuple[tuple[str, float, float], ...]
    #: Task reference appended to the sensors observation: (name, low, high).
    reference_observation: tuple[tuple[str, float, float], ...]
    #: Weight of the squared tracking error when ``[env.reward] tracking`` is not given.
    default_tracking_weight = 0.01
    error_unit = "m"

    def check(self, scenario: Scenario, config: EnvConfig) -> None:
        """Raise ConfigError if ``scenario`` cannot be used for this task."""
        if config.task is not None and config.task != self.name:
            raise ConfigError(
                f"{scenario.source}: [env] task = {config.task!r}: this file is for the "
                f"{config.task} task, not {self.env_id} (task {self.name!r})"
            )

    def prepare(self, scenario: Scenario, config: EnvConfig) -> Scenario:
        """The scenario the environment composes (checked)."""
        self.check(scenario, config)
        return scenario

    def observe(self, inputs) -> list[float]:
        """The law observation from :class:`auvsim.runs.loop.LawInputs`."""
        raise NotImplementedError

    def reference(self, inputs, state) -> list[float]:
        """The reference appended to the sensors observation."""
        raise NotImplementedError

    def error(self, inputs, state) -> float:
        """Tracking error of the reward at ``state`` [rad or m]."""
        raise NotImplementedError

    def outside(self, inputs, state, envelope: Envelope) -> str | None:
        """Why ``state`` is outside the envelope, or None."""
        raise NotImplementedError

    def fins(self, action: np.ndarray, inputs, state, laws) -> tuple[float, float]:
        """``(rudder law output, stern command)`` [rad] for :meth:`OnboardLaws.decide`."""
        raise NotImplementedError

    def bound(self, envelope: Envelope) -> float:
        """The envelope's bound on the tracking error [rad or m] (the termination cost's)."""
        return envelope.depth_error_m


def _needs_path(task: str, scenario: Scenario, env_id: str) -> None:
    if not scenario.follows_path:
        raise ConfigError(
            f"{scenario.source}: {env_id} (task {task!r}) needs a path-following scenario "
            "(one with a [path] table); this one tracks a yaw schedule ([reference])"
        )


class HeadingTask(Task):
    name, env_id = "heading", "auvsim/Heading-v0"
    actions = ("rudder_rad",)
    law_observation = STEERING_OBS
    reference_observation = (("sin_yaw_desired", -1.0, 1.0), ("cos_yaw_desired", -1.0, 1.0))
    default_tracking_weight = 1.0
    error_unit = "rad"

    def check(self, scenario, config):
        super().check(scenario, config)
        if scenario.follows_path:
            raise ConfigError(
                f"{scenario.source}: {self.env_id} (task 'heading') needs a steering scenario "
                "(a [reference] yaw schedule); this one follows a [path] (use "
                "auvsim/PathFollowing-v0)"
            )

    def observe(self, inputs):
        return inputs.steering_x.tolist()

    def reference(self, inputs, state):
        psi_d = inputs.guidance.yaw_desired_rad
        return [math.sin(psi_d), math.cos(psi_d)]

    def error(self, inputs, state):
        return wrap_angle(state.yaw_rad - inputs.guidance.yaw_desired_rad)

    def outside(self, inputs, state, envelope):
        e = math.degrees(abs(self.error(inputs, state)))
        if e > envelope.yaw_error_deg:
            return f"yaw error {e:.1f} deg > {envelope.yaw_error_deg:g} deg"
        return None

    def bound(self, envelope):
        return math.radians(envelope.yaw_error_deg)

    def fins(self, action, inputs, state, laws):
        stern = 0.0
        if laws.depth is not None and inputs.depth_x is not None:
            stern = laws.depth(state.time_s, inputs.depth_x)
        return float(action[0]), stern


class DepthTask(Task):
    name, env_id = "depth", "auvsim/Depth-v0"
    actions = ("stern_rad",)
    law_observation = DEPTH_OBS
    reference_observation = (("depth_desired_m", -DISTANCE_M, DISTANCE_M),)

    def check(self, scenario, config):
        super().check(scenario, config)
        _needs_path(self.name, scenario, self.env_id)
        if not is_3d(scenario.path):
            raise ConfigError(
                f"{scenario.source}: {self.env_id} (task 'depth') needs a path whose depth "
                "varies (z not 0 everywhere on its s_range); this [path] stays at depth 0"
            )

    def observe(self, inputs):
        return inputs.depth_x.tolist()

    def reference(self, inputs, state):
        return [state.depth_m - inputs.depth_x[3]]

    def error(self, inputs, state):
        return float(inputs.depth_x[3])

    def outside(self, inputs, state, envelope):
        e = abs(float(inputs.depth_x[3]))
        if e > envelope.depth_error_m:
            return f"depth error {e:.1f} m > {envelope.depth_error_m:g} m"
        return None

    def fins(self, action, inputs, state, laws):
        return laws.steering(state.time_s, inputs.steering_x), float(action[0])


class PathTask(Task):
    name, env_id = "path", "auvsim/PathFollowing-v0"
    actions = ("rudder_rad", "stern_rad")
    law_observation = PATH_OBS
    reference_observation = (*_ERRORS, ("sin_yaw_desired", -1.0, 1.0),
                             ("cos_yaw_desired", -1.0, 1.0))  # fmt: skip

    def check(self, scenario, config):
        super().check(scenario, config)
        _needs_path(self.name, scenario, self.env_id)

    @staticmethod
    def _errors(inputs) -> tuple[float, float, float]:
        x_err, y_err, z_err = inputs.guidance.values[:3]  # PathGuidance: ERROR_CHANNELS first
        return x_err, y_err, z_err

    def observe(self, inputs):
        x_err, y_err, _ = self._errors(inputs)
        return [*inputs.steering_x.tolist(), *inputs.depth_x.tolist(), x_err, y_err]

    def reference(self, inputs, state):
        psi_d = inputs.guidance.yaw_desired_rad
        return [*self._errors(inputs), math.sin(psi_d), math.cos(psi_d)]

    def error(self, inputs, state):
        _, y_err, z_err = self._errors(inputs)
        return math.hypot(y_err, z_err)

    def outside(self, inputs, state, envelope):
        x_err, y_err, z_err = self._errors(inputs)
        if abs(z_err) > envelope.depth_error_m:
            return f"depth error {abs(z_err):.1f} m > {envelope.depth_error_m:g} m"
        distance = math.hypot(x_err, y_err)
        if distance > envelope.distance_m:
            return f"distance to the target {distance:.1f} m > {envelope.distance_m:g} m"
        return None

    def bound(self, envelope):
        return math.hypot(envelope.distance_m, envelope.depth_error_m)

    def fins(self, action, inputs, state, laws):
        return float(action[0]), float(action[1])


class WaypointTask(PathTask):
    name, env_id = "waypoints", "auvsim/Waypoints-v0"

    def check(self, scenario, config):
        Task.check(self, scenario, config)
        if config.waypoints_ned_m is None:
            raise ConfigError(
                f"{scenario.source}: {self.env_id} (task 'waypoints') needs [env] "
                "waypoints_ned_m = [[north, east, down], ...] (>= 2 waypoints [m])"
            )
        if scenario.follows_path:
            raise ConfigError(
                f"{scenario.source}: {self.env_id}: the waypoints make the path; expected no "
                "[path] table beside [env] waypoints_ned_m"
            )

    def prepare(self, scenario, config):
        """The scenario with its path the smooth curve through the waypoints, from the start
        position, its heading clamped to the start heading (as a mission leaves)."""
        self.check(scenario, config)
        start = np.asarray(scenario.start.position_ned_m, dtype=float)
        points = np.vstack([start, np.asarray(config.waypoints_ned_m)])
        heading = scenario.start_yaw_rad or 0.0
        try:
            path = WaypointPath(points, start_heading_rad=heading, field="[env] waypoints_ned_m")
        except PathError as exc:
            raise ConfigError(f"{scenario.source}: {exc}") from exc
        spec = {"kind": "waypoints", "waypoints_ned_m": points.tolist()}
        return replace(scenario, path=path, path_spec=spec, reference=None,
                       guidance=replace(GuidanceConfig(), s0=0.0))  # fmt: skip


TASKS = {task.name: task for task in (HeadingTask(), DepthTask(), PathTask(), WaypointTask())}
