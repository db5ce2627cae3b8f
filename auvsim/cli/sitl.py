"""``auvsim sitl``: auvsim as the physics backend of ArduPilot SITL (JSON interface).

Start ``auvsim sitl``, then ``sim_vehicle.py -v Rover --model JSON:127.0.0.1`` (or Plane,
ArduSub). Lockstep, SITL sets the pace: for each new servo packet the PWM outputs become
the rudder, stern plane and thrust commands (:data:`telemetry.ardupilot_json.SITL_CHANNEL_MAP`),
the simulator advances :func:`telemetry.ardupilot_json.physics_steps` physics steps
(``ceil(1 / (frame_rate * dt))``, at least one), and the new state goes back as one JSON
frame. A repeated frame count is answered with the last state without stepping; a smaller
one (SITL restarted) resets the vehicle. When SITL falls silent for ``--timeout`` seconds
the command becomes the fail-safe (fins 0, thrust 0), one warning is given and the run
ends; the record is kept however the run ends.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.physics.simulator import Simulator
from auvsim.physics.trim import trim_thrust_n
from auvsim.physics.vehicle import DEFAULT_MODEL, load_vehicle
from auvsim.runs.record import STATE_CHANNELS, RecordedRun, state_row
from telemetry.ardupilot_json import (
    DEFAULT_BIND,
    DEFAULT_PORT,
    SITL_CHANNEL_MAP,
    FrameTracker,
    JsonSitlEndpoint,
    SitlEndpointError,
    SitlTimeoutWarning,
    command_from_pwm,
    physics_steps,
    state_json,
)
from telemetry.record import RunRecord

#: Record channels: the state at the start of each frame, the command SITL sent for it,
#: the frame count, the episode (incremented when SITL restarts: ``t_s`` starts again at 0)
#: and whether the link was up (0 only in the final fail-safe row).
SITL_CHANNELS = (
    *STATE_CHANNELS,
    "rudder_cmd_rad",
    "stern_cmd_rad",
    "thrust_cmd_n",
    "frame_count",
    "episode",
    "sitl_link_ok",
)
FAILSAFE_COMMAND = (0.0, 0.0, 0.0)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sitl", help="physics backend of ArduPilot SITL (sim_vehicle.py --model JSON)"
    )
    parser.add_argument(
        "--bind", default=DEFAULT_BIND, help="local address to listen on (0.0.0.0: all)"
    )
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="UDP port SITL sends to")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated time [s] (default: until SITL stops)",
    )
    parser.add_argument(
        "--timeout", type=float, default=5.0, help="SITL silence that ends the run [s]"
    )
    parser.add_argument(
        "--startup-timeout", type=float, default=120.0, help="wait for SITL's first packet [s]"
    )
    parser.add_argument("--out", type=Path, default=Path("runs"), help="output directory")
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="MJCF model file")
    parser.add_argument("--speed", type=float, default=2.0, help="initial surge speed [m/s]")
    parser.add_argument(
        "--timestep",
        type=float,
        default=None,
        help="physics step [s] (default the model's, 0.01; 0.0025 matches SITL's 400 Hz)",
    )
    parser.set_defaults(func=_run)


def run_sitl(
    endpoint: JsonSitlEndpoint,
    duration_s: float | None = None,
    *,
    sim: Simulator | None = None,
    speed_m_s: float = 2.0,
    startup_timeout_s: float | None = None,
    channel_map=SITL_CHANNEL_MAP,
    record_path: str | Path | None = None,
    metadata: dict | None = None,
) -> RunRecord:
    """Serve ArduPilot SITL from ``endpoint`` until ``duration_s`` or until SITL is silent.

    Parameters
    ----------
    endpoint : telemetry.ardupilot_json.JsonSitlEndpoint
        Closed when the run ends.
    duration_s : float, optional
        Simulated time [s] of the current episode after which the run ends; None: until
        SITL falls silent (or Ctrl-C).
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``.
    speed_m_s : float
        Initial surge speed [m/s], starting at trim thrust (also after a SITL restart).
    startup_timeout_s : float, optional
        Wait for the first packet [s]; default ``endpoint.timeout_s``.
    record_path : path, optional
        Saved there even if the run fails or is interrupted.

    Returns
    -------
    RunRecord
        :data:`SITL_CHANNELS`, one row per stepped frame plus a final row (the last state;
        on silence with the fail-safe command and ``sitl_link_ok`` = 0).
    """
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s = {duration_s!r}: expected a finite value > 0 s")
    sim = sim or Simulator()
    startup = endpoint.timeout_s if startup_timeout_s is None else startup_timeout_s
    run = RecordedRun(
        SITL_CHANNELS,
        {
            "kind": "sitl",
            "endpoint": f"udp:{endpoint.address[0]}:{endpoint.port}",
            "timeout_s": endpoint.timeout_s,
            "startup_timeout_s": startup,
            "duration_s": duration_s,
            "timestep_s": sim.timestep_s,
            **(metadata or {}),
        },
        record_path,
    )
    loop = _SitlLoop(endpoint, sim, speed_m_s, channel_map)
    try:
        with run as recorder:
            try:
                loop.run(recorder, duration_s, startup)
            finally:
                run.metadata.update(loop.summary())
    finally:
        endpoint.close()
    return run.record


class _SitlLoop:
    """The lockstep exchange; counters end up in the record's metadata."""

    def __init__(self, endpoint, sim, speed_m_s, channel_map):
        self.endpoint, self.sim, self.channel_map = endpoint, sim, channel_map
        self.speed_m_s = speed_m_s
        self.tracker = FrameTracker()
        self.frames = self.duplicates = self.resets = self.episode = 0
        self.frame_rate_hz = self.steps_per_frame = 0
        self.sender = None
        self.end = "interrupted"

    def reset_vehicle(self):
        thrust = trim_thrust_n(self.sim.params, self.speed_m_s)
        return self.sim.reset(nu=(self.speed_m_s, 0, 0, 0, 0, 0), thrust_n=thrust)

    def state_frame(self, state) -> bytes:
        row = dict(zip(STATE_CHANNELS, state_row(state)))
        acc = self.sim.sensor("accelerometer")  # imu site at the CG, body axes
        row.update(acc_x_m_s2=acc[0], acc_y_m_s2=acc[1], acc_z_m_s2=acc[2])
        return state_json(state.time_s, row)

    def run(self, recorder, duration_s, startup_timeout_s) -> None:
        state = self.reset_vehicle()
        command = FAILSAFE_COMMAND
        last_reply = None
        frame_count = -1.0
        while True:
            timeout = self.endpoint.timeout_s if self.sender else startup_timeout_s
            received = self.endpoint.receive(timeout)
            if received is None:
                self.end = "sitl silent"
                what = "servo packet" if self.sender else "servo packet yet (is SITL running?)"
                warnings.warn(
                    f"ArduPilot SITL silent: no {what} within {timeout:.3g} s on "
                    f"udp:{self.endpoint.address[0]}:{self.endpoint.port} at t = "
                    f"{state.time_s:.3f} s; fail-safe: fins and thrust zero, run ends",
                    SitlTimeoutWarning,
                    stacklevel=3,
                )
                self.sim.set_command(*FAILSAFE_COMMAND)
                row = [*state_row(state), *FAILSAFE_COMMAND, frame_count, self.episode, 0.0]
                recorder.append(state.time_s, row)
                return
            packet, self.sender = received
            kind = self.tracker.update(packet.frame_count)
            if kind == "duplicate" and last_reply is not None:
                self.duplicates += 1
                self.endpoint.reply(last_reply, self.sender)
                continue
            if kind == "reset":
                self.resets += 1
                self.episode += 1
                state = self.reset_vehicle()
                command = FAILSAFE_COMMAND
            frame_count = float(packet.frame_count)
            command = command_from_pwm(packet.pwm, self.channel_map, previous=command)
            self.frame_rate_hz = packet.frame_rate
            self.steps_per_frame = physics_steps(packet.frame_rate, self.sim.timestep_s)
            recorder.append(
                state.time_s, [*state_row(state), *command, frame_count, self.episode, 1.0]
            )
            self.sim.set_command(*command)
            self.sim.step(self.steps_per_frame)
            state = self.sim.state()
            self.frames += 1
            last_reply = self.state_frame(state)
            self.endpoint.reply(last_reply, self.sender)
            if duration_s is not None and state.time_s >= duration_s - 1e-9:
                self.end = "duration"
                row = [*state_row(state), *command, frame_count, self.episode, 1.0]
                recorder.append(state.time_s, row)
                return

    def summary(self) -> dict:
        return {
            "end": self.end,
            "frames": self.frames,
            "duplicates": self.duplicates,
            "resets": self.resets,
            "lost_frames": self.tracker.lost,
            "bad_packets": self.endpoint.bad_packets,
            "frame_rate_hz": self.frame_rate_hz,
            "steps_per_frame": self.steps_per_frame,
            "sitl_address": None if self.sender is None else f"{self.sender[0]}:{self.sender[1]}",
        }


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{name} = {value!r}: expected a finite value > 0 s")


def _run(args) -> int:
    for name in ("duration", "timeout", "startup_timeout", "timestep"):
        _positive(f"--{name.replace('_', '-')}", getattr(args, name))
    vehicle = load_vehicle(args.model)
    timestep_s = args.timestep or float(vehicle.model.opt.timestep)
    sim = Simulator(vehicle, timestep_s=timestep_s, control_period_s=timestep_s)
    try:
        endpoint = JsonSitlEndpoint(args.bind, args.port, timeout_s=args.timeout)
    except SitlEndpointError as exc:
        raise ConfigError(f"--bind/--port: {exc}") from None
    path = args.out / "sitl.npz"
    host = args.bind if args.bind not in ("0.0.0.0", "") else "<this machine's IP>"
    print(
        f"sitl: listening on udp:{endpoint.address[0]}:{endpoint.port}; start e.g. "
        f"`sim_vehicle.py -v Rover --model JSON:{host}`",
        flush=True,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            record = run_sitl(
                endpoint,
                args.duration,
                sim=sim,
                speed_m_s=args.speed,
                startup_timeout_s=args.startup_timeout,
                record_path=path,
            )
        except KeyboardInterrupt:
            print(f"sitl: interrupted; record saved to {path}")
            return 130
    for warning in caught:
        print(f"sitl: warning: {warning.message}")
    meta = record.metadata
    print(f"sitl: {meta['frames']} frames, {len(record)} samples, ended by {meta['end']}")
    if meta["sitl_address"] is None:
        print("  SITL                 never heard")
    else:
        print(f"  SITL                 {meta['sitl_address']} at {meta['frame_rate_hz']} Hz")
    print(f"  physics per frame    {meta['steps_per_frame']} x {sim.timestep_s * 1000:g} ms")
    print(f"  duplicates / resets  {meta['duplicates']} / {meta['resets']}")
    print(f"  record               {path}")
    return 0
