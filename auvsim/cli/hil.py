"""``auvsim hil``: PX4 (SITL or a HITL board) flies the simulated vehicle over MAVLink.

auvsim listens on TCP 127.0.0.1:4560 (PX4 SITL's ``simulator_mavlink`` connects there),
sends sensors holding the initial command until PX4's first actuator message, then runs
lockstep (:mod:`auvsim.runs.hil`, :class:`telemetry.autopilots.px4_hil.HilBridge`). Exit
status 0 when the run completes, 1 when the autopilot never connects or never sends an
actuator message (the record is saved either way).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.physics import sensors
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import DEFAULT_MODEL, load_vehicle
from auvsim.runs.hil import HIL_CHANNELS, VehicleStart, run_hil
from auvsim.scenarios.bridged import apply_scenario, load_bridged_scenario
from telemetry.autopilots.px4_hil import (
    DEFAULT_GPS_RATE_HZ,
    FAILSAFES,
    GPS_MODES,
    AutopilotNotHeardError,
    AutopilotSilentError,
    HilBridge,
    HilChannelMap,
)
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
from telemetry.mavlink.transport import DEFAULT_PX4_SIMULATOR_URL as DEFAULT_URL
from telemetry.mavlink.transport import MavlinkBindError, MavlinkUrlError

__all__ = ["HIL_CHANNELS", "register", "run_hil"]


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "hil", help="hardware in the loop: PX4 (SITL or a board) steers the simulated vehicle"
    )
    parser.add_argument(
        "--autopilot",
        default=DEFAULT_URL,
        metavar="URL",
        help=f"endpoint (default {DEFAULT_URL}, where PX4 SITL connects); udpout:HOST:PORT "
        "for PX4 started with simulator_mavlink -u; tcp:/udpin: for a board behind a bridge",
    )
    add_scenario_argument(parser, "px4_infante")
    add_rerun_argument(parser, "hil")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("runs"), help="output directory")
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="MJCF model file")
    add_start_arguments(parser)
    parser.add_argument(
        "--rate", type=float, default=250.0, help="HIL_SENSOR rate = control rate [Hz]"
    )
    parser.add_argument(
        "--realtime",
        action="store_true",
        help="a real board: never wait for replies, run at wall-clock speed (default lockstep)",
    )
    parser.add_argument(
        "--max-speed-factor",
        type=float,
        default=None,
        metavar="K",
        help="lockstep at most K times real time (default: as fast as PX4 answers)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="autopilot silence before the fail-safe [s]; lockstep waits this long for each "
        "reply, so a paused autopilot pauses the simulation (default 10 s; --realtime 1 s)",
    )
    parser.add_argument(
        "--connect-timeout", type=float, default=60.0, help="wait for PX4 to connect [s]"
    )
    parser.add_argument(
        "--startup-timeout",
        type=float,
        default=60.0,
        help="wait after connecting for the first actuator message [s]",
    )
    parser.add_argument("--failsafe", choices=FAILSAFES, default="zero", help="silent autopilot")
    parser.add_argument(
        "--channels",
        type=int,
        nargs=3,
        default=None,
        metavar=("RUDDER", "STERN", "THRUST"),
        help="0-based output indices (default 2 1 3: the shipped INFANTE airframe)",
    )
    parser.add_argument(
        "--signs",
        type=float,
        nargs=3,
        default=None,
        metavar=("RUDDER", "STERN", "THRUST"),
        help="per-channel signs (default -1 1 1: positive output = nose to starboard)",
    )
    parser.add_argument("--gps", choices=GPS_MODES, default="surface", help="when HIL_GPS is sent")
    parser.add_argument("--gps-rate", type=float, default=DEFAULT_GPS_RATE_HZ, help="[Hz]")
    parser.add_argument("--ground-truth", action="store_true", help="send HIL_STATE_QUATERNION")
    add_sensor_arguments(parser, default="typical")
    parser.add_argument(
        "--origin",
        type=float,
        nargs=3,
        default=DEFAULT_ORIGIN,
        metavar=("LAT", "LON", "ALT"),
        help="geodetic origin of the NED frame [deg deg m]",
    )
    parser.set_defaults(func=_run, defaults=_defaults(parser))


def add_rerun_argument(parser, default_name: str) -> None:
    parser.add_argument(
        "--rerun",
        nargs="+",
        default=None,
        metavar="save [PATH.rrd]",
        help=f"also write a rerun recording of the run (default OUT/{default_name}.rrd)",
    )


def rerun_path(args, default_name: str) -> Path | None:
    """The ``--rerun save [PATH]`` target, checked; None without the option."""
    if args.rerun is None:
        return None
    if args.rerun[0] != "save" or len(args.rerun) > 2:
        raise ConfigError(f"--rerun {' '.join(args.rerun)}: expected 'save [PATH.rrd]'")
    return Path(args.rerun[1]) if len(args.rerun) == 2 else args.out / f"{default_name}.rrd"


def write_rerun(record, path: Path | None, vehicle, name: str) -> None:
    """Write the recording of a finished run (in columns, after the run)."""
    if path is None:
        return
    from auvsim.physics.visual_geometry import body_geoms
    from telemetry.rerun.sink import save_recording

    save_recording(record, path, geoms=body_geoms(vehicle.model), name=name)
    print(f"  rerun recording      {path}")


def add_scenario_argument(parser, example: str) -> None:
    parser.add_argument(
        "--scenario",
        default=None,
        metavar="NAME_OR_TOML",
        help=f"HIL scenario file (shipped: {example}); flags given here win over its keys",
    )


def _defaults(parser) -> dict:
    return {a.dest: a.default for a in parser._actions if a.dest != "help"}


def scenario_from_args(args, command: str) -> str | None:
    """Apply ``--scenario`` to ``args``; returns its name (for the record)."""
    if args.scenario is None:
        return None
    scenario = load_bridged_scenario(args.scenario)
    apply_scenario(args, scenario, args.defaults, command)
    return scenario.name


def add_start_arguments(parser, depth_m: float = 0.0) -> None:
    """``--speed``, ``--depth``, ``--yaw``, ``--at-rest`` (a :class:`VehicleStart`)."""
    parser.add_argument("--speed", type=float, default=2.0, help="initial surge speed [m/s]")
    parser.add_argument(
        "--depth", type=float, default=depth_m, help=f"initial depth [m] (default {depth_m:g})"
    )
    parser.add_argument("--yaw", type=float, default=0.0, help="initial heading [deg]")
    parser.add_argument(
        "--at-rest", action="store_true", help="start still with zero thrust (ignores --speed)"
    )


def start_from_args(args) -> VehicleStart:
    return VehicleStart(
        position_ned_m=(0.0, 0.0, args.depth),
        yaw_rad=math.radians(args.yaw),
        speed_m_s=args.speed,
        at_rest=args.at_rest,
    )


def add_sensor_arguments(parser, default: str) -> None:
    parser.add_argument(
        "--sensor-noise",
        choices=sorted(sensors.PRESETS),
        default=default,
        help=f"sensor noise preset (default {default}; PX4 rejects noise-free baro and mag)",
    )
    parser.add_argument(
        "--noise",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one auvsim.physics.sensors.SensorNoise field of the preset (repeatable), "
        "e.g. --noise gyro_bias_sigma=0",
    )
    parser.add_argument("--seed", type=int, default=0, help="sensor noise seed")


def noise_from_args(args) -> sensors.SensorNoise:
    values = {"preset": args.sensor_noise}
    for item in args.noise:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--noise {item!r}: expected KEY=VALUE")
        try:
            values[key.strip()] = float(value)
        except ValueError:
            raise ConfigError(f"--noise {item!r}: {value!r} is not a number") from None
    try:
        return sensors.SensorNoise.from_mapping(values, "--noise")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def _run(args) -> int:
    scenario = scenario_from_args(args, "hil")
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise ConfigError(f"--rate = {args.rate!r}: expected a finite value > 0 Hz")
    vehicle = load_vehicle(args.model)
    period_s = 1.0 / args.rate
    timestep_s = period_s if period_s < vehicle.model.opt.timestep else None
    try:
        sim = Simulator(vehicle, control_period_s=period_s, timestep_s=timestep_s)
    except ConfigError as exc:
        raise ConfigError(f"--rate = {args.rate:g} Hz: {exc}") from None
    try:
        defaults = HilChannelMap()
        indices = args.channels or (defaults.rudder, defaults.stern, defaults.thrust)
        signs = args.signs or (defaults.rudder_sign, defaults.stern_sign, defaults.thrust_sign)
        channel_map = HilChannelMap(*indices, *signs)
    except ValueError as exc:
        raise ConfigError(f"--channels/--signs: {exc}") from None
    path = args.out / "hil.npz"
    rrd = rerun_path(args, "hil")
    timeout_s = args.timeout
    if timeout_s is None:
        timeout_s = 1.0 if args.realtime else 10.0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            bridge = HilBridge(
                args.autopilot,
                timeout_s=timeout_s,
                lockstep=not args.realtime,
                connect_timeout_s=args.connect_timeout,
                startup_timeout_s=args.startup_timeout,
                failsafe=args.failsafe,
                channel_map=channel_map,
                origin=tuple(args.origin),
                sensors=sensors.SensorSuite(
                    noise_from_args(args), sensors.wmm_field_ned_gauss(*args.origin), args.seed
                ),
                gps=args.gps,
                gps_rate_hz=args.gps_rate,
                send_ground_truth=args.ground_truth,
            )
        except (MavlinkUrlError, MavlinkBindError, ValueError) as exc:
            raise ConfigError(f"--autopilot/--timeout/--origin/--gps-rate: {exc}") from None
        print(f"hil: waiting for the autopilot on {bridge.url}", flush=True)
        speed = 1.0 if args.realtime else args.max_speed_factor
        try:
            record = run_hil(
                bridge,
                args.duration,
                sim=sim,
                start=start_from_args(args),
                max_speed_factor=speed,
                record_path=path,
                metadata={
                    "command": "hil",
                    "scenario": scenario,
                    "sensor_noise": args.sensor_noise,
                    "sensor_noise_overrides": list(args.noise),
                },
            )
        except (AutopilotNotHeardError, AutopilotSilentError) as exc:
            print(f"hil: error: {exc}; record saved to {path}")
            return 1
        except KeyboardInterrupt:
            print(f"hil: interrupted; record saved to {path}")
            return 130
    for warning in caught:
        print(f"hil: warning: {warning.message}")
    meta = record.metadata
    print(f"hil: {len(record)} samples over {record['t_s'][-1]:.1f} s simulated")
    print(f"  autopilot            {meta['autopilot']} ({meta['replies']} actuator messages)")
    print(
        f"  lockstep from        t = {meta['started_at_s']:.3f} s ({meta['startup_steps']} steps)"
    )
    print(f"  fail-safe steps      {meta['silent_steps']} of {meta['steps']}")
    if meta.get("lockstep_wall_s"):
        speed = meta["lockstep_sim_s"] / meta["lockstep_wall_s"]
        print(f"  lockstep speed       {speed:.2f} x real time")
    print(f"  HIL_GPS messages     {meta['gps_messages']}")
    print(f"  max |rudder|         {math.degrees(abs(record['rudder_rad']).max()):.2f} deg")
    print(f"  record               {path}")
    write_rerun(record, rrd, vehicle, scenario or "hil")
    return 0
