"""The PX4 hardware-in-the-loop run: a MAVLink autopilot supplies the actuator commands.

Each control step the simulator's state goes to the autopilot as HIL_SENSOR (+ HIL_GPS at
its own rate) through :class:`telemetry.autopilots.px4_hil.HilBridge` and the autopilot's
actuator outputs
come back as the rudder, stern plane and thrust commands. Until the first actuator message
the vehicle holds its initial command and the loop runs in real time (the autopilot is
booting on our clock); then lockstep, at most ``max_speed_factor`` times real time. The
record is kept however the run ends.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.physics.simulator import Simulator
from auvsim.physics.trim import trim_thrust_n
from auvsim.runs.pacing import Pacer
from auvsim.runs.record import STATE_CHANNELS, RecordedRun, state_row
from telemetry.autopilots.px4_hil import HilBridge
from telemetry.record import RunRecord

HIL_CHANNELS = (
    *STATE_CHANNELS,
    "rudder_cmd_rad",
    "stern_cmd_rad",
    "thrust_cmd_n",
    "hil_link_ok",
    "hil_started",
)


@dataclass(frozen=True)
class VehicleStart:
    """Initial state of a bridged run.

    Attributes
    ----------
    position_ned_m : (north, east, down) [m]
    yaw_rad : float
    speed_m_s : float
        Initial surge speed [m/s]; the initial thrust holds it (trim), unless ``at_rest``.
    at_rest : bool
        Start still with zero thrust (the autopilot boots on a quiet vehicle).
    """

    position_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    speed_m_s: float = 2.0
    at_rest: bool = False

    def __post_init__(self):
        values = (*self.position_ned_m, self.yaw_rad, self.speed_m_s)
        if len(self.position_ned_m) != 3 or not all(math.isfinite(v) for v in values):
            raise ConfigError(
                f"vehicle start {self!r}: expected a finite position (3 values), yaw and speed"
            )

    def reset(self, sim: Simulator):
        """Reset ``sim`` to this start; returns (state, initial command)."""
        speed = 0.0 if self.at_rest else self.speed_m_s
        thrust = trim_thrust_n(sim.params, speed)
        state = sim.reset(
            position_ned_m=self.position_ned_m,
            euler_rad=(0.0, 0.0, self.yaw_rad),
            nu=(speed, 0, 0, 0, 0, 0),
            thrust_n=thrust,
        )
        return state, (0.0, 0.0, thrust)


def run_hil(
    bridge: HilBridge,
    duration_s: float,
    *,
    sim: Simulator | None = None,
    start: VehicleStart | None = None,
    max_speed_factor: float | None = None,
    record_path: str | Path | None = None,
    metadata: dict | None = None,
    connect: bool = True,
) -> RunRecord:
    """Run ``duration_s`` of simulated time with the autopilot behind ``bridge`` in the loop.

    Parameters
    ----------
    bridge : telemetry.autopilots.px4_hil.HilBridge
        Closed when the run ends.
    duration_s : float
        Simulated time [s], counted from the start of the run (start-up included).
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``; one exchange per control period.
    start : VehicleStart, optional
    max_speed_factor : float, optional
        Lockstep at most this many times real time (None: as fast as the autopilot
        answers). A non-lockstep bridge (a real board) always runs in real time.
    record_path : path, optional
        Saved there even if the run fails or is interrupted.
    connect : bool
        Wait for the autopilot first (:meth:`telemetry.autopilots.px4_hil.HilBridge.connect`).

    Returns
    -------
    RunRecord
        :data:`HIL_CHANNELS` at every control step; ``hil_link_ok`` is 0 where the
        fail-safe command was used, ``hil_started`` 0 before the first actuator message.

    Raises
    ------
    telemetry.autopilots.px4_hil.AutopilotNotHeardError
    telemetry.autopilots.px4_hil.AutopilotSilentError
        The autopilot never connected, or never sent an actuator message.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s = {duration_s!r}: expected a finite value > 0 s")
    sim = sim or Simulator()
    start = start or VehicleStart()
    state, initial = start.reset(sim)
    steps = round(duration_s / sim.control_period_s)
    run = RecordedRun(
        HIL_CHANNELS,
        {
            "kind": "hil",
            "autopilot": bridge.url,
            "lockstep": bridge.lockstep,
            "timeout_s": bridge.timeout_s,
            "failsafe": bridge.failsafe,
            "duration_s": duration_s,
            "max_speed_factor": max_speed_factor,
            "sensor_noise_seed": getattr(bridge.sensors, "seed", None),
            **(metadata or {}),
        },
        record_path,
    )
    try:
        with run as recorder:
            try:
                bridge.reset()
                bridge.hold(initial)
                if connect:
                    bridge.connect()
                run.metadata.update(_loop(bridge, sim, state, steps, recorder, max_speed_factor))
            finally:
                run.metadata.update(
                    replies=bridge.replies,
                    silent_steps=bridge.silent_steps,
                    startup_steps=bridge.startup_steps,
                    started_at_s=bridge.started_at_s,
                    gps_messages=bridge.gps_messages,
                    steps=len(recorder),
                )
    finally:
        bridge.close()
    return run.record


def _loop(bridge, sim, state, steps, recorder, max_speed_factor) -> dict:
    """The exchange loop; returns the lockstep phase's sim and wall durations [s]."""
    pacer = Pacer(1.0)
    lockstep_paced = False
    t0 = wall0 = None
    dt = sim.control_period_s
    for k in range(steps + 1):
        t_s = state.time_s
        values = state_row(state)
        row = dict(zip(STATE_CHANNELS, values))
        acc = sim.sensor("accelerometer")  # imu site at the CG, body axes
        row.update(acc_x_m_s2=acc[0], acc_y_m_s2=acc[1], acc_z_m_s2=acc[2])
        command = bridge.exchange(t_s, row, dt)
        if bridge.started and bridge.lockstep and not lockstep_paced:
            lockstep_paced = True
            pacer.rebase(t_s, max_speed_factor)
            t0, wall0 = t_s, time.monotonic()
        recorder.append(t_s, [*values, *command, float(bridge.link_ok), float(bridge.started)])
        if k == steps:
            break
        sim.set_command(*command)
        sim.step()
        state = sim.state()
        pacer.wait(state.time_s)
    if t0 is None:
        return {}
    return {"lockstep_sim_s": state.time_s - t0, "lockstep_wall_s": time.monotonic() - wall0}
