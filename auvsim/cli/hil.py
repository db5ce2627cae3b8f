"""``auvsim hil``: a closed loop in which a MAVLink autopilot supplies the actuator commands.

Each control step the simulator's state goes to the autopilot as HIL_SENSOR / HIL_GPS
(:class:`telemetry.hil.HilBridge`) and the autopilot's actuator outputs come back as the
rudder, stern plane and thrust commands. The record is kept however the run ends.
"""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.physics.simulator import Simulator
from auvsim.physics.trim import trim_thrust_n
from auvsim.physics.vehicle import DEFAULT_MODEL, load_vehicle
from auvsim.runs.record import STATE_CHANNELS, RecordedRun, state_row
from telemetry.hil import FAILSAFES, HilBridge
from telemetry.mavlink_link import MavlinkUrlError
from telemetry.mavlink_sink import DEFAULT_ORIGIN
from telemetry.record import RunRecord

HIL_CHANNELS = (
    *STATE_CHANNELS,
    "rudder_cmd_rad",
    "stern_cmd_rad",
    "thrust_cmd_n",
    "hil_link_ok",
)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "hil", help="hardware in the loop: a MAVLink autopilot steers the simulated vehicle"
    )
    parser.add_argument(
        "--autopilot",
        required=True,
        metavar="URL",
        help="autopilot endpoint: tcp:HOST:PORT (PX4 SITL: tcp:127.0.0.1:4560), "
        "udpout:HOST:PORT or udpin:HOST:PORT",
    )
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("runs"), help="output directory")
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="MJCF model file")
    parser.add_argument("--speed", type=float, default=2.0, help="initial surge speed [m/s]")
    parser.add_argument(
        "--rate",
        type=float,
        default=10.0,
        help="sensor/actuator exchange rate = control rate [Hz] (PX4 wants >= 100)",
    )
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="wait for the autopilot's reply each step instead of running in real time",
    )
    parser.add_argument(
        "--timeout", type=float, default=1.0, help="autopilot silence before fail-safe [s]"
    )
    parser.add_argument(
        "--startup-timeout", type=float, default=10.0, help="lockstep wait for the first reply [s]"
    )
    parser.add_argument("--failsafe", choices=FAILSAFES, default="zero", help="silent autopilot")
    parser.add_argument(
        "--origin",
        type=float,
        nargs=3,
        default=DEFAULT_ORIGIN,
        metavar=("LAT", "LON", "ALT"),
        help="geodetic origin of the NED frame [deg deg m]",
    )
    parser.set_defaults(func=_run)


def run_hil(
    bridge: HilBridge,
    duration_s: float,
    *,
    sim: Simulator | None = None,
    speed_m_s: float = 2.0,
    realtime: bool = True,
    record_path: str | Path | None = None,
    metadata: dict | None = None,
) -> RunRecord:
    """Run ``duration_s`` of simulated time with the autopilot behind ``bridge`` in the loop.

    Parameters
    ----------
    bridge : telemetry.hil.HilBridge
    duration_s : float
        Simulated time [s].
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``.
    speed_m_s : float
        Initial surge speed [m/s], starting at trim thrust.
    realtime : bool
        Pace the loop to wall-clock time (a real autopilot's clock); otherwise run as fast
        as the exchanges allow (lockstep).
    record_path : path, optional
        Saved there even if the run fails or is interrupted.

    Returns
    -------
    RunRecord
        :data:`HIL_CHANNELS` at every control step; ``hil_link_ok`` is 0 where the
        fail-safe command was used. Metadata carries the bridge's reply counts.
    """
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s = {duration_s!r}: expected a finite value > 0 s")
    sim = sim or Simulator()
    state = sim.reset(nu=(speed_m_s, 0, 0, 0, 0, 0), thrust_n=trim_thrust_n(sim.params, speed_m_s))
    bridge.reset()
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
            **(metadata or {}),
        },
        record_path,
    )
    try:
        with run as recorder:
            try:
                _loop(bridge, sim, state, steps, recorder, realtime)
            finally:
                run.metadata.update(
                    replies=bridge.replies, silent_steps=bridge.silent_steps, steps=len(recorder)
                )
    finally:
        bridge.close()
    return run.record


def _loop(bridge, sim, state, steps, recorder, realtime) -> None:
    start = time.monotonic()
    for k in range(steps + 1):
        t_s = state.time_s
        values = state_row(state)
        row = dict(zip(STATE_CHANNELS, values))
        acc = sim.sensor("accelerometer")  # imu site at the CG, body axes
        row.update(acc_x_m_s2=acc[0], acc_y_m_s2=acc[1], acc_z_m_s2=acc[2])
        command = bridge.exchange(t_s, row)
        recorder.append(t_s, [*values, *command, float(bridge.link_ok)])
        if k == steps:
            break
        sim.set_command(*command)
        sim.step()
        state = sim.state()
        if realtime:
            time.sleep(max(0.0, start + state.time_s - time.monotonic()))


def _run(args) -> int:
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise ConfigError(f"--rate = {args.rate!r}: expected a finite value > 0 Hz")
    vehicle = load_vehicle(args.model)
    period_s = 1.0 / args.rate
    timestep_s = period_s if period_s < vehicle.model.opt.timestep else None
    try:
        sim = Simulator(vehicle, control_period_s=period_s, timestep_s=timestep_s)
    except ConfigError as exc:
        raise ConfigError(f"--rate = {args.rate:g} Hz: {exc}") from None
    path = args.out / "hil.npz"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            bridge = HilBridge(
                args.autopilot,
                timeout_s=args.timeout,
                lockstep=args.lockstep,
                startup_timeout_s=args.startup_timeout,
                failsafe=args.failsafe,
                origin=tuple(args.origin),
            )
        except (MavlinkUrlError, ValueError) as exc:
            raise ConfigError(f"--autopilot/--timeout/--origin: {exc}") from None
        try:
            record = run_hil(
                bridge,
                args.duration,
                sim=sim,
                speed_m_s=args.speed,
                realtime=not args.lockstep,
                record_path=path,
            )
        except KeyboardInterrupt:
            print(f"hil: interrupted; record saved to {path}")
            return 130
    for warning in caught:
        print(f"hil: warning: {warning.message}")
    meta = record.metadata
    print(f"hil: {len(record)} samples over {record['t_s'][-1]:.1f} s simulated")
    print(f"  autopilot            {meta['autopilot']} ({meta['replies']} actuator messages)")
    print(f"  fail-safe steps      {meta['silent_steps']} of {meta['steps']}")
    print(f"  max |rudder|         {math.degrees(abs(record['rudder_rad']).max()):.2f} deg")
    print(f"  record               {path}")
    return 0
