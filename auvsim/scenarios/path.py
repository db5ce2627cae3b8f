"""Path-following scenario files (paper §5.2; DESIGN.md §5).

Shipped ones are ``auvsim/scenarios/path_*.toml``; any other TOML file can be given by
path. Sections (every key has a default except the ``[path]`` table)::

    description = "free text"

    [run]                       # as a steering scenario (auvsim.scenarios.steering)
    duration_s = 300.0          # > 0 [s]; the run also stops at the path's end
    speed_m_s = 2.0             # surge speed u > 0 [m/s]
    timestep_s = 0.01
    control_period_s = 0.1
    seed = 0                    # recorded; path runs have no random input

    [controller]
    kind = "nhsf"               # "nhsf" | "afpid" | "linear" (stand-ins, see
                                # auvsim.runs.controllers)
    order = 2                   # NHSF Taylor order >= 1
    wsu = 1.0                   # NHSF control weight > 0
    gamma = 1.0                 # NHSF L2-gain bound > 0
    fin_limit_deg = 45.0        # rudder and stern-plane limit [deg]

    [path]                      # as controllers.paths.path_from_spec accepts, e.g.
    kind = "expression"         # "straight" | "spline" | "circle" | "expression"
    x = "50*cos(0.02*s)"        # sympy-style expressions in s (expression kind)
    y = "50*sin(0.02*s)"
    z = "10 + 0.02*s"           # depth, positive down [m]
    s_range = [0.0, 600.0]

    [guidance]
    lookahead_m = 10.0          # Xi of eqs. (26)-(27), > 0 [m]
    s0 = 0.0                    # initial virtual target; default: the path point
                                # closest to the start

    [start]
    position_ned_m = [0.0, 0.0, 0.0]   # [m]
    yaw_deg = 0.0               # default: the path angle at s0 [deg]

Errors (:class:`auvsim.errors.ConfigError`) name the file, section and key: an unknown key
(with the nearest valid one), a path expression that does not parse (``path.x: ...``), a
degenerate path (zero tangent somewhere on ``s_range``), a lookahead <= 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path as FilePath

from auvsim.errors import ConfigError
from auvsim.scenarios.steering import ControllerConfig, RunConfig, parse_controller, parse_run
from auvsim.scenarios.tomlconfig import (
    PATH_PREFIX,
    Section,
    check_keys,
    is_file_reference,
    nearest,
    parse_toml,
    read_scenario_text,
    shipped_names,
)
from controllers.paths import Path, PathError, closest_parameter, path_from_spec

__all__ = [
    "GuidanceConfig",
    "PathScenario",
    "StartConfig",
    "is_path_scenario",
    "list_path_scenarios",
    "load_path_scenario",
    "parse_path_scenario",
]

#: Keys of ``[path]`` per kind (see :func:`controllers.paths.path_from_spec`).
PATH_KEYS = {
    "straight": ("kind", "angle_deg", "start_ned_m", "s_range"),
    "spline": ("kind", "x", "y", "z", "s_range"),
    "circle": (
        "kind",
        "radius_m",
        "depth_m",
        "center_ned_m",
        "angular_rate_rad",
        "phase_deg",
        "s_range",
    ),  # fmt: skip
    "expression": ("kind", "x", "y", "z", "s_range"),
}


@dataclass(frozen=True)
class GuidanceConfig:
    """[guidance]: lookahead Xi [m], the initial target parameter (``None``: closest) and
    whether the steering law regulates about the steady turn the path's curvature asks
    for (``turn_feedforward``, see :class:`controllers.guidance.TurnFeedforward`)."""

    lookahead_m: float = 10.0
    s0: float | None = None
    turn_feedforward: bool = True


@dataclass(frozen=True)
class StartConfig:
    """[start]: initial position NED [m] and heading [deg] (``None``: path angle at s0)."""

    position_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float | None = None


@dataclass(frozen=True)
class PathScenario:
    """One path-following experiment; ``path`` is the built, validated path."""

    name: str
    source: str
    path: Path
    path_spec: dict
    description: str = ""
    run: RunConfig = field(default_factory=RunConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    start: StartConfig = field(default_factory=StartConfig)

    @property
    def s0(self) -> float:
        """Initial virtual-target parameter: ``[guidance] s0`` or the closest path point."""
        if self.guidance.s0 is not None:
            return self.guidance.s0
        return closest_parameter(self.path, self.start.position_ned_m)

    @property
    def start_yaw_rad(self) -> float | None:
        return None if self.start.yaw_deg is None else math.radians(self.start.yaw_deg)


def _path(source: str, table) -> tuple[Path, dict]:
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [path] must be a table, got {type(table).__name__}")
    kind = table.get("kind")
    if kind is None:
        raise ConfigError(f"{source}: [path] kind: missing; expected one of {list(PATH_KEYS)}")
    if kind not in PATH_KEYS:
        raise ConfigError(
            f"{source}: [path] kind: unknown value '{kind}'; {nearest(kind, PATH_KEYS)}"
        )
    check_keys(source, "[path]", table, PATH_KEYS[kind])
    try:
        return path_from_spec(table, field="path"), dict(table)
    except PathError as exc:
        raise ConfigError(f"{source}: {exc}") from exc


def _guidance(source: str, table) -> GuidanceConfig:
    s = Section(source, "guidance", table, tuple(GuidanceConfig.__dataclass_fields__))
    s0 = s.number("s0", 0.0) if "s0" in s.table else None
    return GuidanceConfig(
        lookahead_m=s.positive("lookahead_m", 10.0, " m"),
        s0=s0,
        turn_feedforward=s.boolean("turn_feedforward", True),
    )


def _start(source: str, table) -> StartConfig:
    s = Section(source, "start", table, tuple(StartConfig.__dataclass_fields__))
    yaw = s.number("yaw_deg", 0.0) if "yaw_deg" in s.table else None
    return StartConfig(s.vector("position_ned_m", [0.0, 0.0, 0.0], 3, " [m]"), yaw)


_TOP_KEYS = ("description", "run", "controller", "path", "guidance", "start")


def path_scenario_from_dict(data: dict, name: str = "path", source: str = "<dict>"):
    """Build and validate a :class:`PathScenario` from a parsed TOML table."""
    for key in data:
        if key not in _TOP_KEYS:
            raise ConfigError(
                f"{source}: unknown section or key '{key}'; {nearest(key, _TOP_KEYS)}"
            )
    if "path" not in data:
        raise ConfigError(f"{source}: [path] section missing (a path-following scenario)")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"{source}: description = {description!r}: expected a string")
    path, spec = _path(source, data["path"])
    return PathScenario(
        name=name,
        source=source,
        path=path,
        path_spec=spec,
        description=description,
        run=parse_run(source, data.get("run", {})),
        controller=parse_controller(source, data.get("controller", {})),
        guidance=_guidance(source, data.get("guidance", {})),
        start=_start(source, data.get("start", {})),
    )


def parse_path_scenario(text: str, name: str = "path", source: str = "<string>"):
    """Parse TOML text into a validated :class:`PathScenario` (errors: ConfigError)."""
    return path_scenario_from_dict(parse_toml(text, source), name=name, source=source)


def list_path_scenarios() -> list[str]:
    """Names of the shipped path-following scenarios (``auvsim/scenarios/path_*.toml``)."""
    return shipped_names(path_scenarios=True)


def load_path_scenario(name_or_path: str | FilePath) -> PathScenario:
    """Load a shipped path scenario by name (e.g. ``"path_circle"``) or a TOML file by path."""
    text, name, source = read_scenario_text(name_or_path, list_path_scenarios())
    return parse_path_scenario(text, name=name, source=source)


def is_path_scenario(name_or_path: str | FilePath) -> bool:
    """True for a shipped ``path_*`` name or a TOML file with a ``[path]`` table."""
    if not is_file_reference(name_or_path):
        return str(name_or_path).startswith(PATH_PREFIX)
    text, _, source = read_scenario_text(name_or_path, [])
    return "path" in parse_toml(text, source)
