"""The ``[env]`` table of a scenario file: what a learning environment adds to a scenario.

A scenario run by ``auvsim run`` and the same scenario as a Gymnasium environment
(:mod:`auvsim.envs`) share every other table (world, timing, start, path). ``[env]`` holds
what only an environment needs; every key is optional::

    [env]
    task = "heading"           # what the file is for: "heading" | "depth" | "path" |
                               # "waypoints" (checked against the environment made from it)
    episode_s = 60.0           # time limit of an episode, > 0 [s] (truncation); default
                               # the scenario's [run] duration_s
    observation = "law"        # "law": what the designed laws see; "sensors": the raw
                               # instruments (IMU, compass, depth) and the task's reference
    sensors = "off"            # noise of the "sensors" observation: "off" | "typical"
                               # (auvsim.physics.inertial_sensors presets)
    randomise = "campaign.toml"  # a campaign spec (relative to this file): each episode's
                               # plant, ocean and start are the row (episode seed mod runs)
                               # of its sampler (Latin hypercube, grid, list)
    waypoints_ned_m = [[60.0, 0.0, 6.0], [60.0, 60.0, 8.0]]   # waypoints task: >= 2
                               # waypoints, NED [m], joined by a smooth path
                               # (controllers.waypoint_path.WaypointPath)

    [env.reward]               # per-step reward -(sum of the terms); weights >= 0
    tracking = 1.0             # on the squared tracking error x dt (heading: 1/rad^2,
                               # depth and path: 1/m^2; default 1 heading, 0.01 otherwise)
    fin = 0.1                  # on the squared fin commands x dt [1/rad^2]
    fin_rate = 0.01            # on the squared fin command rates x dt [s^2/rad^2]
    energy = 0.0               # on the propulsive work of the step, thrust x surge x dt [1/kJ]

    [env.termination]          # the envelope: leaving it ends the episode (terminated)
    yaw_error_deg = 120.0      # heading: |wrap(psi - psi_d)| > this, (0, 180] [deg]
    depth_error_m = 20.0       # depth, path, waypoints: |z - z_D| > this, > 0 [m]
    distance_m = 100.0         # path, waypoints: distance to the virtual target > this [m]

A scenario file with an ``[env]`` table is read by :func:`load_env_scenario`; the other
tables go to :func:`auvsim.scenarios.scenario.scenario_from_dict` unchanged. Every error is
a :class:`~auvsim.errors.ConfigError` naming the file, the table and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.scenarios.scenario import Scenario, list_scenarios, scenario_from_dict
from auvsim.scenarios.tomlconfig import Section, parse_toml, read_scenario_text

TASKS = ("heading", "depth", "path", "waypoints")
OBSERVATIONS = ("law", "sensors")
SENSOR_PRESETS = ("off", "typical")


@dataclass(frozen=True)
class RewardWeights:
    """``[env.reward]``: weights of the per-step cost terms (None: the task's default)."""

    tracking: float | None = None
    fin: float = 0.1
    fin_rate: float = 0.01
    energy: float = 0.0


@dataclass(frozen=True)
class Envelope:
    """``[env.termination]``: where an episode ends before its time limit."""

    yaw_error_deg: float = 120.0
    depth_error_m: float = 20.0
    distance_m: float = 100.0


@dataclass(frozen=True)
class EnvConfig:
    """A parsed ``[env]`` table (see the module docstring)."""

    task: str | None = None
    episode_s: float | None = None
    observation: str = "law"
    sensors: str = "off"
    randomise: str | None = None
    waypoints_ned_m: tuple[tuple[float, float, float], ...] | None = None
    reward: RewardWeights = field(default_factory=RewardWeights)
    termination: Envelope = field(default_factory=Envelope)


_KEYS = ("task", "episode_s", "observation", "sensors", "randomise", "waypoints_ned_m",
         "reward", "termination")  # fmt: skip


def _non_negative(s: Section, key: str, default: float | None) -> float | None:
    if key not in s.table:
        return default
    value = s.number(key, 0.0)
    if value < 0:
        raise ConfigError(f"{s.where(key)} = {value!r}: expected a weight >= 0")
    return value


def _waypoints(s: Section) -> tuple[tuple[float, float, float], ...] | None:
    value = s.table.get("waypoints_ned_m")
    if value is None:
        return None
    if not isinstance(value, list) or len(value) < 2:
        raise ConfigError(
            f"{s.where('waypoints_ned_m')} = {value!r}: expected a list of >= 2 waypoints "
            "[north, east, down] [m]"
        )
    rows = []
    for i, point in enumerate(value):
        if (
            not isinstance(point, list)
            or len(point) != 3
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in point)
            or not all(math.isfinite(v) for v in point)
        ):
            raise ConfigError(
                f"{s.where('waypoints_ned_m')}[{i}] = {point!r}: expected [north, east, down], "
                "3 finite numbers [m]"
            )
        rows.append(tuple(float(v) for v in point))
    return tuple(rows)


def parse_env_table(source: str, table, base_dir: Path | None = None) -> EnvConfig:
    """``[env]`` (and its sub-tables) -> :class:`EnvConfig`; ``randomise`` is made relative
    to ``base_dir`` (the scenario file's folder) when given."""
    s = Section(source, "env", table, _KEYS)
    episode = s.positive("episode_s", 1.0, " s") if "episode_s" in s.table else None
    randomise = s.table.get("randomise")
    if randomise is not None:
        if not isinstance(randomise, str) or not randomise.endswith(".toml"):
            raise ConfigError(
                f"{s.where('randomise')} = {randomise!r}: expected a campaign spec file (.toml)"
            )
        path = Path(randomise)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        randomise = str(path)
    r = Section(source, "env.reward", s.table.get("reward", {}),
                tuple(RewardWeights.__dataclass_fields__))  # fmt: skip
    d = RewardWeights()
    reward = RewardWeights(
        tracking=_non_negative(r, "tracking", None),
        fin=_non_negative(r, "fin", d.fin),
        fin_rate=_non_negative(r, "fin_rate", d.fin_rate),
        energy=_non_negative(r, "energy", d.energy),
    )
    t = Section(source, "env.termination", s.table.get("termination", {}),
                tuple(Envelope.__dataclass_fields__))  # fmt: skip
    e = Envelope()
    yaw = t.positive("yaw_error_deg", e.yaw_error_deg, " deg")
    if yaw > 180.0:
        raise ConfigError(f"{t.where('yaw_error_deg')} = {yaw!r}: expected 0 < . <= 180 deg")
    envelope = Envelope(yaw, t.positive("depth_error_m", e.depth_error_m, " m"),
                        t.positive("distance_m", e.distance_m, " m"))  # fmt: skip
    task = s.table.get("task")
    if task is not None:
        task = s.choice("task", "heading", TASKS)
    return EnvConfig(
        task=task,
        episode_s=episode,
        observation=s.choice("observation", "law", OBSERVATIONS),
        sensors=s.choice("sensors", "off", SENSOR_PRESETS),
        randomise=randomise,
        waypoints_ned_m=_waypoints(s),
        reward=reward,
        termination=envelope,
    )


def env_scenario_from_dict(data: dict, name: str, source: str) -> tuple[Scenario, EnvConfig]:
    """A parsed scenario file split into its :class:`Scenario` and its ``[env]`` table."""
    rest = {k: v for k, v in data.items() if k != "env"}
    base_dir = None if source.startswith("<") else Path(source).parent
    env = parse_env_table(source, data.get("env", {}), base_dir)
    return scenario_from_dict(rest, name=name, source=source), env


def load_env_scenario(name_or_path: str | Path) -> tuple[Scenario, EnvConfig]:
    """A shipped scenario by name, or any scenario file by path, with its ``[env]`` table
    (the defaults of :class:`EnvConfig` when it has none)."""
    text, name, source = read_scenario_text(name_or_path, list_scenarios())
    return env_scenario_from_dict(parse_toml(text, source), name, source)
