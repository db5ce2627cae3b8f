"""Closed-loop runs: simulator + controllers + recorder, one direction of data flow.

sensors/state -> guidance/reference -> controller -> ``data.ctrl`` -> physics -> recorder.
The record is kept whatever happens: a diverging or interrupted run still returns (and
saves) what was recorded until then, with ``metadata["outcome"]`` saying why it stopped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from auvsim.physics import frames
from auvsim.errors import AuvsimError, ConfigError
from auvsim.physics.simulator import Simulator, VehicleState
from auvsim.physics.vehicle import VehicleParams
from controllers.base import Controller
from controllers.speed import SpeedHold
from telemetry.record import STATE_CHANNELS, Recorder, RunRecord

STEERING_CHANNELS = (
    *STATE_CHANNELS,
    "yaw_desired_rad",
    "yaw_measured_rad",
    "rudder_cmd_rad",
    "thrust_cmd_n",
    "w1",
    "w2",
)


def _zero(t_s: float) -> float:
    return 0.0


def trim_thrust_n(params: VehicleParams, speed_m_s: float) -> float:
    """Thrust that holds ``speed_m_s`` in straight flight (paper eq. 1 with u_dot = 0) [N]."""
    return -params["C_Xuu"] * speed_m_s * abs(speed_m_s)


def state_row(state: VehicleState) -> list[float]:
    """The :data:`STATE_CHANNELS` values of one state, in order."""
    return [
        *state.position_ned_m.tolist(),
        *state.euler_rad.tolist(),
        *state.nu.tolist(),
        state.rudder_rad,
        state.stern_rad,
        state.thrust_n,
    ]


class RecordedRun:
    """Context manager that keeps a run's record whatever ends it.

    On exit the record is built with ``metadata["outcome"]`` = ``"completed"``,
    ``"diverged: ..."`` or ``"interrupted"`` and, if ``path`` is given, saved there;
    exceptions propagate after the record is saved. Inside, ``append(t_s, row)`` records
    a row and hands it, by channel name, to every live ``observer(t_s, {channel: value})``.
    """

    def __init__(
        self,
        channels,
        metadata: dict | None = None,
        path: str | Path | None = None,
        observers: Sequence[Callable[[float, dict], object]] = (),
    ):
        self.channels = tuple(channels)
        self.recorder = Recorder(self.channels)
        self.metadata = dict(metadata or {})
        self.path = Path(path) if path is not None else None
        self.observers = tuple(observers)
        self.record: RunRecord | None = None

    def __enter__(self) -> RecordedRun:
        return self

    def __len__(self) -> int:
        """Rows recorded so far."""
        return len(self.recorder)

    def append(self, t_s: float, row) -> None:
        """Record one row (values in :attr:`channels` order) and notify the observers."""
        self.recorder.append(t_s, row)
        if self.observers:
            named = dict(zip(self.channels, row, strict=True))
            for observer in self.observers:
                observer(t_s, named)

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None:
            outcome = "completed"
        elif issubclass(exc_type, KeyboardInterrupt):
            outcome = "interrupted"
        else:
            outcome = f"{exc_type.__name__}: {exc}"
        self.record = self.recorder.to_record({**self.metadata, "outcome": outcome})
        if self.path is not None:
            self.record.save(self.path)
        if isinstance(exc, AuvsimError | KeyboardInterrupt):
            exc.record = self.record  # the partial record travels with the error
        return False


def run_steering(
    controller: Controller,
    yaw_reference_rad: Callable[[float], float],
    duration_s: float,
    *,
    sim: Simulator | None = None,
    speed_m_s: float = 2.0,
    process_disturbance: Callable[[float], float] | None = None,
    measurement_noise: Callable[[float], float] | None = None,
    input_coefficients: tuple[float, float, float] = (1.0, 1.0, 0.1),
    record_path: str | Path | None = None,
    metadata: dict | None = None,
    observers: Sequence[Callable[[float, dict], object]] = (),
) -> RunRecord:
    """Yaw tracking at constant surge speed under disturbance and noise (paper §5.1).

    Parameters
    ----------
    controller : Controller
        Steering law, called with the measured x = [v, r, psi_m - psi_d]; returns the
        rudder command [rad].
    yaw_reference_rad : callable
        psi_d(t) [rad].
    duration_s : float
        Simulated time [s].
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``.
    speed_m_s : float
        Surge speed held by :class:`controllers.speed.SpeedHold` [m/s].
    process_disturbance, measurement_noise : callable, optional
        w1(t) and w2(t), sampled at every control step. w1 enters the hull as a sway force
        C_s1 w1 [N] and a yaw moment C_s2 w1 [N m]; w2 enters the yaw measurement as
        psi_m = psi + C_s3 w2 [rad] (paper eqs. 7, 9).
    input_coefficients : (C_s1, C_s2, C_s3)
    record_path : path, optional
        Where to save the record (NPZ); saved even if the run diverges or is interrupted.
    observers : sequence of callable, optional
        Live sinks called every control step as ``observer(t_s, {channel: value})`` (e.g.
        ``telemetry.rerun_sink.RerunSink.log_row``); their return value is ignored.

    Returns
    -------
    RunRecord
        Channels :data:`STEERING_CHANNELS` at every control step.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s = {duration_s!r}: expected a finite value > 0 s")
    sim = sim or Simulator()
    w1_of = process_disturbance or _zero
    w2_of = measurement_noise or _zero
    c_s1, c_s2, c_s3 = input_coefficients
    trim = trim_thrust_n(sim.params, speed_m_s)
    speed_hold = SpeedHold(speed_m_s, trim)
    controller.reset()
    state = sim.reset(nu=(speed_m_s, 0, 0, 0, 0, 0), thrust_n=trim)
    steps = round(duration_s / sim.control_period_s)
    run = RecordedRun(
        STEERING_CHANNELS,
        {"kind": "steering", "speed_m_s": speed_m_s, "duration_s": duration_s, **(metadata or {})},
        record_path,
        observers,
    )
    with run as recorder:
        for k in range(steps + 1):
            t_s = state.time_s
            yaw_desired = yaw_reference_rad(t_s)
            w1, w2 = w1_of(t_s), w2_of(t_s)
            yaw_measured = state.yaw_rad + c_s3 * w2
            x = [state.nu[1], state.nu[5], frames.wrap_angle(yaw_measured - yaw_desired)]
            rudder_cmd = controller(t_s, np.array(x))
            thrust_cmd = speed_hold(t_s, state.nu[0])
            row = [*state_row(state), yaw_desired, yaw_measured, rudder_cmd, thrust_cmd, w1, w2]
            recorder.append(t_s, row)
            if k == steps:
                break
            sim.set_command(rudder_cmd, 0.0, thrust_cmd)
            sim.set_external_wrench((0.0, c_s1 * w1, 0.0, 0.0, 0.0, c_s2 * w1))
            sim.step()
            state = sim.state()
    return run.record
