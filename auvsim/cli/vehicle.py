"""``auvsim vehicle [SCENARIO] --gcs URL``: the simulated INFANTE as a MAVLink vehicle.

It flies its own NHSF autopilot (:mod:`auvsim.runs.gcs_vehicle`) in real time (at most
``--speed-factor`` times real time when asked, ``max``: as fast as it computes) until
stopped with Ctrl-C or SIGTERM, answering ground stations (:mod:`telemetry.gcs.vehicle_endpoint`),
and saves ``OUT/vehicle.npz`` and ``OUT/vehicle.tlog``.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

from auvsim.cli.arguments import (
    add_model_argument,
    add_out_argument,
    add_speed_factor_argument,
    describe_speed,
    endpoint_option,
    finite_float,
    model_path,
    pacing,
    positive_float,
)
from auvsim.errors import ConfigError
from telemetry.mavlink.transport import DEFAULT_GCS_URL as DEFAULT_GCS

#: URL forms of ``--gcs`` (telemetry.gcs.vehicle_endpoint.VehicleEndpoint).
GCS_FORMS = {
    "udpout": "send to a ground station listening there",
    "udpin": "listen for any number of ground stations",
    "tcpin": "TCP server",
}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "vehicle",
        help="the simulated INFANTE as a MAVLink vehicle for ground stations (QGC, MAVProxy)",
        description="Fly the INFANTE with its NHSF autopilot in real time (or --speed-factor "
        "times real time), commanded over "
        "MAVLink (heading, depth, speed, missions, parameters), until Ctrl-C / SIGTERM; the "
        "record and a .tlog of the link are written to --out. The scenario gives the speed, "
        "the NHSF design and the start position.",
    )
    parser.add_argument(
        "scenario",
        nargs="?",
        default="steering",
        metavar="SCENARIO",
        help="scenario name or TOML path",
    )
    parser.add_argument(
        "--gcs",
        metavar="URL",
        default=DEFAULT_GCS,
        help="the ground station: "
        + ", ".join(f"{s}:HOST:PORT ({m})" for s, m in GCS_FORMS.items())
        + f" (default: {DEFAULT_GCS}, where QGroundControl listens)",
    )
    add_speed_factor_argument(parser, "1, real time")
    add_out_argument(parser)
    parser.add_argument(
        "--duration", type=positive_float, help="stop after this simulated time [s]"
    )
    parser.add_argument(
        "--depth", type=finite_float, help="start depth [m] (default: the scenario's)"
    )
    parser.add_argument(
        "--mission",
        type=Path,
        metavar="FILE",
        help="fly this QGroundControl .plan or QGC WPL 110 file at start",
    )
    parser.add_argument(
        "--task",
        action="store_true",
        help="fly the scenario's yaw schedule or path until a ground station takes over "
        "(default: hold the start heading and depth)",
    )
    parser.add_argument(
        "--signing-passphrase",
        metavar="TEXT",
        help="MAVLink 2 signing: key = SHA-256(TEXT), as MAVProxy's 'signing setup TEXT'",
    )
    parser.add_argument(
        "--disarmed", action="store_true", help="start disarmed at rest (default: armed, cruising)"
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a vehicle parameter at start, as PARAM_SET would (repeatable; e.g. "
        "FENCE_ENABLE=1, FS_GCS_ACTION=2, BATT_CAPACITY_WH=500)",
    )
    parser.add_argument("--system-id", type=int, default=1, help="MAVLink system id (1..255)")
    add_model_argument(parser)
    parser.set_defaults(func=_vehicle)


def _start(args):
    """(speed, design kwargs, start position, start yaw, metadata) from the scenario."""
    from auvsim.scenarios.scenario import load_scenario

    sc = load_scenario(args.scenario)
    position = [float(v) for v in sc.start.position_ned_m]
    yaw = sc.start_yaw_rad
    if yaw is None:
        yaw = float(sc.path.point(sc.s0).psi_r_rad) if sc.follows_path else 0.0
    if args.depth is not None:
        if args.depth < 0:
            raise ConfigError(f"--depth {args.depth}: expected a depth >= 0 m")
        position[2] = float(args.depth)
    c = sc.controller
    design = dict(order=c.order, wsu=c.wsu, gamma=c.gamma, fin_limit_rad=c.fin_limit_rad)
    meta = {"scenario": sc.name, "source": sc.source, "scenario_controller": c.kind}
    return sc, design, position, yaw, meta


def _task(scenario):
    """The scenario's guidance: its path (Serret-Frenet) or its yaw schedule."""
    from auvsim.runs.guidance import PathGuidance, YawSchedule

    if scenario.follows_path:
        return PathGuidance(scenario.path, scenario.guidance.lookahead_m, scenario.s0,
                            integral_gain=scenario.guidance.integral_gain)  # fmt: skip
    return YawSchedule(scenario.reference.desired_yaw_rad)


def _vehicle(args) -> int:
    from auvsim.physics.simulator import Simulator
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.runs.gcs_vehicle import (
        SimulatedVehicle,
        mission_items_from_file,
        run_vehicle,
        vehicle_endpoint,
    )
    from telemetry.gcs.vehicle_endpoint import signing_key_from_passphrase

    gcs = endpoint_option(args.gcs, GCS_FORMS, "--gcs")
    if not 0 < args.system_id < 256:
        raise ConfigError(f"--system-id {args.system_id}: expected 1..255")
    scenario, design, position, yaw, meta = _start(args)
    run = scenario.run
    sim = Simulator(
        load_vehicle(model_path(args)),
        timestep_s=run.timestep_s,
        control_period_s=run.control_period_s,
    )
    vehicle = SimulatedVehicle(
        sim, speed_m_s=run.speed_m_s, start_position_ned_m=position, start_yaw_rad=yaw,
        system_id=args.system_id, armed=not args.disarmed, **design,
    )  # fmt: skip
    _set_params(vehicle, args.param)
    if args.mission is not None and args.task:
        raise ConfigError("--mission and --task: give one, the vehicle flies one at a time")
    if args.mission is not None:
        vehicle.fly_mission(
            _mission_items(args.mission, mission_items_from_file), f"--mission {args.mission}"
        )
    if args.task:
        vehicle.fly_task(_task(scenario))
    key = None
    if args.signing_passphrase is not None:
        key = signing_key_from_passphrase(args.signing_passphrase)
    endpoint = vehicle_endpoint(
        vehicle, str(gcs), signing_key=key, tlog_path=args.out / "vehicle.tlog"
    )
    stop = {"signal": None}

    def on_signal(signum, frame):
        stop["signal"] = signal.Signals(signum).name

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    record_path = args.out / "vehicle.npz"
    factor = 1.0 if args.speed_factor is None else args.speed_factor
    print(
        f"INFANTE on MAVLink {_where(gcs, endpoint.port)} (system {args.system_id}"
        f"{', signed' if key else ''}); {describe_speed(factor)}; Ctrl-C to stop",
        flush=True,
    )
    start = time.perf_counter()
    try:
        with endpoint:
            record = run_vehicle(
                vehicle, endpoint, speed_factor=pacing(factor), duration_s=args.duration,
                should_stop=lambda: stop["signal"] is not None, record_path=record_path,
                metadata=meta,
            )  # fmt: skip
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    wall_s = time.perf_counter() - start
    link = record.metadata.get("link", {})
    t_end = float(record["t_s"][-1]) if len(record) else 0.0
    why = stop["signal"] or record.metadata.get("stopped")
    print(f"stopped ({why}) after {t_end:.1f} s simulated in {wall_s:.1f} s")
    print(
        f"  link: {link.get('frames_received', 0)} frames received, {link.get('bad_frames', 0)} "
        f"bad, {link.get('signature_rejects', 0)} signature rejects, "
        f"{link.get('commands', 0)} commands"
    )
    print(f"  record {record_path}\n  tlog   {args.out / 'vehicle.tlog'}", flush=True)
    return 0


def _where(gcs, local_port: int) -> str:
    """What the banner says: where the vehicle sends (udpout) or listens (the bound port,
    which port 0 leaves to the system)."""
    if gcs.scheme == "udpout":
        return f"{gcs} (sending to the ground station there)"
    return f"{gcs.scheme}:{gcs.host}:{local_port} (listening)"


def _mission_items(path: Path, read):
    """The items of the ``--mission`` file, or one ConfigError naming it."""
    expected = "expected a QGroundControl .plan or a QGC WPL 110 file"
    if not path.is_file():
        what = "a directory" if path.is_dir() else "no such file"
        raise ConfigError(f"--mission {path}: {what}; {expected}")
    try:
        return read(path)
    except ValueError as exc:  # telemetry's MissionFileError names the file and the item
        raise ConfigError(f"--mission: {exc}; {expected}") from None
    except OSError as exc:
        raise ConfigError(f"--mission {path}: cannot read it ({exc.strerror})") from None


def _set_params(vehicle, assignments) -> None:
    """``--param NAME=VALUE`` each, or one ConfigError naming the option and the range."""
    for text in assignments:
        name, sep, value = text.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not sep or number is None:
            raise ConfigError(f"--param {text!r}: expected NAME=VALUE with a number")
        spec = vehicle.params.specs.get(name)
        if spec is None:
            known = ", ".join(vehicle.params.names)
            raise ConfigError(f"--param {name}: unknown parameter; expected one of {known}")
        problem = vehicle.params.set(name, number)
        if problem is not None:
            raise ConfigError(
                f"--param {name}={value}: {problem} (range {spec.minimum:g}..{spec.maximum:g})"
            )
