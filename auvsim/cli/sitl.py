"""``auvsim sitl``: auvsim as the physics backend of ArduPilot SITL (JSON interface).

Start ``auvsim sitl``, then ArduSub SITL with ``--model JSON:127.0.0.1`` and the shipped
parameters (``telemetry/autopilots/ardusub/infante.parm``: SimpleROV-3 frame, demixed by
:class:`telemetry.autopilots.ardupilot_json.SubMixer`); ``--frame direct`` for Rover / Plane (SERVO1
rudder, SERVO2 stern plane, SERVO3 thrust). The loop is :mod:`auvsim.runs.sitl`.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

from auvsim.cli.hil import (
    _defaults,
    add_rerun_argument,
    add_scenario_argument,
    add_sensor_arguments,
    add_start_arguments,
    noise_from_args,
    rerun_path,
    scenario_from_args,
    start_from_args,
    write_rerun,
)
from auvsim.errors import ConfigError
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import DEFAULT_MODEL, load_vehicle
from auvsim.runs.sitl import SITL_CHANNELS, SITL_RATE_HZ, run_sitl
from telemetry.autopilots.ardupilot_json import (
    DEFAULT_BIND,
    DEFAULT_PORT,
    SITL_CHANNEL_MAP,
    DirectMap,
    JsonSitlEndpoint,
    PwmRange,
    SitlEndpointError,
    SubMixer,
)

__all__ = ["SITL_CHANNELS", "register", "run_sitl"]


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sitl", help="physics backend of ArduPilot SITL (ArduSub --model JSON)"
    )
    add_scenario_argument(parser, "ardusub_infante")
    add_rerun_argument(parser, "sitl")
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
    add_start_arguments(parser, depth_m=2.0)
    parser.add_argument(
        "--timestep",
        type=float,
        default=None,
        help=f"physics step [s] (default 1/{SITL_RATE_HZ}: one step per SITL frame)",
    )
    parser.add_argument(
        "--frame",
        choices=("simplerov3", "direct"),
        default="simplerov3",
        help="ArduSub SimpleROV-3 demixer (default) or one servo per actuator (Rover/Plane)",
    )
    parser.add_argument(
        "--signs",
        type=float,
        nargs=3,
        default=(-1.0, 1.0, 1.0),
        metavar=("RUDDER", "STERN", "THRUST"),
        help="simplerov3: signs of the demixed yaw, climb, forward (default -1 1 1)",
    )
    parser.add_argument(
        "--scales",
        type=float,
        nargs=3,
        default=(1.0, 1.0, 1.0),
        metavar=("RUDDER", "STERN", "THRUST"),
        help="simplerov3: scales of the demixed yaw, climb, forward (default 1 1 1)",
    )
    parser.add_argument(
        "--pwm-range",
        type=float,
        nargs=3,
        default=(1100.0, 1500.0, 1900.0),
        metavar=("MIN", "TRIM", "MAX"),
        help="simplerov3: motor PWM range [us] (ArduSub MOT_PWM_MIN/MAX, default 1100 1500 1900)",
    )
    parser.add_argument(
        "--max-speed-factor",
        type=float,
        default=None,
        metavar="K",
        help="at most K times real time (default: as fast as SITL asks)",
    )
    add_sensor_arguments(parser, default="off")
    parser.set_defaults(func=_run, defaults=_defaults(parser))


def last_episode(record):
    """The rows of the last SITL episode (a restart starts ``t_s`` again at 0; a recording
    needs non-decreasing time)."""
    episode = record["episode"]
    keep = episode == episode[-1]
    if keep.all():
        return record
    channels = {name: values[keep] for name, values in record.channels.items()}
    return type(record)(channels, {**record.metadata, "episode_recorded": float(episode[-1])})


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{name} = {value!r}: expected a finite value > 0 s")


def _run(args) -> int:
    scenario = scenario_from_args(args, "sitl")
    for name in ("duration", "timeout", "startup_timeout", "timestep"):
        _positive(f"--{name.replace('_', '-')}", getattr(args, name))
    vehicle = load_vehicle(args.model)
    timestep_s = args.timestep or 1.0 / SITL_RATE_HZ
    sim = Simulator(vehicle, timestep_s=timestep_s, control_period_s=timestep_s)
    try:
        if args.frame == "direct":
            mixer = DirectMap(SITL_CHANNEL_MAP)
        else:
            (rs, ss, ts), (rk, sk, tk) = args.signs, args.scales
            mixer = SubMixer(
                pwm=PwmRange(*args.pwm_range),
                rudder_sign=rs,
                stern_sign=ss,
                thrust_sign=ts,
                rudder_scale=rk,
                stern_scale=sk,
                thrust_scale=tk,
            )
    except ValueError as exc:
        raise ConfigError(f"--signs/--scales/--pwm-range: {exc}") from None
    try:
        endpoint = JsonSitlEndpoint(args.bind, args.port, timeout_s=args.timeout)
    except SitlEndpointError as exc:
        raise ConfigError(f"--bind/--port: {exc}") from None
    path = args.out / "sitl.npz"
    rrd = rerun_path(args, "sitl")
    host = args.bind if args.bind not in ("0.0.0.0", "") else "<this machine's IP>"
    print(
        f"sitl: listening on udp:{endpoint.address[0]}:{endpoint.port}; start e.g. "
        f"`ardusub --model JSON:{host} --defaults infante.parm` (see the README)",
        flush=True,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            record = run_sitl(
                endpoint,
                args.duration,
                sim=sim,
                start=start_from_args(args),
                mixer=mixer,
                sensor_noise=noise_from_args(args),
                seed=args.seed,
                startup_timeout_s=args.startup_timeout,
                max_speed_factor=args.max_speed_factor,
                record_path=path,
                metadata={"command": "sitl", "frame": args.frame, "scenario": scenario},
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
    print(f"  drained / lost       {meta['drained']} / {meta['lost_frames']}")
    print(f"  surface clamps       {meta['surface_clamps']}")
    print(f"  record               {path}")
    write_rerun(last_episode(record), rrd, vehicle, scenario or "sitl")
    return 0
