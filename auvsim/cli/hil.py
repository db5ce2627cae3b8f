"""``auvsim hil [SCENARIO]``: PX4 (SITL or a HITL board) flies the simulated vehicle over
MAVLink.

auvsim listens on TCP 127.0.0.1:4560 (PX4 SITL's ``simulator_mavlink`` connects there),
sends sensors holding the initial command until PX4's first actuator message, then runs
lockstep (:mod:`auvsim.runs.hil`, :class:`telemetry.autopilots.px4_hil.HilBridge`). Exit
status 0 when the run completes, 1 when the autopilot never connects or never sends an
actuator message (the record is saved either way), 130 on Ctrl-C, 143 on SIGTERM.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

from auvsim.cli import arguments as cli
from auvsim.errors import ConfigError
from auvsim.scenarios.bridged import (
    GPS_MODES,
    AutopilotSettings,
    BridgedScenario,
    ChannelSettings,
    GpsSettings,
    NavigationSettings,
    SensorSettings,
    StartSettings,
)
from telemetry.autopilots.px4_hil import DEFAULT_GPS_RATE_HZ, FAILSAFES
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
from telemetry.mavlink.transport import DEFAULT_PX4_SIMULATOR_URL as DEFAULT_URL

#: What ``auvsim hil`` uses where neither the scenario file nor a flag sets a value.
DEFAULTS = BridgedScenario(
    "hil",
    "px4",
    AutopilotSettings(url=DEFAULT_URL, duration_s=60.0, speed_factor=math.inf, rate_hz=250.0),
    StartSettings(depth_m=0.0, yaw_deg=0.0, speed_m_s=2.0, at_rest=False),
    SensorSettings(preset="typical", seed=0),
    ChannelSettings(outputs=(2, 1, 3), signs=(-1.0, 1.0, 1.0)),
    GpsSettings(mode="surface", rate_hz=DEFAULT_GPS_RATE_HZ),
    NavigationSettings(dvl="off", usbl="off"),
)
#: Lockstep waits this long for each reply [s]; a board (--hitl) this long of silence.
TIMEOUT_LOCKSTEP_S, TIMEOUT_HITL_S = 10.0, 1.0
AUTOPILOT_FORMS = {
    "tcpin": "PX4 SITL connects here",
    "udpout": "PX4 started with simulator_mavlink -u PORT",
    "tcp": "a board behind a serial-TCP bridge",
    "udpin": "a board behind mavlink-routerd",
}


def register(subparsers) -> None:
    d = DEFAULTS
    parser = cli.add_bridged_parser(
        subparsers,
        d,
        "hardware in the loop: PX4 (SITL or a board) steers the simulated vehicle",
        example="px4_infante",
        autopilot="where PX4 is: "
        + ", ".join(f"{s}:HOST:PORT ({m})" for s, m in AUTOPILOT_FORMS.items())
        + f" (default: {d.autopilot.url})",
        duration=f"simulated time [s] (default: {d.autopilot.duration_s:g})",
        speed="max: lockstep as fast as PX4 answers",
        link="the HIL link to PX4",
    )
    parser.add_argument(
        "--hitl",
        action="store_true",
        help="a real board (PX4 HITL): no lockstep, never wait for replies, run in real time",
    )
    parser.add_argument(
        "--rate",
        type=cli.positive_float,
        help=f"HIL_SENSOR rate = control rate [Hz] (default: {d.autopilot.rate_hz:g})",
    )
    parser.add_argument(
        "--timeout",
        type=cli.positive_float,
        help="autopilot silence before the fail-safe [s]; lockstep waits this long for each "
        "reply, so a paused autopilot pauses the simulation (default: "
        f"{TIMEOUT_LOCKSTEP_S:g}; with --hitl {TIMEOUT_HITL_S:g})",
    )
    parser.add_argument(
        "--depth-hold",
        type=cli.finite_float,
        metavar="M",
        help="the split for a PX4 build that cannot hold depth on the fins: PX4 steers and "
        "drives the propeller, auvsim's NHSF diving law holds M metres on the stern plane",
    )
    parser.add_argument(
        "--connect-timeout",
        type=cli.positive_float,
        default=60.0,
        help="wait for PX4 to connect [s]",
    )
    parser.add_argument(
        "--startup-timeout",
        type=cli.positive_float,
        default=60.0,
        help="wait after connecting for the first actuator message [s]",
    )
    parser.add_argument(
        "--failsafe",
        choices=FAILSAFES,
        default="zero",
        help="command when the autopilot falls silent: zero fins and thrust, or hold the last",
    )
    cli.add_channel_triple(
        parser, "--channels", int, "0-based output indices (default: 2 1 3, the shipped airframe)"
    )
    cli.add_channel_triple(
        parser,
        "--signs",
        cli.finite_float,
        "per-channel signs (default: -1 1 1, positive output = nose to starboard)",
    )
    parser.add_argument(
        "--gps",
        choices=GPS_MODES,
        help=f"when HIL_GPS is sent (default: {d.gps.mode}: at the surface only)",
    )
    parser.add_argument(
        "--gps-rate",
        type=cli.positive_float,
        help=f"HIL_GPS rate [Hz] (default: {d.gps.rate_hz:g})",
    )
    parser.add_argument(
        "--ground-truth", action="store_true", help="send HIL_STATE_QUATERNION from the start"
    )
    cli.add_sensor_arguments(parser, d.sensors, "PX4 rejects noise-free baro and mag")
    cli.add_navigation_arguments(parser)
    parser.add_argument(
        "--origin",
        type=cli.finite_float,
        nargs=3,
        default=DEFAULT_ORIGIN,
        metavar=("LAT", "LON", "ALT"),
        help="geodetic origin of the NED frame [deg deg m] (default: "
        + " ".join(f"{v:g}" for v in DEFAULT_ORIGIN)
        + ")",
    )
    cli.add_profile_argument(parser)
    parser.set_defaults(func=_run)


def _flags(args) -> BridgedScenario:
    """The settings given on the command line (None where a flag is absent)."""
    channels = ChannelSettings(outputs=cli.triple(args.channels), signs=cli.triple(args.signs))
    return cli.bridged_flags(args, "hil", "px4", channels, GpsSettings(args.gps, args.gps_rate))


def _check_origin(origin) -> tuple[float, float, float]:
    lat, lon, alt = origin
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise ConfigError(
            f"--origin {lat:g} {lon:g} {alt:g}: expected latitude -90..90 and longitude "
            "-180..180 [deg]"
        )
    return (lat, lon, alt)


def _run(args) -> int:
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.runs.compose import compose_hil
    from telemetry.autopilots.px4_hil import AutopilotNotHeardError, AutopilotSilentError

    settings = cli.bridged_settings(args, DEFAULTS, _flags(args), "hil")
    autopilot = cli.autopilot_endpoint(args, settings, AUTOPILOT_FORMS)
    speed = settings.autopilot.speed_factor
    if args.hitl:
        if args.speed_factor not in (None, 1.0):
            raise ConfigError(
                f"--speed-factor {args.speed_factor:g} with --hitl: a board runs in real time"
            )
        speed = 1.0
    timeout_s = settings.autopilot.timeout_s
    if timeout_s is None:
        timeout_s = TIMEOUT_HITL_S if args.hitl else TIMEOUT_LOCKSTEP_S
    settings = dataclasses.replace(
        settings,
        autopilot=dataclasses.replace(settings.autopilot, url=str(autopilot), timeout_s=timeout_s),
    )
    vehicle = load_vehicle(cli.model_path(args))
    path = args.out / "hil.npz"
    rrd = cli.rerun_save_path(args, "hil")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        composition = compose_hil(
            settings, vehicle=vehicle, hitl=args.hitl, connect_timeout_s=args.connect_timeout,
            startup_timeout_s=args.startup_timeout, failsafe=args.failsafe,
            origin=_check_origin(args.origin), ground_truth=args.ground_truth,
            depth_hold_m=args.depth_hold, speed_factor=cli.pacing(speed),
            metadata={"scenario": args.scenario and settings.name},
            link_impairment=args.link_impair,
        autopilot_field=cli.autopilot_field(args, settings),
        )  # fmt: skip
        depth_hold = composition.source.depth_hold
        print(
            f"hil: waiting for the autopilot on {composition.source.bridge.url} "
            f"({cli.describe_speed(speed)})",
            flush=True,
        )
        try:
            record = composition.run(record_path=path)
        except (AutopilotNotHeardError, AutopilotSilentError) as exc:
            print(f"hil: error: {exc}; record saved to {path}")
            return cli.EXIT_AUTOPILOT_ABSENT
        except KeyboardInterrupt as exc:
            print(f"hil: {cli.interrupted_how(exc)}; record saved to {path}")
            return cli.interrupt_status(exc)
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
        ratio = meta["lockstep_sim_s"] / meta["lockstep_wall_s"]
        print(f"  lockstep speed       {ratio:.2f} x real time")
    print(f"  HIL_GPS messages     {meta['gps_messages']} (+ {meta['usbl_messages']} USBL fixes)")
    print(f"  ODOMETRY (DVL)       {meta['odometry_messages']}")
    print(f"  max |rudder|         {math.degrees(abs(record['rudder_rad']).max()):.2f} deg")
    if depth_hold is not None:
        print(f"  depth hold           {depth_hold.depth_m:g} m by auvsim's NHSF diving law")
    if args.profile:
        cli.print_profile(meta.get("profile"))
    print(f"  record               {path}")
    if rrd is not None:
        cli.write_rerun_recording(record, rrd, vehicle, settings.name, path)
        print(f"  rerun recording      {rrd}")
    return 0
