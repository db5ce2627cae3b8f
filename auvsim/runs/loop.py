"""The onboard laws: state -> guidance -> controllers -> actuators, one command source.

Per control step (``sim.control_period_s``): the guidance (:mod:`auvsim.runs.tasks`: a
yaw schedule or a path) gives the desired yaw psi_d (and, following a path, the depth
error z - z_D); the steering law gets ``x = [v, r, wrap(psi_m - psi_d)]`` with the yaw
as the world's measurement model gives it (``psi_m = psi + C_s3 w2``,
:meth:`auvsim.runs.world.World.measured_yaw_rad`) and returns the rudder; an optional
depth law gets ``[w, q, theta, z - z_D]`` and returns the stern plane;
:class:`controllers.speed.SpeedHold` the thrust. The laws' velocities are through the
water (``state.nu_water``: u_r, v_r, w_r, the ocean's current at the hull taken off; over
ground in still water, the same numbers), so the speed held is the speed through the water,
and a run starts at it (:meth:`auvsim.physics.start.VehicleStart.reset`); the guidance's
kinematics (:mod:`auvsim.runs.tasks`) use the velocity over ground. The disturbances are
the world's (:mod:`auvsim.runs.world`), applied by the core whatever commands the actuators.

The record is kept whatever happens: a diverging or interrupted run still returns (and
saves) what was recorded until then, with ``metadata["outcome"]`` saying why it stopped
and ``metadata["stopped"]`` = ``"duration"`` or ``"path end"``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.simulator import Simulator
from auvsim.physics.start import VehicleStart
from auvsim.physics.trim import trim_thrust_n
from auvsim.runs.core import Command, Composition, SteppingCore
from auvsim.runs.record import STATE_CHANNELS
from auvsim.runs.tasks import GuidanceStep, PathGuidance, YawSchedule
from auvsim.runs.world import World
from auvsim.scenarios.scenario import QUIET
from controllers.angles import wrap_angle
from controllers.base import Controller, saturate
from controllers.guidance import TurnFeedforward
from controllers.paths import ReferencePath
from controllers.speed import SpeedHold
from telemetry.record import RunRecord

#: Channels of the laws before and after the guidance's own (see :func:`run_closed_loop`).
HEAD_CHANNELS = ("yaw_desired_rad", "yaw_measured_rad")
TAIL_CHANNELS = ("rudder_cmd_rad", "stern_cmd_rad", "thrust_cmd_n")
#: Channels of a steering record and of a path-following record (still water).
STEERING_CHANNELS = (*STATE_CHANNELS, *HEAD_CHANNELS, *YawSchedule.channels, *TAIL_CHANNELS,
                     *World.channels)  # fmt: skip
PATH_FOLLOWING_CHANNELS = (*STATE_CHANNELS, *HEAD_CHANNELS, *PathGuidance.channels,
                           *TAIL_CHANNELS, *World.channels)  # fmt: skip


class LawInputs(NamedTuple):
    """What the onboard laws see in one cycle (:meth:`OnboardLaws.inputs`).

    Attributes
    ----------
    guidance : GuidanceStep
        The guidance's output at the cycle's state.
    yaw_measured_rad : float
        psi_m = psi + C_s3 w2 [rad].
    steering_x : numpy.ndarray, shape (3,)
        ``[v_r, r, wrap(psi_m - psi_d)]``, v_r the sway through the water (shifted by the
        turn feedforward's steady turn).
    rudder_ff_rad : float
        The turn feedforward's rudder (0 without one) [rad].
    depth_x : numpy.ndarray, shape (4,), or None
        ``[w_r, q, theta, z - z_D]``, w_r through the water; None when the guidance has no
        depth reference.
    """

    guidance: GuidanceStep
    yaw_measured_rad: float
    steering_x: np.ndarray
    rudder_ff_rad: float
    depth_x: np.ndarray | None


class OnboardLaws:
    """Command source of the onboard control laws: guidance -> steering (and depth) law,
    speed hold (see the module docstring and :func:`run_closed_loop`).

    Parameters
    ----------
    guidance : YawSchedule or PathGuidance
    steering : Controller
        ``steering(t_s, [v, r, wrap(psi_m - psi_d)])`` -> rudder [rad].
    speed_hold : SpeedHold
    depth_controller : Controller, optional
        ``depth(t_s, [w, q, theta, z - z_D])`` -> stern plane [rad].
    turn_feedforward : TurnFeedforward, optional
    fin_limit_rad : float
        Rudder command limit after the feedforward [rad].
    preview : (rows, path length [m])
        What the guidance prepares for (its ``start``).
    """

    def __init__(
        self,
        guidance,
        steering: Controller,
        speed_hold: SpeedHold,
        *,
        depth_controller: Controller | None = None,
        turn_feedforward: TurnFeedforward | None = None,
        fin_limit_rad: float = math.radians(45.0),
        preview: tuple[int, float] = (1, 1.0),
    ):
        self.guidance, self.steering, self.depth = guidance, steering, depth_controller
        self.preview = preview
        self.speed_hold = speed_hold
        self.feedforward = turn_feedforward
        self.fin_limit_rad = fin_limit_rad
        self.channels = (*HEAD_CHANNELS, *guidance.channels, *TAIL_CHANNELS)
        self.world = World()

    def begin(self, core) -> None:
        self.world = core.world
        core.metadata.update(self.guidance.start(*self.preview))
        self.steering.reset()
        if self.depth is not None:
            self.depth.reset()

    def inputs(self, k: int, state) -> LawInputs:
        """What the laws see at cycle ``k`` (the guidance is called once per cycle)."""
        _, v, w, _, q, r = state.nu_water.tolist()
        g = self.guidance(k, state.time_s, state)
        yaw_measured = self.world.measured_yaw_rad(state.yaw_rad)
        x = np.array([v, r, wrap_angle(yaw_measured - g.yaw_desired_rad)])
        rudder_ff = 0.0
        if self.feedforward is not None:
            v_ss, rudder_ff = self.feedforward.trim(g.yaw_rate_desired_rad_s)
            x -= (v_ss, g.yaw_rate_desired_rad_s, 0.0)
        depth_x = None
        if g.depth_error_m is not None:
            depth_error = self.world.measured_depth_m(g.depth_error_m)  # + a depth fault's drift
            depth_x = np.array([w, q, state.euler_rad[1], depth_error])
        return LawInputs(g, yaw_measured, x, rudder_ff, depth_x)

    def command(self, k: int, state, final: bool) -> Command:
        inputs = self.inputs(k, state)
        t_s = state.time_s
        rudder_law = self.steering(t_s, inputs.steering_x)
        stern_cmd = 0.0
        if self.depth is not None:
            if inputs.depth_x is None:
                raise ConfigError(f"depth_controller: {self.guidance.kind} has no depth reference")
            stern_cmd = self.depth(t_s, inputs.depth_x)
        return self.decide(inputs, state, rudder_law, stern_cmd)

    def decide(self, inputs: LawInputs, state, rudder_law_rad: float, stern_cmd_rad: float):
        """The cycle's :class:`Command` from the laws' outputs: the rudder is
        ``sat(feedforward + rudder_law_rad)``, the thrust the speed hold's."""
        g = inputs.guidance
        rudder_cmd = saturate(inputs.rudder_ff_rad + rudder_law_rad, self.fin_limit_rad)
        thrust_cmd = self.speed_hold(state.time_s, float(state.nu_water[0]))
        return Command(
            rudder_cmd, stern_cmd_rad, thrust_cmd,
            values=(g.yaw_desired_rad, inputs.yaw_measured_rad, *g.values, rudder_cmd,
                    stern_cmd_rad, thrust_cmd),
            stop="path end" if self.guidance.finished else None,
        )  # fmt: skip

    def after_step(self, state) -> None:
        pass

    def finish(self) -> dict:
        return {}


def closed_loop(
    guidance,
    steering: Controller,
    duration_s: float,
    *,
    depth_controller: Controller | None = None,
    sim: Simulator | None = None,
    world: World | None = None,
    speed_m_s: float = 2.0,
    start_position_ned_m=(0.0, 0.0, 0.0),
    start_yaw_rad: float | None = None,
    process_disturbance: Callable[[float], float] | None = None,
    measurement_noise: Callable[[float], float] | None = None,
    input_coefficients: tuple[float, float, float] = (1.0, 1.0, 0.1),
    turn_feedforward: TurnFeedforward | None = None,
    fin_limit_rad: float = math.radians(45.0),
    metadata: dict | None = None,
) -> Composition:
    """The closed loop at constant surge speed, composed and ready to run or step.

    The :class:`OnboardLaws` source on a :class:`~auvsim.runs.core.SteppingCore`.

    Parameters
    ----------
    guidance : YawSchedule or PathGuidance
        What the vehicle steers towards (:mod:`auvsim.runs.tasks`).
    steering : Controller
        Called as ``steering(t_s, [v_r, r, wrap(psi_m - psi_d)])`` (m/s, rad/s, rad; v_r the
        sway through the water); returns the rudder command [rad].
    duration_s : float
        Simulated time [s] (> 0).
    depth_controller : Controller, optional
        Called as ``depth_controller(t_s, [w_r, q, theta, z - z_D])`` (m/s, rad/s, rad, m;
        w_r the heave through the water);
        returns the stern-plane command [rad]. ``None``: stern plane held at 0.
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``.
    world : World, optional
        The disturbances (:class:`auvsim.runs.world.World`); default one of
        ``process_disturbance``, ``measurement_noise`` and ``input_coefficients``.
    speed_m_s : float
        Surge speed through the water held by :class:`controllers.speed.SpeedHold`; the
        vehicle starts at it.
    start_position_ned_m : array_like, shape (3,)
        Initial position [m].
    start_yaw_rad : float, optional
        Initial heading [rad]; default the guidance's (0, or the path angle at s0).
    process_disturbance, measurement_noise : callable, optional
        w1(t) and w2(t), sampled at every control step (without ``world``). w1 enters the
        hull as a sway force C_s1 w1 [N] and a yaw moment C_s2 w1 [N m]; w2 enters the yaw
        measurement as psi_m = psi + C_s3 w2 [rad] (paper eqs. 7, 9).
    input_coefficients : (C_s1, C_s2, C_s3)
    turn_feedforward : controllers.guidance.TurnFeedforward, optional
        Regulate about the steady turn of the desired yaw rate (``x`` shifted by
        ``(v_ss, r_d)``, rudder ``delta_ss + steering(t, x)``); ``None``: the paper's law.
    fin_limit_rad : float
        Rudder command limit after the feedforward is added [rad].
    metadata : dict, optional
        Merged into the record's metadata.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s = {duration_s!r}: expected a finite value > 0 s")
    start = np.asarray(start_position_ned_m, dtype=float)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ConfigError(
            f"start_position_ned_m = {start_position_ned_m!r}: expected 3 finite values [m]"
        )
    sim = sim or Simulator()
    if world is None:
        c_s1, c_s2, c_s3 = input_coefficients
        world = World(replace(QUIET, c_s1=c_s1, c_s2=c_s2, c_s3=c_s3),
                      w1=process_disturbance, w2=measurement_noise)  # fmt: skip
    yaw0 = guidance.initial_yaw_rad() if start_yaw_rad is None else float(start_yaw_rad)
    source = OnboardLaws(
        guidance, steering, SpeedHold(speed_m_s, trim_thrust_n(sim.params, speed_m_s)),
        depth_controller=depth_controller, turn_feedforward=turn_feedforward,
        fin_limit_rad=fin_limit_rad,
        preview=(round(duration_s / sim.control_period_s) + 1, 1.2 * speed_m_s * duration_s),
    )  # fmt: skip
    core = SteppingCore(sim, VehicleStart(tuple(start), yaw0, speed_m_s), world=world)
    meta = {
        "kind": guidance.kind,
        "speed_m_s": speed_m_s,
        "duration_s": duration_s,
        "start_position_ned_m": start.tolist(),
        "start_yaw_rad": yaw0,
        "turn_feedforward": turn_feedforward is not None,
        "depth_control": depth_controller is not None,
        "world": world.describe(),
        **(metadata or {}),
    }
    return Composition(core, source, duration_s, meta)


def run_closed_loop(
    guidance,
    steering: Controller,
    duration_s: float,
    *,
    record_path: str | Path | None = None,
    observers: Sequence[Callable[[float, dict], object]] = (),
    **loop,
) -> RunRecord:
    """Run :func:`closed_loop` (keywords as there) and return its record.

    Parameters
    ----------
    record_path : path, optional
        Where to save the record (NPZ); saved even if the run diverges or is interrupted.
    observers : sequence of callable, optional
        Live sinks called every control step as ``observer(t_s, {channel: value})`` (e.g.
        ``telemetry.rerun.sink.RerunSink.log_row``); their return value is ignored.

    Returns
    -------
    RunRecord
        Channels ``STATE_CHANNELS + HEAD_CHANNELS + guidance.channels + TAIL_CHANNELS +
        World.channels`` every control step.
    """
    composition = closed_loop(guidance, steering, duration_s, **loop)
    return composition.run(record_path=record_path, observers=observers)


def run_steering(
    controller: Controller,
    yaw_reference_rad: Callable[[float], float],
    duration_s: float,
    **loop,
) -> RunRecord:
    """Yaw tracking of ``psi_d = yaw_reference_rad(t)`` (paper §5.1): :func:`run_closed_loop`
    with a :class:`~auvsim.runs.tasks.YawSchedule`; keywords as there."""
    return run_closed_loop(YawSchedule(yaw_reference_rad), controller, duration_s, **loop)


def run_path_following(
    path: ReferencePath,
    steering: Controller,
    duration_s: float,
    *,
    lookahead_m: float = 10.0,
    s0: float = 0.0,
    stop_at_path_end: bool = True,
    **loop,
) -> RunRecord:
    """Follow ``path`` (paper §5.2): :func:`run_closed_loop` with a
    :class:`~auvsim.runs.tasks.PathGuidance` of lookahead Xi = ``lookahead_m`` [m] from
    the target parameter ``s0``, ending at the path's end if ``stop_at_path_end``."""
    guidance = PathGuidance(path, lookahead_m, s0, stop_at_path_end)
    return run_closed_loop(guidance, steering, duration_s, **loop)
