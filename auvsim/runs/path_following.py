"""Closed-loop path following in MuJoCo (paper §2.2, §3.3, §5.2; DESIGN.md §5).

One direction of data flow per control step (``sim.control_period_s``):

    state -> virtual target s_r (update law 27, integrated with the physics by
    :class:`controllers.guidance.PathFollower`) -> guidance heading psi_d (eq. 26) and
    desired depth z_d = z_D(s_r) -> steering ``controller(t, [v, r, wrap(psi - psi_d)])``
    -> rudder, depth ``controller(t, [w, q, theta, z - z_d])`` -> stern plane, SpeedHold ->
    thrust -> ``data.ctrl`` -> physics -> recorder.

The record is kept whatever ends the run (:class:`auvsim.runs.loop.RecordedRun`): a diverging
or interrupted run still returns and saves what was recorded, with
``metadata["outcome"]`` saying why; ``metadata["stopped"]`` is ``"duration"`` or
``"path end"`` (the target passed the end of the path's used range).
"""

from __future__ import annotations

import math
from pathlib import Path as FilePath

import numpy as np

from auvsim.physics import frames
from auvsim.errors import ConfigError
from auvsim.runs.loop import STATE_CHANNELS, RecordedRun, state_row, trim_thrust_n
from auvsim.physics.simulator import Simulator
from controllers.base import Controller, saturate
from controllers.guidance import PathFollower, TurnFeedforward
from controllers.paths import Path
from controllers.speed import SpeedHold
from telemetry.record import RunRecord

#: Virtual-target position channels, as :data:`telemetry.rerun_sink.TARGET` (NED [m]).
TARGET_CHANNELS = ("target_north_m", "target_east_m", "target_down_m")
#: Desired-path polyline channels, as :data:`telemetry.rerun_sink.PATH` (NED [m]).
PATH_CHANNELS = ("path_x_m", "path_y_m", "path_z_m")
#: Path-frame errors x_b/r, y_b/r (eq. 10) and z - z_D [m]; "error" in the name puts them
#: under the rerun sink's ``plots/path_error_m``.
ERROR_CHANNELS = ("x_error_m", "y_error_m", "z_error_m")
#: Channels of a path-following record, besides ``t_s``. ``path_*`` is the desired path
#: sampled uniformly in s over its used range, one point per row: a polyline for viewers,
#: not a function of time (the point the vehicle chases at time t is ``target_*``).
PATH_FOLLOWING_CHANNELS = (
    *STATE_CHANNELS,
    "yaw_desired_rad",
    *ERROR_CHANNELS,
    "s_r",
    "s_dot_m_s",
    "path_angle_rad",
    *TARGET_CHANNELS,
    *PATH_CHANNELS,
    "rudder_cmd_rad",
    "stern_cmd_rad",
    "thrust_cmd_n",
)


def path_preview(path: Path, n: int, s0: float, reach_m: float) -> np.ndarray:
    """``(n, 3)`` points of ``path`` uniform in s: its used range, or, for an unbounded
    path, ``[s0, s0 + reach]`` with the reach in parameter units at ``s0``."""
    if path.s_range is not None:
        lo, hi = path.s_range
    else:
        lo, hi = s0, s0 + reach_m / max(path.point(s0).planar_speed, 1e-9)
    return np.atleast_2d(path.position(np.linspace(lo, hi, max(2, n))))


def run_path_following(
    path: Path,
    steering: Controller,
    duration_s: float,
    *,
    depth_controller: Controller | None = None,
    lookahead_m: float = 10.0,
    sim: Simulator | None = None,
    speed_m_s: float = 2.0,
    start_position_ned_m=(0.0, 0.0, 0.0),
    start_yaw_rad: float | None = None,
    s0: float = 0.0,
    stop_at_path_end: bool = True,
    record_path: str | FilePath | None = None,
    metadata: dict | None = None,
    observers=(),
    turn_feedforward: TurnFeedforward | None = None,
    fin_limit_rad: float = math.radians(45.0),
) -> RunRecord:
    """Follow ``path`` at constant surge speed (paper §5.2).

    Parameters
    ----------
    path : controllers.paths.Path
        Reference path, NED [m].
    steering : Controller
        Called as ``steering(t_s, [v, r, wrap(psi - psi_d)])`` (m/s, rad/s, rad); returns
        the rudder command [rad].
    duration_s : float
        Simulated time [s] (> 0).
    depth_controller : Controller, optional
        Called as ``depth_controller(t_s, [w, q, theta, z - z_d])`` (m/s, rad/s, rad, m)
        with ``z_d = z_D(s_r)``; returns the stern-plane command [rad]. ``None``: stern
        plane held at 0 (2-D paths).
    lookahead_m : float
        Xi of eqs. (26)-(27) [m] (> 0).
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``.
    speed_m_s : float
        Surge speed held by :class:`controllers.speed.SpeedHold`; the vehicle starts at it.
    start_position_ned_m : array_like, shape (3,)
        Initial position [m].
    start_yaw_rad : float, optional
        Initial heading [rad]; default the path angle at ``s0``.
    s0 : float
        Initial virtual-target parameter.
    stop_at_path_end : bool
        End the run once ``s_r`` passes the end of the path's used range.
    record_path : path, optional
        Where to save the record (NPZ); saved even if the run diverges or is interrupted.
    observers : sequence of callable, optional
        Live sinks called every control step as ``observer(t_s, {channel: value})``.
    turn_feedforward : controllers.guidance.TurnFeedforward, optional
        Regulate about the steady turn of the path's curvature (``x`` shifted by
        ``(v_ss, r_d)``, rudder ``delta_ss + steering(t, x)``); ``None``: the paper's law.
    fin_limit_rad : float
        Rudder command limit after the feedforward is added [rad].

    Returns
    -------
    RunRecord
        Channels :data:`PATH_FOLLOWING_CHANNELS` at every control step.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s = {duration_s!r}: expected a finite value > 0 s")
    start = np.asarray(start_position_ned_m, dtype=float)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise ConfigError(
            f"start_position_ned_m = {start_position_ned_m!r}: expected 3 finite values [m]"
        )
    try:
        follower = PathFollower(path, lookahead_m, s0)
    except ValueError as exc:  # GuidanceError names the field
        raise ConfigError(str(exc)) from exc
    sim = sim or Simulator()
    yaw0 = path.point(follower.s_r).psi_r_rad if start_yaw_rad is None else float(start_yaw_rad)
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
    preview = path_preview(path, steps + 1, follower.s_r, 1.2 * speed_m_s * duration_s)
    run = RecordedRun(
        PATH_FOLLOWING_CHANNELS,
        {
            "kind": "path_following",
            "path": repr(path),
            "speed_m_s": speed_m_s,
            "duration_s": duration_s,
            "lookahead_m": follower.lookahead_m,
            "turn_feedforward": turn_feedforward is not None,
            "s0": follower.s_r,
            "start_position_ned_m": start.tolist(),
            "start_yaw_rad": yaw0,
            "depth_control": depth_controller is not None,
            "stopped": "duration",
            **(metadata or {}),
        },
        record_path,
        observers,
    )
    with run as recorder:
        for k in range(steps + 1):
            t_s = state.time_s
            u, v, w, _, q, r = state.nu.tolist()
            g = follower(t_s, state.position_ned_m, u, v)
            x = np.array([v, r, frames.wrap_angle(state.yaw_rad - g.psi_d_rad)])
            rudder_ff = 0.0
            if turn_feedforward is not None:
                r_d = g.curvature_1_m * g.s_dot_m_s
                v_ss, rudder_ff = turn_feedforward.trim(r_d)
                x -= (v_ss, r_d, 0.0)
            rudder_cmd = saturate(rudder_ff + steering(t_s, x), fin_limit_rad)
            stern_cmd = 0.0
            if depth_controller is not None:
                xd = np.array([w, q, state.euler_rad[1], g.z_err_m])
                stern_cmd = depth_controller(t_s, xd)
            thrust_cmd = speed_hold(t_s, u)
            row = [
                *state_row(state),
                g.psi_d_rad,
                g.x_err_m,
                g.y_err_m,
                g.z_err_m,
                g.s_r,
                g.s_dot_m_s,
                g.psi_r_rad,
                *g.target_ned_m.tolist(),
                *preview[min(k, len(preview) - 1)].tolist(),
                rudder_cmd,
                stern_cmd,
                thrust_cmd,
            ]
            recorder.append(t_s, row)
            if k == steps:
                break
            if stop_at_path_end and follower.at_end:
                run.metadata["stopped"] = "path end"
                break
            sim.set_command(rudder_cmd, stern_cmd, thrust_cmd)
            sim.step()
            state = sim.state()
    return run.record


def run_path_scenario(
    scenario,
    *,
    seed: int | None = None,
    record_path: str | FilePath | None = None,
    controllers: tuple[Controller, Controller | None] | None = None,
    sim: Simulator | None = None,
    observers=(),
) -> RunRecord:
    """Run a :class:`auvsim.scenarios.path.PathScenario` (or a name / TOML path of one).

    Parameters
    ----------
    scenario : PathScenario or str or pathlib.Path
        The experiment; a string or path is loaded with
        :func:`auvsim.scenarios.path.load_path_scenario`.
    seed : int, optional
        Overrides ``[run] seed`` (recorded only: a path run has no random input).
    record_path : path, optional
        Where to save the record (NPZ), also on divergence or interrupt.
    controllers : (steering, depth or None), optional
        Default :func:`auvsim.runs.controllers.path_controllers` of ``[controller] kind``.
    observers : sequence of callable, optional
        Live sinks, see :func:`run_path_following`.
    sim : Simulator, optional
        Default: a new simulator with the scenario's timestep and control period.
    """
    from auvsim.runs.controllers import path_controllers, turn_feedforward
    from auvsim.scenarios.path import PathScenario, load_path_scenario

    if not isinstance(scenario, PathScenario):
        scenario = load_path_scenario(scenario)
    run = scenario.run
    sim = sim or Simulator(timestep_s=run.timestep_s, control_period_s=run.control_period_s)
    steering, depth = (
        controllers if controllers is not None else path_controllers(scenario, sim.params)
    )
    return run_path_following(
        scenario.path,
        steering,
        run.duration_s,
        depth_controller=depth,
        lookahead_m=scenario.guidance.lookahead_m,
        sim=sim,
        speed_m_s=run.speed_m_s,
        start_position_ned_m=scenario.start.position_ned_m,
        start_yaw_rad=scenario.start_yaw_rad,
        s0=scenario.s0,
        record_path=record_path,
        metadata={
            "scenario": scenario.name,
            "source": scenario.source,
            "seed": run.seed if seed is None else int(seed),
            "controller": scenario.controller.kind if controllers is None else "custom",
        },
        observers=observers,
        turn_feedforward=(
            turn_feedforward(sim.params, run.speed_m_s)
            if scenario.guidance.turn_feedforward
            else None
        ),
        fin_limit_rad=scenario.controller.fin_limit_rad,
    )
