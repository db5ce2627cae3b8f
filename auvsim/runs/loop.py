"""The one closed loop: state -> guidance -> controllers -> actuators -> physics -> record.

Per control step (``sim.control_period_s``): the disturbances w1(t), w2(t) are sampled;
the guidance (:mod:`auvsim.runs.guidance`: a yaw schedule or a path) gives the desired yaw
psi_d (and, following a path, the depth error z - z_D); the steering law gets
``x = [v, r, wrap(psi_m - psi_d)]`` with the measured yaw ``psi_m = psi + C_s3 w2`` and
returns the rudder; an optional depth law gets ``[w, q, theta, z - z_D]`` and returns the
stern plane; :class:`controllers.speed.SpeedHold` the thrust; the row is recorded and the
commands and the disturbance wrench (C_s1 w1, C_s2 w1) go to MuJoCo.

The record is kept whatever happens: a diverging or interrupted run still returns (and
saves) what was recorded until then, with ``metadata["outcome"]`` saying why it stopped
and ``metadata["stopped"]`` = ``"duration"`` or ``"path end"``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.simulator import Simulator
from auvsim.physics.start import VehicleStart
from auvsim.physics.trim import trim_thrust_n
from auvsim.runs.core import Command, SteppingCore
from auvsim.runs.guidance import PathGuidance, YawSchedule
from auvsim.runs.record import STATE_CHANNELS
from controllers.angles import wrap_angle
from controllers.base import Controller, saturate
from controllers.guidance import TurnFeedforward
from controllers.paths import Path as ReferencePath
from controllers.speed import SpeedHold
from telemetry.record import RunRecord

#: Channels before and after the guidance's own (see :func:`run_closed_loop`).
HEAD_CHANNELS = (*STATE_CHANNELS, "yaw_desired_rad", "yaw_measured_rad")
TAIL_CHANNELS = ("rudder_cmd_rad", "stern_cmd_rad", "thrust_cmd_n", "w1", "w2")
#: Channels of a steering record and of a path-following record.
STEERING_CHANNELS = (*HEAD_CHANNELS, *YawSchedule.channels, *TAIL_CHANNELS)
PATH_FOLLOWING_CHANNELS = (*HEAD_CHANNELS, *PathGuidance.channels, *TAIL_CHANNELS)


def _zero(t_s: float) -> float:
    return 0.0


class OnboardLaws:
    """Command source of the onboard control laws: guidance -> steering (and depth) law,
    speed hold, disturbances (see the module docstring and :func:`run_closed_loop`)."""

    def __init__(
        self,
        guidance,
        steering: Controller,
        speed_hold: SpeedHold,
        *,
        depth_controller: Controller | None = None,
        process_disturbance: Callable[[float], float] | None = None,
        measurement_noise: Callable[[float], float] | None = None,
        input_coefficients: tuple[float, float, float] = (1.0, 1.0, 0.1),
        turn_feedforward: TurnFeedforward | None = None,
        fin_limit_rad: float = math.radians(45.0),
        preview: tuple[int, float] = (1, 1.0),
    ):
        self.guidance, self.steering, self.depth = guidance, steering, depth_controller
        self.preview = preview
        self.speed_hold = speed_hold
        self.w1_of = process_disturbance or _zero
        self.w2_of = measurement_noise or _zero
        self.c_s1, self.c_s2, self.c_s3 = input_coefficients
        self.feedforward = turn_feedforward
        self.fin_limit_rad = fin_limit_rad
        self.channels = (*HEAD_CHANNELS[len(STATE_CHANNELS) :], *guidance.channels,
                         *TAIL_CHANNELS)  # fmt: skip

    def begin(self, core) -> None:
        core.metadata.update(self.guidance.start(*self.preview))
        self.steering.reset()
        if self.depth is not None:
            self.depth.reset()

    def command(self, k: int, state, final: bool) -> Command:
        t_s = state.time_s
        w1, w2 = self.w1_of(t_s), self.w2_of(t_s)
        u, v, w, _, q, r = state.nu.tolist()
        g = self.guidance(k, t_s, state)
        yaw_measured = state.yaw_rad + self.c_s3 * w2
        x = np.array([v, r, wrap_angle(yaw_measured - g.yaw_desired_rad)])
        rudder_ff = 0.0
        if self.feedforward is not None:
            v_ss, rudder_ff = self.feedforward.trim(g.yaw_rate_desired_rad_s)
            x -= (v_ss, g.yaw_rate_desired_rad_s, 0.0)
        rudder_cmd = saturate(rudder_ff + self.steering(t_s, x), self.fin_limit_rad)
        stern_cmd = 0.0
        if self.depth is not None:
            if g.depth_error_m is None:
                raise ConfigError(f"depth_controller: {self.guidance.kind} has no depth reference")
            stern_cmd = self.depth(t_s, np.array([w, q, state.euler_rad[1], g.depth_error_m]))
        thrust_cmd = self.speed_hold(t_s, u)
        return Command(
            rudder_cmd, stern_cmd, thrust_cmd,
            values=(g.yaw_desired_rad, yaw_measured, *g.values, rudder_cmd, stern_cmd,
                    thrust_cmd, w1, w2),
            wrench_body=(0.0, self.c_s1 * w1, 0.0, 0.0, 0.0, self.c_s2 * w1),
            stop="path end" if self.guidance.finished else None,
        )  # fmt: skip

    def after_step(self, state) -> None:
        pass

    def finish(self) -> dict:
        return {}


def run_closed_loop(
    guidance,
    steering: Controller,
    duration_s: float,
    *,
    depth_controller: Controller | None = None,
    sim: Simulator | None = None,
    speed_m_s: float = 2.0,
    start_position_ned_m=(0.0, 0.0, 0.0),
    start_yaw_rad: float | None = None,
    process_disturbance: Callable[[float], float] | None = None,
    measurement_noise: Callable[[float], float] | None = None,
    input_coefficients: tuple[float, float, float] = (1.0, 1.0, 0.1),
    turn_feedforward: TurnFeedforward | None = None,
    fin_limit_rad: float = math.radians(45.0),
    record_path: str | Path | None = None,
    metadata: dict | None = None,
    observers: Sequence[Callable[[float, dict], object]] = (),
) -> RunRecord:
    """Run the closed loop at constant surge speed and return its record.

    The :class:`OnboardLaws` source on the :class:`~auvsim.runs.core.SteppingCore`.

    Parameters
    ----------
    guidance : YawSchedule or PathGuidance
        What the vehicle steers towards (:mod:`auvsim.runs.guidance`).
    steering : Controller
        Called as ``steering(t_s, [v, r, wrap(psi_m - psi_d)])`` (m/s, rad/s, rad); returns
        the rudder command [rad].
    duration_s : float
        Simulated time [s] (> 0).
    depth_controller : Controller, optional
        Called as ``depth_controller(t_s, [w, q, theta, z - z_D])`` (m/s, rad/s, rad, m);
        returns the stern-plane command [rad]. ``None``: stern plane held at 0.
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``.
    speed_m_s : float
        Surge speed held by :class:`controllers.speed.SpeedHold`; the vehicle starts at it.
    start_position_ned_m : array_like, shape (3,)
        Initial position [m].
    start_yaw_rad : float, optional
        Initial heading [rad]; default the guidance's (0, or the path angle at s0).
    process_disturbance, measurement_noise : callable, optional
        w1(t) and w2(t), sampled at every control step. w1 enters the hull as a sway force
        C_s1 w1 [N] and a yaw moment C_s2 w1 [N m]; w2 enters the yaw measurement as
        psi_m = psi + C_s3 w2 [rad] (paper eqs. 7, 9).
    input_coefficients : (C_s1, C_s2, C_s3)
    turn_feedforward : controllers.guidance.TurnFeedforward, optional
        Regulate about the steady turn of the desired yaw rate (``x`` shifted by
        ``(v_ss, r_d)``, rudder ``delta_ss + steering(t, x)``); ``None``: the paper's law.
    fin_limit_rad : float
        Rudder command limit after the feedforward is added [rad].
    record_path : path, optional
        Where to save the record (NPZ); saved even if the run diverges or is interrupted.
    observers : sequence of callable, optional
        Live sinks called every control step as ``observer(t_s, {channel: value})`` (e.g.
        ``telemetry.rerun.sink.RerunSink.log_row``); their return value is ignored.

    Returns
    -------
    RunRecord
        Channels ``HEAD_CHANNELS + guidance.channels + TAIL_CHANNELS`` every control step.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s = {duration_s!r}: expected a finite value > 0 s")
    start = np.asarray(start_position_ned_m, dtype=float)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ConfigError(
            f"start_position_ned_m = {start_position_ned_m!r}: expected 3 finite values [m]"
        )
    sim = sim or Simulator()
    yaw0 = guidance.initial_yaw_rad() if start_yaw_rad is None else float(start_yaw_rad)
    source = OnboardLaws(
        guidance, steering, SpeedHold(speed_m_s, trim_thrust_n(sim.params, speed_m_s)),
        depth_controller=depth_controller, process_disturbance=process_disturbance,
        measurement_noise=measurement_noise, input_coefficients=input_coefficients,
        turn_feedforward=turn_feedforward, fin_limit_rad=fin_limit_rad,
        preview=(round(duration_s / sim.control_period_s) + 1, 1.2 * speed_m_s * duration_s),
    )  # fmt: skip
    core = SteppingCore(sim, VehicleStart(tuple(start), yaw0, speed_m_s))
    return core.run(
        source,
        duration_s,
        record_path=record_path,
        metadata={
            "kind": guidance.kind,
            "speed_m_s": speed_m_s,
            "duration_s": duration_s,
            "start_position_ned_m": start.tolist(),
            "start_yaw_rad": yaw0,
            "turn_feedforward": turn_feedforward is not None,
            "depth_control": depth_controller is not None,
            **(metadata or {}),
        },
        observers=observers,
    )


def run_steering(
    controller: Controller,
    yaw_reference_rad: Callable[[float], float],
    duration_s: float,
    **loop,
) -> RunRecord:
    """Yaw tracking of ``psi_d = yaw_reference_rad(t)`` (paper §5.1): :func:`run_closed_loop`
    with a :class:`~auvsim.runs.guidance.YawSchedule`; keywords as there."""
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
    :class:`~auvsim.runs.guidance.PathGuidance` of lookahead Xi = ``lookahead_m`` [m] from
    the target parameter ``s0``, ending at the path's end if ``stop_at_path_end``."""
    guidance = PathGuidance(path, lookahead_m, s0, stop_at_path_end)
    return run_closed_loop(guidance, steering, duration_s, **loop)
