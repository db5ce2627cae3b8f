"""``auvsim vehicle [SCENARIO] --gcs URL``: the simulated INFANTE as a MAVLink vehicle.

It flies its own NHSF autopilot (:mod:`auvsim.runs.gcs_vehicle`) in real time (at most
``--speed-factor`` times real time when asked, ``max``: as fast as it computes) until
stopped with Ctrl-C or SIGTERM (exit status 130, 143: the convention of every command),
answering ground stations (:mod:`telemetry.gcs.vehicle_endpoint`), and saves
``OUT/vehicle.npz`` and ``OUT/vehicle.tlog``.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

from auvsim.cli.arguments import (
    add_link_impair_argument,
    add_model_argument,
    add_out_argument,
    add_speed_factor_argument,
    describe_speed,
    endpoint_option,
    finite_float,
    interrupt_status,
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
    add_link_impair_argument(parser, "the ground-station link")
    add_model_argument(parser)
    parser.set_defaults(func=_vehicle)


def _vehicle(args) -> int:
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.runs.compose import compose_vehicle
    from auvsim.runs.gcs_vehicle import mission_items_from_file
    from telemetry.gcs.vehicle_endpoint import signing_key_from_passphrase

    gcs = endpoint_option(args.gcs, GCS_FORMS, "--gcs")
    if not 0 < args.system_id < 256:
        raise ConfigError(f"--system-id {args.system_id}: expected 1..255")
    if args.depth is not None and args.depth < 0:
        raise ConfigError(f"--depth {args.depth}: expected a depth >= 0 m")
    if args.mission is not None and args.task:
        raise ConfigError("--mission and --task: give one, the vehicle flies one at a time")
    items = None
    if args.mission is not None:
        items = _mission_items(args.mission, mission_items_from_file)
    key = None
    if args.signing_passphrase is not None:
        key = signing_key_from_passphrase(args.signing_passphrase)
    factor = 1.0 if args.speed_factor is None else args.speed_factor
    composition = compose_vehicle(
        args.scenario, vehicle=load_vehicle(model_path(args)), depth_m=args.depth,
        system_id=args.system_id, armed=not args.disarmed, params=_params(args.param),
        params_field="--param", mission_items=items, mission_what=f"--mission {args.mission}",
        task=args.task, gcs_url=str(gcs),
        endpoint_options={"signing_key": key, "tlog_path": args.out / "vehicle.tlog",
                          "impairment": args.link_impair},
        speed_factor=pacing(factor), duration_s=args.duration,
    )  # fmt: skip
    endpoint = composition.source.endpoint
    stop = {"signal": None}

    def on_signal(signum, frame):
        stop["signal"] = signal.Signals(signum).name

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    record_path = args.out / "vehicle.npz"
    print(
        f"INFANTE on MAVLink {_where(gcs, endpoint.port)} (system {args.system_id}"
        f"{', signed' if key else ''}); {describe_speed(factor)}; Ctrl-C to stop",
        flush=True,
    )
    start = time.perf_counter()
    try:
        record = composition.run(
            should_stop=lambda: stop["signal"] is not None, record_path=record_path, resume=True
        )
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
    return 0 if stop["signal"] is None else interrupt_status(signal_name=stop["signal"])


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


def _params(assignments) -> list[tuple[str, float]]:
    """``--param NAME=VALUE`` each as ``(NAME, VALUE)``, or one ConfigError naming it."""
    out = []
    for text in assignments:
        name, sep, value = text.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not sep or number is None:
            raise ConfigError(f"--param {text!r}: expected NAME=VALUE with a number")
        out.append((name, number))
    return out
