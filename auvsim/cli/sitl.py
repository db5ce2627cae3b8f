"""``auvsim sitl [SCENARIO]``: auvsim as the physics backend of ArduPilot SITL (JSON
interface).

Start ``auvsim sitl``, then ArduSub SITL with ``--model JSON:127.0.0.1`` and the shipped
parameters (``telemetry/autopilots/ardusub/infante.parm``: SimpleROV-3 frame, demixed by
:class:`telemetry.autopilots.ardupilot_json.SubMixer`); ``--frame direct`` for Rover / Plane (SERVO1
rudder, SERVO2 stern plane, SERVO3 thrust). The loop is :mod:`auvsim.runs.sitl`. Exit
status 0 when SITL was served, 1 when it never sent a packet (the record is saved either
way), 130 on Ctrl-C, 143 on SIGTERM.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

from auvsim.cli import arguments as cli
from auvsim.runs.sitl import SITL_RATE_HZ
from auvsim.scenarios.bridged import (
    FRAMES,
    AutopilotSettings,
    BridgedScenario,
    ChannelSettings,
    NavigationSettings,
    SensorSettings,
    StartSettings,
)

#: What ``auvsim sitl`` uses where neither the scenario file nor a flag sets a value.
DEFAULTS = BridgedScenario(
    "sitl",
    "ardusub",
    AutopilotSettings(url="udpin:127.0.0.1:9002", speed_factor=math.inf, timeout_s=5.0),
    StartSettings(depth_m=2.0, yaw_deg=0.0, speed_m_s=2.0, at_rest=False),
    SensorSettings(preset="off", seed=0),
    ChannelSettings(
        signs=(-1.0, 1.0, 1.0),
        scales=(1.0, 1.0, 1.0),
        pwm_range_us=(1100.0, 1500.0, 1900.0),
        frame="simplerov5",
    ),
    navigation=NavigationSettings(dvl="off", usbl="off", url="tcp:127.0.0.1:5762"),
)
AUTOPILOT_FORMS = {"udpin": "listen there for SITL's servo packets"}


def register(subparsers) -> None:
    d = DEFAULTS
    parser = cli.add_bridged_parser(
        subparsers,
        d,
        "physics backend of ArduPilot SITL (ArduSub --model JSON)",
        example="ardusub_infante",
        autopilot="where SITL sends to: udpin:HOST:PORT, 0.0.0.0 for every interface, port 0 "
        f"for any free port (default: {d.autopilot.url}, ArduSub's --sim-port-out)",
        duration="simulated time [s] of an episode (default: until SITL stops)",
        speed="max: as fast as SITL asks",
        link="the JSON link to ArduPilot SITL",
    )
    parser.add_argument(
        "--timeout",
        type=cli.positive_float,
        help=f"SITL silence that ends the run [s] (default: {d.autopilot.timeout_s:g})",
    )
    parser.add_argument(
        "--startup-timeout",
        type=cli.positive_float,
        default=120.0,
        help="wait for SITL's first packet [s]",
    )
    parser.add_argument(
        "--adopt-running-sitl",
        action="store_true",
        help="also serve a SITL that is already flying with another physics backend (its "
        "first packet past frame 100); default: only one started for this run",
    )
    parser.add_argument(
        "--timestep",
        type=cli.positive_float,
        help=f"physics step [s] (default: 1/{SITL_RATE_HZ}, one step per SITL frame)",
    )
    parser.add_argument(
        "--frame",
        choices=FRAMES,
        help="ArduSub's SimpleROV-5 (lateral: way on) or SimpleROV-3 demixer, or one servo per "
        "actuator for Rover/Plane "
        f"(default: {d.channels.frame})",
    )
    cli.add_channel_triple(
        parser,
        "--signs",
        cli.finite_float,
        "simplerov5/3: signs of the demixed yaw, climb, forward (default: -1 1 1)",
    )
    cli.add_channel_triple(
        parser,
        "--scales",
        cli.positive_float,
        "simplerov5/3: scales of the demixed yaw, climb, forward (default: 1 1 1)",
    )
    cli.add_channel_triple(
        parser,
        "--pwm-range",
        cli.positive_float,
        "simplerov5/3: motor PWM range [us], ArduSub's MOT_PWM_MIN/MAX (default: 1100 1500 1900)",
        metavar=("MIN", "TRIM", "MAX"),
    )
    cli.add_sensor_arguments(parser, d.sensors, "SITL adds its own noise")
    cli.add_navigation_arguments(parser, link=True)
    cli.add_profile_argument(parser)
    parser.set_defaults(func=_run)


def _flags(args) -> BridgedScenario:
    """The settings given on the command line (None where a flag is absent)."""
    channels = ChannelSettings(
        signs=cli.triple(args.signs),
        scales=cli.triple(args.scales),
        pwm_range_us=cli.triple(args.pwm_range),
        frame=args.frame,
    )
    return cli.bridged_flags(args, "sitl", "ardusub", channels)


def last_episode(record):
    """The rows of the last SITL episode (a restart starts ``t_s`` again at 0; a recording
    needs non-decreasing time)."""
    episode = record["episode"]
    keep = episode == episode[-1]
    if keep.all():
        return record
    channels = {name: values[keep] for name, values in record.channels.items()}
    return type(record)(channels, {**record.metadata, "episode_recorded": float(episode[-1])})


def _run(args) -> int:
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.runs.compose import compose_sitl

    settings = cli.bridged_settings(args, DEFAULTS, _flags(args), "sitl")
    a = settings.autopilot
    autopilot = cli.autopilot_endpoint(args, settings, AUTOPILOT_FORMS)
    settings = dataclasses.replace(
        settings, autopilot=dataclasses.replace(settings.autopilot, url=str(autopilot))
    )
    vehicle = load_vehicle(cli.model_path(args))
    rrd = cli.rerun_save_path(args, "sitl")
    composition = compose_sitl(
        settings, vehicle=vehicle, timestep_s=args.timestep,
        startup_timeout_s=args.startup_timeout, speed_factor=cli.pacing(a.speed_factor),
        metadata={"scenario": args.scenario and settings.name},
        autopilot_field=cli.autopilot_field(args, settings),
        adopt_running_sitl=args.adopt_running_sitl,
        link_impairment=args.link_impair,
    )  # fmt: skip
    sim, endpoint = composition.sim, composition.source.endpoint
    path = args.out / "sitl.npz"
    host = autopilot.host if autopilot.host not in ("0.0.0.0", "") else "<this machine's IP>"
    print(
        f"sitl: listening on udp:{endpoint.address[0]}:{endpoint.port} "
        f"({cli.describe_speed(a.speed_factor)}); start e.g. "
        f"`ardusub --model JSON:{host} --defaults infante.parm` (see docs/ardusub.md)",
        flush=True,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            record = composition.run(record_path=path)
        except KeyboardInterrupt as exc:
            print(f"sitl: {cli.interrupted_how(exc)}; record saved to {path}")
            return cli.interrupt_status(exc)
    for warning in caught:
        print(f"sitl: warning: {warning.message}")
    meta = record.metadata
    if meta["sitl_address"] is None:
        print(
            f"sitl: error: no SITL packet on udp:{endpoint.address[0]}:{endpoint.port} within "
            f"--startup-timeout {args.startup_timeout:g} s (start ArduPilot SITL with "
            f"--model JSON:{host}: see docs/ardusub.md){_ignored(meta)}; "
            f"record saved to {path}"
        )
        return cli.EXIT_AUTOPILOT_ABSENT
    print(f"sitl: {meta['frames']} frames, {len(record)} samples, ended by {meta['end']}")
    print(f"  SITL                 {meta['sitl_address']} at {meta['frame_rate_hz']} Hz")
    print(f"  physics per frame    {meta['steps_per_frame']} x {sim.timestep_s * 1000:g} ms")
    print(f"  duplicates / resets  {meta['duplicates']} / {meta['resets']}")
    print(f"  drained / lost       {meta['drained']} / {meta['lost_frames']}")
    print(f"  ignored bad/foreign  {meta['bad_packets']} / {meta['foreign_packets']}")
    print(f"  surface breaches     {meta['surface_breaches']}")
    if meta.get("navigation"):
        nav = meta["navigation"]
        print(
            f"  navigation           {nav['url']}: {nav['vision_position_delta']} "
            f"VISION_POSITION_DELTA, {nav['gps_input']} GPS_INPUT ({nav['usbl_fixes']} USBL fixes)"
        )
    if args.profile:
        cli.print_profile(meta.get("profile"))
    print(f"  record               {path}")
    if rrd is not None:
        cli.write_rerun_recording(last_episode(record), rrd, vehicle, settings.name, path)
        print(f"  rerun recording      {rrd}")
    return 0


def _ignored(meta) -> str:
    """What the endpoint refused, for the no-SITL error (nothing when it refused nothing)."""
    bad, foreign = meta["bad_packets"], meta["foreign_packets"]
    text = ""
    if bad:
        text += f"; {bad} UDP packet(s) ignored as no ArduPilot servo packet (another program?)"
    if foreign:
        text += (f"; {foreign} servo packet(s) ignored from a SITL already flying with another "
                 "physics backend (--adopt-running-sitl serves it)")  # fmt: skip
    return text
