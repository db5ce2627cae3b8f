"""The options the commands share, with their types and checks: each bad value is one line
that names the option and what was expected, before anything runs.

One vocabulary across ``run``, ``hil``, ``sitl`` and ``vehicle``:

- the scenario is the positional argument;
- ``--speed-factor K`` paces a run at most K times real time; ``max`` runs as fast as the
  computation (or the autopilot) allows;
- endpoints are named by what is at the other end: ``--autopilot URL`` (hil, sitl),
  ``--gcs URL`` (the ground station of run and vehicle);
- ``--seed`` is the scenario's noise seed (process disturbance and yaw measurement noise,
  ``[run] seed``); ``--sensor-seed`` the seed of the simulated instruments' noise;
- ``--out DIR`` is created only for the files a command writes (see
  :func:`prepare_output_dir`).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import tempfile
from pathlib import Path

from auvsim.errors import ConfigError, Terminated
from auvsim.physics.vehicle import DEFAULT_MODEL
from auvsim.scenarios.bridged import (
    NOISE_KEYS,
    SENSOR_PRESETS,
    AutopilotSettings,
    BridgedScenario,
    GpsSettings,
    SensorSettings,
    StartSettings,
    check_kind,
    load_bridged_scenario,
    merged,
)
from auvsim.scenarios.tomlconfig import nearest
from telemetry.mavlink.transport import MavlinkUrl, MavlinkUrlError, parse_url

MAX_SPEED = "max"
# Exit status, one convention for every command (docs/faults.md): 0 done; 1 the autopilot
# of a bridged run never connected or never answered; 2 bad input or an error (one line on
# stderr); 128 + N ended by signal N, the record kept: 130 Ctrl-C (SIGINT), 143 SIGTERM.
#: Exit status of a bridged run whose autopilot never connected or never answered.
EXIT_AUTOPILOT_ABSENT = 1
#: Exit status of bad input or an auvsim error.
EXIT_ERROR = 2
#: Exit status of a command ended by Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130
#: Exit status of a command ended by SIGTERM (128 + SIGTERM).
EXIT_TERMINATED = 143


def interrupt_status(exc: BaseException | None = None, signal_name: str | None = None) -> int:
    """The exit status of a command stopped by a signal: ``128 + N`` of the
    :class:`~auvsim.errors.Terminated` in ``exc`` (or its context: a campaign re-raises
    its own), or of ``signal_name`` ("SIGTERM"); Ctrl-C otherwise (130)."""
    import signal

    if signal_name is not None:
        return 128 + int(signal.Signals[signal_name])
    while exc is not None:
        if isinstance(exc, Terminated):
            return 128 + exc.signal_number
        exc = exc.__cause__ or exc.__context__
    return EXIT_INTERRUPTED


def interrupt_name(exc: BaseException | None) -> str:
    """``"SIGTERM"`` (or the other signal) of a :class:`~auvsim.errors.Terminated` in
    ``exc``, else ``"Ctrl-C"``."""
    while exc is not None:
        if isinstance(exc, Terminated):
            return exc.signal_name
        exc = exc.__cause__ or exc.__context__
    return "Ctrl-C"


def interrupted_how(exc: BaseException | None) -> str:
    """What a command says when a signal stopped it: ``"interrupted"`` (Ctrl-C) or
    ``"stopped (SIGTERM)"`` (as ``auvsim vehicle`` says)."""
    name = interrupt_name(exc)
    return "interrupted" if name == "Ctrl-C" else f"stopped ({name})"


def _number(text: str, convert, accept, expected: str):
    """``convert(text)`` when ``accept`` takes it, else an argparse error naming ``expected``."""
    try:
        value = convert(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if not accept(value):
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (``--steps``, ``--repeats``, ``--runs``)."""
    return _number(text, int, lambda value: value >= 1, "an integer >= 1")


def positive_float(text: str) -> float:
    """A finite number > 0 (rates, durations [s])."""
    return _number(
        text, float, lambda value: math.isfinite(value) and value > 0, "a finite number > 0"
    )


def finite_float(text: str) -> float:
    """Any finite number (angles, depths, signs)."""
    return _number(text, float, math.isfinite, "a finite number")


def speed_factor(text: str) -> float:
    """``--speed-factor``: a finite number > 0, or ``max`` (returned as ``math.inf``)."""
    if text == MAX_SPEED:
        return math.inf
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(
            f"expected a number > 0 (times real time) or 'max', got {text!r}"
        )
    return value


def pacing(factor: float) -> float | None:
    """The ``auvsim.runs`` form of a speed factor: None for as fast as possible."""
    return None if math.isinf(factor) else float(factor)


def describe_speed(factor: float) -> str:
    return "as fast as possible" if math.isinf(factor) else f"{factor:g}x real time"


def add_speed_factor_argument(parser, default_text: str) -> None:
    """``--speed-factor K|max`` (argparse default None: the command resolves it)."""
    parser.add_argument(
        "--speed-factor",
        type=speed_factor,
        default=None,
        metavar="K|max",
        help=f"at most K times real time; 'max': as fast as possible (default: {default_text})",
    )


def parse_endpoint(text: str, forms: dict[str, str]) -> MavlinkUrl:
    """``SCHEME:HOST:PORT`` with ``SCHEME`` one of ``forms`` (scheme -> what it means,
    listed in the error), by the one URL parser (:func:`telemetry.mavlink.transport.parse_url`;
    ``scheme``, ``host``, ``port``, and ``str()`` gives it back).

    Raises
    ------
    ValueError
        Quoting ``text`` and saying what was expected.
    """
    try:
        return parse_url(text, tuple(forms))
    except MavlinkUrlError as exc:
        accepted = ", ".join(f"{name}:HOST:PORT ({meaning})" for name, meaning in forms.items())
        port_problem = f"{exc.problem}; " if exc.problem.startswith("port") else ""
        raise ValueError(f"{text!r}: {port_problem}expected {accepted}") from None


def endpoint_option(text: str, forms: dict[str, str], option: str) -> MavlinkUrl:
    """:func:`parse_endpoint` of an option's value (``--gcs``, ``--autopilot``), or a
    :class:`ConfigError` naming ``option``."""
    try:
        return parse_endpoint(str(text), forms)
    except ValueError as exc:
        raise ConfigError(f"{option} {exc}") from None


def link_impairment(text: str):
    """``--link-impair SPEC``: :func:`telemetry.mavlink.impairment.parse_impairment`."""
    from telemetry.mavlink.impairment import ImpairmentError, parse_impairment

    try:
        return parse_impairment(text)
    except ImpairmentError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_link_impair_argument(parser, link: str) -> None:
    """``--link-impair SPEC``: latency, jitter, loss, duplication, reordering of ``link``."""
    parser.add_argument(
        "--link-impair",
        type=link_impairment,
        metavar="SPEC",
        help=f"impair {link}: KEY=VALUE,... with latency_ms, jitter_ms, loss, duplicate, "
        "reorder (probabilities 0..1), each for both directions or prefixed out./in. (what "
        "auvsim sends / receives), and seed; e.g. loss=0.05,jitter_ms=50 (docs/faults.md)",
    )


def add_model_argument(parser) -> None:
    parser.add_argument(
        "--model",
        type=Path,
        default=None,
        help="MJCF model file (default: the shipped INFANTE model)",
    )


def model_path(args) -> Path:
    return DEFAULT_MODEL if args.model is None else args.model


def add_out_argument(parser, default: str = "runs") -> None:
    parser.add_argument("--out", type=Path, default=Path(default), help="output directory")


# ---------------------------------------------------------------------------- output files
def prepare_output_dir(path: Path, option: str = "--out") -> list[Path]:
    """Create ``path`` (and missing parents) and prove it writable, before a command runs.

    Returns the directories created, deepest first, for :func:`remove_empty_dirs` once the
    command ends (a command that wrote nothing leaves no empty directory behind).

    Raises
    ------
    ConfigError
        Naming ``option``: ``path`` is not a directory or cannot be written.
    """
    missing = [p for p in (path, *path.parents) if not p.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        remove_empty_dirs([p for p in missing if p.exists()])
        raise ConfigError(f"{option} {path}: not a writable directory ({exc.strerror})") from exc
    return missing


def remove_empty_dirs(created: list[Path]) -> None:
    """Remove those of ``created`` (deepest first) that are still empty."""
    for directory in created:
        try:
            directory.rmdir()
        except OSError:  # not empty (the command wrote there) or already gone: keep it
            break


def check_writable_file(path: Path, option: str) -> Path:
    """Refuse, before a run, a file path that cannot be written: a directory, or one below
    a file or an unwritable directory. Creates nothing."""
    if path.is_dir():
        raise ConfigError(f"{option} {path}: a directory; expected a file path")
    parent = next(p for p in path.absolute().parents if p.exists())
    if not parent.is_dir():
        raise ConfigError(f"{option} {path}: {parent} is a file; expected a directory there")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: {parent} is not writable")
    return path


# --------------------------------------------------------------------------- rerun (saved)
def add_rerun_save_argument(parser, default_name: str) -> None:
    parser.add_argument(
        "--rerun",
        nargs="+",
        default=None,
        metavar=("save", "PATH.rrd"),
        help=f"also write a rerun recording of the run: 'save [PATH.rrd]' (PATH default: "
        f"OUT/{default_name}.rrd)",
    )


def rerun_save_path(args, default_name: str) -> Path | None:
    """The ``--rerun save [PATH]`` target, checked writable; None without the option."""
    if args.rerun is None:
        return None
    if args.rerun[0] != "save" or len(args.rerun) > 2:
        raise ConfigError(f"--rerun {' '.join(args.rerun)}: expected 'save [PATH.rrd]'")
    if len(args.rerun) == 1:
        return args.out / f"{default_name}.rrd"
    return check_writable_file(Path(args.rerun[1]), "--rerun save")


def write_rerun_recording(
    record, path: Path, vehicle, name: str, record_path: Path, ocean=None
) -> None:
    """Write the recording of a finished (or failed) run, after its record is saved;
    ``ocean``: the waves and seafloor to draw (``auvsim.physics.ocean.ocean_drawing``).

    Raises
    ------
    ConfigError
        The recording cannot be written; the message says where the record is.
    """
    from auvsim.experiments import steering  # a steering record's R_a(t) beside its channels

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        steering.write_recording(record, path, vehicle, name, ocean=ocean)
    except (OSError, RuntimeError) as exc:  # rerun raises RuntimeError for a file error
        raise ConfigError(
            f"--rerun save {path}: cannot write the recording ({exc}); the record is saved "
            f"at {record_path}"
        ) from exc


# ----------------------------------------------------------- runs with an autopilot (bridged)
def add_bridged_scenario_argument(parser, example: str) -> None:
    parser.add_argument(
        "scenario",
        nargs="?",
        default=None,
        metavar="SCENARIO",
        help=f"autopilot scenario: a shipped name ({example}) or a TOML path; flags given "
        "here win over its keys (default: none; each option as below)",
    )


def add_bridged_parser(
    subparsers, defaults: BridgedScenario, text: str, *, example: str, autopilot: str,
    duration: str, speed: str, link: str,
):  # fmt: skip
    """The parser of a bridged command (``defaults.name``) with what every one takes: the
    scenario (``example``), ``--autopilot`` (``autopilot`` help), ``--duration``,
    ``--speed-factor`` (``speed``: its default), ``--out``, ``--model``, ``--link-impair``
    (on ``link``), ``--rerun-save`` and the start (defaults: ``defaults``)."""
    parser = subparsers.add_parser(defaults.name, help=text)
    add_bridged_scenario_argument(parser, example)
    parser.add_argument("--autopilot", metavar="URL", help=autopilot)
    parser.add_argument("--duration", type=positive_float, help=duration)
    add_speed_factor_argument(parser, speed)
    add_out_argument(parser)
    add_model_argument(parser)
    add_link_impair_argument(parser, link)
    add_rerun_save_argument(parser, defaults.name)
    add_start_arguments(parser, defaults.start)
    return parser


#: The three actuator channels of a bridged command's per-channel options.
CHANNEL_NAMES = ("RUDDER", "STERN", "THRUST")


def add_channel_triple(parser, flag: str, kind, text: str, metavar=CHANNEL_NAMES) -> None:
    """A three-valued option (``--signs``, ``--scales``, ``--channels``, ``--pwm-range``)."""
    parser.add_argument(flag, type=kind, nargs=3, metavar=metavar, help=text)


def triple(values) -> tuple | None:
    """A three-valued option as a tuple, None when it is absent."""
    return None if values is None else tuple(values)


def add_profile_argument(parser) -> None:
    parser.add_argument(
        "--profile",
        action="store_true",
        help="print where the wall time of the lockstep steps went: auvsim (physics, "
        "sensors, encoding, decoding), the link (socket calls) and the wait for the autopilot",
    )


def add_start_arguments(parser, start: StartSettings) -> None:
    """``--speed``, ``--depth``, ``--yaw``, ``--at-rest`` (defaults: ``start``)."""
    parser.add_argument(
        "--speed",
        type=finite_float,
        help=f"initial surge speed [m/s] (default: {start.speed_m_s:g})",
    )
    parser.add_argument(
        "--depth", type=finite_float, help=f"initial depth [m] (default: {start.depth_m:g})"
    )
    parser.add_argument(
        "--yaw", type=finite_float, help=f"initial heading [deg] (default: {start.yaw_deg:g})"
    )
    parser.add_argument(
        "--at-rest",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="start still with zero thrust, ignoring --speed (default: "
        f"{'at rest' if start.at_rest else 'cruising at --speed'})",
    )


def noise_override(text: str) -> tuple[str, float]:
    """``--noise KEY=VALUE``: one :class:`auvsim.physics.inertial_sensors.SensorNoise` field."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE")
    if key not in NOISE_KEYS:
        raise argparse.ArgumentTypeError(
            f"{text!r}: unknown field {key!r}; {nearest(key, NOISE_KEYS)}"
        )
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: {value!r} is not a number") from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number")
    return key, number


def add_sensor_arguments(parser, sensors: SensorSettings, why: str) -> None:
    """``--sensor-noise``, ``--noise KEY=VALUE``, ``--sensor-seed`` (defaults: ``sensors``)."""
    parser.add_argument(
        "--sensor-noise",
        choices=SENSOR_PRESETS,
        default=None,
        help=f"sensor noise preset ({why}) (default: {sensors.preset})",
    )
    parser.add_argument(
        "--noise",
        action="append",
        type=noise_override,
        default=None,
        metavar="KEY=VALUE",
        help="override one auvsim.physics.inertial_sensors.SensorNoise field of the preset "
        "(repeatable), e.g. --noise gyro_bias_sigma=0",
    )
    parser.add_argument(
        "--sensor-seed",
        type=int,
        default=None,
        help=f"seed of the sensor noise (IMU, compass, pressure) (default: {sensors.seed})",
    )


def add_navigation_arguments(parser, link: bool = False) -> None:
    """``--dvl``, ``--usbl``, ``--seafloor-depth`` (and with ``link`` ``--nav-link URL``):
    the underwater navigation instruments (``[navigation]`` of a bridged scenario)."""
    from auvsim.scenarios.bridged import DVL_MODELS, USBL_MODELS

    parser.add_argument("--dvl", choices=DVL_MODELS, help="DVL model (default: the scenario's)")
    parser.add_argument("--usbl", choices=USBL_MODELS, help="USBL model (default: the scenario's)")
    parser.add_argument(
        "--seafloor-depth",
        type=positive_float,
        metavar="M",
        help="a flat seafloor this deep [m] in the world (replaces [ocean.seafloor]): the "
        "DVL locks on it",
    )
    if link:
        parser.add_argument(
            "--nav-link",
            metavar="URL",
            help="MAVLink port of the autopilot the DVL/USBL go to (default: tcp:127.0.0.1:5762)",
        )


def navigation_flags(args):
    from auvsim.scenarios.bridged import NavigationSettings

    return NavigationSettings(
        dvl=args.dvl,
        usbl=args.usbl,
        url=getattr(args, "nav_link", None),
    )


def bridged_flags(args, command: str, kind: str, channels, gps=None) -> BridgedScenario:
    """The settings of a bridged command's flags (None where a flag is absent): the
    options every bridged command has, with its own ``channels`` and ``gps``."""
    autopilot = AutopilotSettings(
        url=None if args.autopilot is None else str(args.autopilot),
        duration_s=args.duration, speed_factor=args.speed_factor, timeout_s=args.timeout,
        rate_hz=getattr(args, "rate", None),
    )  # fmt: skip
    return BridgedScenario(command, kind, autopilot, start_flags(args), sensor_flags(args),
                           channels, gps or GpsSettings(), navigation_flags(args))  # fmt: skip


def with_seafloor_flag(args, settings: BridgedScenario) -> BridgedScenario:
    """``settings`` with ``--seafloor-depth`` (if given) as the world's seafloor."""
    from auvsim.scenarios.bridged import with_seafloor

    ocean = with_seafloor(settings.ocean, args.seafloor_depth)
    return dataclasses.replace(settings, ocean=ocean)


def sensor_flags(args) -> SensorSettings:
    return SensorSettings(
        preset=args.sensor_noise, seed=args.sensor_seed, overrides=dict(args.noise or ())
    )


def start_flags(args) -> StartSettings:
    return StartSettings(
        depth_m=args.depth, yaw_deg=args.yaw, speed_m_s=args.speed, at_rest=args.at_rest
    )


def autopilot_field(args, settings: BridgedScenario) -> str:
    """Where the autopilot URL came from: the ``--autopilot`` flag, or the scenario file
    (or the command's default)."""
    return "--autopilot" if args.autopilot is not None else f"{settings.name}: [autopilot] url"


def autopilot_endpoint(args, settings: BridgedScenario, forms: dict[str, str]) -> MavlinkUrl:
    """The checked ``[autopilot] url`` of resolved settings; an error names where it came
    from (:func:`autopilot_field`)."""
    return endpoint_option(settings.autopilot.url, forms, autopilot_field(args, settings))


def bridged_settings(args, defaults: BridgedScenario, flags: BridgedScenario, command: str):
    """``defaults`` <- the scenario file (if any) <- ``flags``: the settings of the run."""
    settings = defaults
    if args.scenario is not None:
        scenario = load_bridged_scenario(args.scenario)
        check_kind(scenario, command)
        settings = dataclasses.replace(merged(settings, scenario), name=scenario.name)
    return with_seafloor_flag(args, merged(settings, flags))


def print_profile(profile) -> None:
    """The lockstep profile of ``auvsim hil/sitl --profile`` (:mod:`telemetry.step_profile`)."""
    from telemetry.step_profile import format_summary

    if profile is None:
        print("  profile              none (no lockstep step)")
        return
    print("  profile (per lockstep step, wall clock)")
    for line in format_summary(profile, "    "):
        print(line)
