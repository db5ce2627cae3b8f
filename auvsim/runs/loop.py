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
from auvsim.physics.trim import trim_thrust_n
from auvsim.runs.guidance import PathGuidance, YawSchedule
from auvsim.runs.record import STATE_CHANNELS, RecordedRun, state_row
from controllers.angles import wrap_angle
from controllers.base import Controller, saturate
from controllers.guidance import TurnFeedforward
from controllers.paths import Path as ReferencePath
from controllers.speed import SpeedHold
from telemetry.record import RunRecord

#: Largest record a run may hold in memory [bytes] (float64 rows; the recorder's doubling
#: may briefly hold twice this): a longer run is refused before it starts.
MAX_RECORD_BYTES = 2 * 1024**3
#: Channels before and after the guidance's own (see :func:`run_closed_loop`).
HEAD_CHANNELS = (*STATE_CHANNELS, "yaw_desired_rad", "yaw_measured_rad")
TAIL_CHANNELS = ("rudder_cmd_rad", "stern_cmd_rad", "thrust_cmd_n", "w1", "w2")
#: Channels of a steering record and of a path-following record.
STEERING_CHANNELS = (*HEAD_CHANNELS, *YawSchedule.channels, *TAIL_CHANNELS)
PATH_FOLLOWING_CHANNELS = (*HEAD_CHANNELS, *PathGuidance.channels, *TAIL_CHANNELS)


def _zero(t_s: float) -> float:
    return 0.0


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
    w1_of = process_disturbance or _zero
    w2_of = measurement_noise or _zero
    c_s1, c_s2, c_s3 = input_coefficients
    yaw0 = guidance.initial_yaw_rad() if start_yaw_rad is None else float(start_yaw_rad)
    trim = trim_thrust_n(sim.params, speed_m_s)
    speed_hold = SpeedHold(speed_m_s, trim)
    steering.reset()
    if depth_controller is not None:
        depth_controller.reset()
    state = sim.reset(
        position_ned_m=start, euler_rad=(0.0, 0.0, yaw0), nu=(speed_m_s, 0, 0, 0, 0, 0),
        thrust_n=trim,
    )  # fmt: skip
    steps = round(duration_s / sim.control_period_s)
    channels = (*HEAD_CHANNELS, *guidance.channels, *TAIL_CHANNELS)
    record_bytes = (steps + 1) * (len(channels) + 1) * 8
    if record_bytes > MAX_RECORD_BYTES:
        raise ConfigError(
            f"duration_s = {duration_s!r}: the record would need {record_bytes / 1024**3:.3g} "
            f"GiB in memory ({steps + 1} rows of {len(channels) + 1} float64 channels); "
            f"at most {MAX_RECORD_BYTES / 1024**3:g} GiB, i.e. duration_s <= "
            f"{MAX_RECORD_BYTES // ((len(channels) + 1) * 8) * sim.control_period_s:.4g} s"
        )
    run = RecordedRun(
        channels,
        {
            "kind": guidance.kind,
            "speed_m_s": speed_m_s,
            "duration_s": duration_s,
            "start_position_ned_m": start.tolist(),
            "start_yaw_rad": yaw0,
            "turn_feedforward": turn_feedforward is not None,
            "depth_control": depth_controller is not None,
            "stopped": "duration",
            **guidance.start(steps + 1, 1.2 * speed_m_s * duration_s),
            **(metadata or {}),
        },
        record_path,
        observers,
    )
    with run as recorder:
        for k in range(steps + 1):
            t_s = state.time_s
            w1, w2 = w1_of(t_s), w2_of(t_s)
            u, v, w, _, q, r = state.nu.tolist()
            g = guidance(k, t_s, state)
            yaw_measured = state.yaw_rad + c_s3 * w2
            x = np.array([v, r, wrap_angle(yaw_measured - g.yaw_desired_rad)])
            rudder_ff = 0.0
            if turn_feedforward is not None:
                v_ss, rudder_ff = turn_feedforward.trim(g.yaw_rate_desired_rad_s)
                x -= (v_ss, g.yaw_rate_desired_rad_s, 0.0)
            rudder_cmd = saturate(rudder_ff + steering(t_s, x), fin_limit_rad)
            stern_cmd = 0.0
            if depth_controller is not None:
                if g.depth_error_m is None:
                    raise ConfigError(f"depth_controller: {guidance.kind} has no depth reference")
                xd = np.array([w, q, state.euler_rad[1], g.depth_error_m])
                stern_cmd = depth_controller(t_s, xd)
            thrust_cmd = speed_hold(t_s, u)
            recorder.append(
                t_s,
                [*state_row(state), g.yaw_desired_rad, yaw_measured, *g.values,
                 rudder_cmd, stern_cmd, thrust_cmd, w1, w2],
            )  # fmt: skip
            if k == steps:
                break
            if guidance.finished:
                run.metadata["stopped"] = "path end"
                break
            sim.set_command(rudder_cmd, stern_cmd, thrust_cmd)
            sim.set_external_wrench((0.0, c_s1 * w1, 0.0, 0.0, 0.0, c_s2 * w1))
            sim.step()
            state = sim.state()
    return run.record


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
