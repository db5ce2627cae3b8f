"""``auvsim run SCENARIO``: one scenario headless, its record saved, a short summary printed."""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from contextlib import ExitStack
from pathlib import Path

from auvsim.cli.arguments import (
    add_model_argument,
    add_out_argument,
    add_speed_factor_argument,
    check_writable_file,
    describe_speed,
    endpoint_option,
    interrupt_status,
    interrupted_how,
    model_path,
    positive_float,
    write_rerun_recording,
)
from auvsim.errors import AuvsimError, ConfigError

# The experiment machinery (sympy, scipy, matplotlib) is imported when the command runs, so
# that `auvsim --help` and the other commands start fast.

RERUN_MODES = ("save", "spawn", "serve", "connect")


#: URL forms of ``--gcs`` (telemetry.gcs.stream.MavlinkSink).
GCS_FORMS = {
    "udpout": "send to a ground station listening there",
    "udpin": "listen for one",
    "tcp": "connect to one",
    "tcpin": "TCP server",
}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run one scenario headless and record it",
        description="Run a shipped scenario (see --list) or a TOML file; the record (NPZ) is "
        "written to --out even if the run diverges or is interrupted (Ctrl-C: exit 130, SIGTERM: "
        "143).",
    )
    parser.add_argument(
        "scenario", nargs="?", metavar="SCENARIO", help="scenario name or path to a TOML file"
    )
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios")
    parser.add_argument(
        "--seed",
        type=int,
        help="seed of the scenario's noise: process disturbance and yaw measurement noise "
        "(default: the scenario's [run] seed)",
    )
    parser.add_argument(
        "--duration",
        type=positive_float,
        help="simulated time [s] (default: the scenario's [run] duration_s)",
    )
    add_out_argument(parser)
    add_model_argument(parser)
    parser.add_argument(
        "--controller",
        metavar="MODULE:FUNCTION",
        help="your own law: factory(params, scenario) -> Controller, imported from an "
        "importable module (see controllers.base); overrides [controller] kind",
    )
    parser.add_argument(
        "--rerun",
        nargs="+",
        metavar=("MODE", "TARGET"),
        help="also send the run to rerun: 'save [PATH.rrd]' (PATH default: OUT/NAME.rrd), "
        "'spawn' (native viewer), 'serve' (web viewer on 127.0.0.1), 'connect URL'",
    )
    parser.add_argument(
        "--rerun-rate",
        type=positive_float,
        default=10.0,
        help="live rerun rows per simulated second",
    )
    parser.add_argument(
        "--rerun-bind",
        default="127.0.0.1",
        help="address the spawned/served viewer listens on (127.0.0.1: this machine only)",
    )
    parser.add_argument(
        "--gcs",
        metavar="URL",
        help="stream telemetry over MAVLink to a ground station, e.g. udpout:127.0.0.1:14550 "
        "(where QGroundControl listens)",
    )
    add_speed_factor_argument(parser, "max; 1 with --gcs, so that a ground station follows")
    parser.set_defaults(func=_run)


def _rerun_option(args) -> tuple[str | None, str | None]:
    """``(mode, target)`` of the ``--rerun`` option, checked; ``(None, None)`` without it."""
    if not args.rerun:
        return None, None
    mode, *rest = args.rerun
    if mode not in RERUN_MODES or len(rest) > 1 or (mode in ("spawn", "serve") and rest):
        raise ConfigError(
            f"--rerun {' '.join(args.rerun)}: expected 'save [PATH.rrd]', 'spawn', 'serve' "
            "or 'connect URL'"
        )
    if mode == "connect" and not rest:
        raise ConfigError("--rerun connect: expected a URL, e.g. rerun+http://127.0.0.1:9876/proxy")
    if mode == "connect":
        from telemetry.rerun.viewer import parse_grpc_url

        try:
            parse_grpc_url(rest[0])
        except ValueError as exc:
            raise ConfigError(f"--rerun {exc}") from None
    return mode, (rest[0] if rest else None)


def _live_sink(args, mode: str, target, name: str, vehicle, ocean=None):
    """A RerunSink streaming the run as it goes (spawn, serve, connect)."""
    from auvsim.physics.visual_geometry import body_geoms
    from telemetry.rerun.sink import RerunSink

    return RerunSink(
        mode, target, geoms=body_geoms(vehicle.model), rate_hz=args.rerun_rate,
        recording_id=name, bind=args.rerun_bind, ocean=ocean,
    )  # fmt: skip


def _ocean_drawing(scenario, vehicle):
    """The sink's ``ocean=`` for a scenario's ``[ocean]`` (None without one)."""
    from auvsim.physics.ocean import Ocean, ocean_drawing

    if scenario.ocean is None:
        return None
    # the drawing needs the water and the floor, not the hull that the free surface needs
    water = dataclasses.replace(scenario.ocean, free_surface=False)
    return ocean_drawing(Ocean(water, vehicle.params.gravity_m_s2))


def _run(args) -> int:
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.runs.compose import run_scenario
    from auvsim.runs.controller_factory import with_controller_factory
    from auvsim.scenarios.scenario import list_scenarios, load_scenario, with_duration

    if args.list:
        from auvsim.scenarios.catalogue import catalogue, format_catalogue

        print(format_catalogue(catalogue()))
        return 0
    if not args.scenario:
        names = ", ".join(list_scenarios())
        raise ConfigError(f"run: expected a scenario name ({names}) or a TOML path")
    gcs = None if args.gcs is None else endpoint_option(args.gcs, GCS_FORMS, "--gcs")
    scenario = load_scenario(args.scenario)
    scenario = with_duration(scenario, args.duration)
    scenario = with_controller_factory(scenario, args.controller, "--controller")
    mode, target = _rerun_option(args)
    rrd_path = None
    if mode == "save":
        rrd_path = args.out / f"{scenario.name}.rrd"
        if target is not None:
            rrd_path = check_writable_file(Path(target), "--rerun save")
    vehicle = load_vehicle(model_path(args))
    path = args.out / f"{scenario.name}.npz"
    factor = args.speed_factor
    if factor is None:
        factor = 1.0 if gcs else math.inf  # a ground station follows in real time
    start = time.perf_counter()
    with ExitStack() as stack:
        sink = None
        if mode not in (None, "save"):
            sink = stack.enter_context(
                _live_sink(
                    args, mode, target, scenario.name, vehicle, _ocean_drawing(scenario, vehicle)
                )
            )
        observers = [sink.log_row] if sink is not None else []
        if gcs:
            observers.append(stack.enter_context(_gcs_sink(str(gcs), vehicle)).log_row)
        if not math.isinf(factor):
            from auvsim.runs import pacing

            observers.append(pacing.Pacer(factor))
            banner = (
                f"{scenario.name}: running {scenario.run.duration_s:g} s simulated at "
                f"{describe_speed(factor)}; Ctrl-C stops it and keeps the record"
            )
            observers.insert(0, _OnFirstRow(lambda: print(banner, flush=True)))
        record = None
        try:
            record = run_scenario(
                scenario, seed=args.seed, vehicle=vehicle, record_path=path, observers=observers
            )
        except KeyboardInterrupt as exc:
            record = getattr(exc, "record", None)
            how = interrupted_how(exc)
            if record is None:
                print(f"auvsim run: {how} before the run started; nothing saved", file=sys.stderr)
            else:
                t_s = record["t_s"][-1] if len(record) else 0.0
                print(
                    f"auvsim run: {how} at t = {t_s:.1f} s of {scenario.run.duration_s:g} "
                    f"s; the partial record is saved at {path}",
                    file=sys.stderr,
                )
                _write_recording(record, rrd_path, vehicle, scenario, path)
            return interrupt_status(exc)
        except AuvsimError as exc:
            record = getattr(exc, "record", None)
            if record is not None:  # a diverged run still leaves its recording
                _write_recording(record, rrd_path, vehicle, scenario, path)
            raise
        _write_recording(record, rrd_path, vehicle, scenario, path)
        wall_s = time.perf_counter() - start
        _summary(scenario.name, record, path, wall_s)
        if rrd_path is not None:
            print(f"  rerun recording      {rrd_path}")
        if sink is not None and sink.mode == "serve" and sink.enabled:
            print(f"  rerun web viewer     {sink.viewer_url}  (serving; Ctrl-C to stop)")
            try:
                sink.wait_for_viewer_exit()
            except KeyboardInterrupt:
                pass  # the user is done viewing; the sink stops the server on exit
    return 0


class _OnFirstRow:
    """Run observer that calls ``action()`` once, at the first recorded row (the loop is
    running: the controllers are built, the record is being kept)."""

    def __init__(self, action):
        self.action = action

    def __call__(self, t_s: float, row) -> None:
        if self.action is not None:
            self.action()
            self.action = None


def _write_recording(record, rrd_path, vehicle, scenario, record_path) -> None:
    if rrd_path is not None:
        write_rerun_recording(record, rrd_path, vehicle, scenario.name, record_path,
                              ocean=_ocean_drawing(scenario, vehicle))  # fmt: skip


def _gcs_sink(url: str, vehicle):
    from telemetry.gcs.stream import MavlinkSink

    water = vehicle.params.water
    try:
        return MavlinkSink(url, water_density_kg_m3=water["density_kg_m3"],
                           gravity_m_s2=water["gravity_m_s2"])  # fmt: skip
    except ValueError as exc:
        raise ConfigError(f"--gcs: {exc}") from exc


def _summary(name: str, record, path: Path, wall_s: float) -> None:
    import numpy as np

    from auvsim.experiments import steering as experiments
    from auvsim.experiments.paths import path_metrics

    t_end = record["t_s"][-1]
    print(f"{name}: {len(record)} samples over {t_end:.1f} s simulated")
    if "x_error_m" in record.channels:
        m = path_metrics(record)
        converged = m["convergence_time_s"]
        print(
            f"  path error < 0.5 m   {'never' if converged is None else f'from {converged:.1f} s'}"
        )
        print(f"  MSE x/y/z            {m['mse_x_m2']:.3g} / {m['mse_y_m2']:.3g} / "
              f"{m['mse_z_m2']:.3g} m^2")  # fmt: skip
        print(f"  max |stern|          {np.degrees(np.abs(record['stern_rad']).max()):.2f} deg")
    else:
        error_deg = np.degrees(experiments.steering_error_state(record)[:, 2])
        print(f"  final yaw error      {error_deg[-1]:+.4f} deg")
        print(f"  yaw MSE              {np.mean(np.radians(error_deg) ** 2):.3g} rad^2")
    print(f"  max |rudder|         {np.degrees(np.abs(record['rudder_rad']).max()):.2f} deg")
    print(f"  mean surge speed     {record['u_m_s'].mean():.3f} m/s")
    print(f"  wall time            {wall_s:.2f} s ({t_end / wall_s:.0f}x real time)")
    print(f"  record               {path}")
