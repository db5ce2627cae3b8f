"""Campaigns: a steering scenario plus a sampler of its runs (spec files in TOML).

A campaign names a steering scenario and how its runs differ: the **sampler** (``design``)
draws one row per run, and :func:`run_inputs` turns a row into what a vehicle gets (plant,
speed, current vector, start, controller setting, noise seed). Samplers:

- ``seeds``: run i differs only by its noise seed ``noise_seed0 + i`` (no parameters);
  ``auvsim campaign SCENARIO --runs N --seed0 S`` is this spec (:func:`seed_campaign_spec`);
- ``latin_hypercube``: ``runs`` rows of a Latin hypercube (``scipy.stats.qmc``), one
  dimension per parameter through its inverse CDF;
- ``grid``: the Cartesian product of each parameter's values;
- ``list``: listed values, row i takes the i-th value of every parameter (each parameter
  ``values = [...]``, all of the same length).

A spec file::

    scenario = "steering"          # shipped name or TOML path (relative to this file)
    design = "latin_hypercube"     # "seeds" | "latin_hypercube" | "grid" | "list"
    runs = 200                     # seeds, latin_hypercube: number of runs >= 1 (grid,
                                   # list: optional, must equal their size if given)
    seed = 0                       # sampler seed (integer >= 0)
    noise_seed0 = 0                # run i's noise seed is noise_seed0 + i unless sampled
    duration_s = 600.0             # optional: replaces the scenario's [run] duration_s
    timestep_s = 0.05              # optional: replaces the scenario's [run] timestep_s (an
                                   # integer fraction of its control_period_s)
    chunk_size = 100               # vehicles per batch (one task on Dask)

    [parameters]
    C_Nr = { relative = 0.2 }                          # uniform, nominal ±20 %
    C_Yv = { distribution = "normal", sigma_relative = 0.05 }
    added_mass_Y = { relative = 0.1 }                  # m_Y = (m - Y_vdot) - m, ±10 %
    speed_m_s = { low = 1.5, high = 2.5 }
    current_speed_m_s = { low = 0.0, high = 0.3 }
    current_direction_deg = { low = 0.0, high = 360.0 }  # towards, clockwise from north
    initial_east_m = { low = -5.0, high = 5.0 }
    initial_yaw_deg = { low = -10.0, high = 10.0 }
    gamma = { values = [1.0, 1.5] }                    # controller settings: order, wsu, gamma

Ocean parameters (:mod:`auvsim.physics.ocean`; the nominal value is the scenario's
``[ocean]`` table, or the ocean module's default where the scenario has none): with an
``[ocean.current]`` in the scenario, ``current_speed_m_s`` and ``current_direction_deg``
set its (Gauss-Markov mean) speed and direction; ``current_sigma_m_s``,
``current_correlation_time_s`` (speed process), ``current_direction_sigma_deg``,
``current_direction_correlation_time_s`` (direction process), ``current_exponent``,
``current_reference_depth_m`` (power-law profile), ``wave_hs_m``, ``wave_tp_s``,
``wave_gamma``, ``wave_direction_deg``, ``wave_spreading``, ``wave_seed``,
``seafloor_depth_m``, ``ocean_seed``. Sampling any of them gives the run an ocean (waves,
a Gauss-Markov process, a power-law profile or a flat floor appear where the scenario
has none).

Fault parameters (:data:`auvsim.scenarios.faults_table.FAULT_PARAMETERS`; the nominal
value is the scenario's ``[faults]``, or no fault): ``fault_rudder_stuck_deg`` and
``fault_rudder_stuck_onset_s`` (the same for ``stern``), ``fault_rudder_rate_deg_s``,
``fault_rudder_effectiveness``, ``fault_thrust_loss`` (and ``_onset_s``),
``fault_compass_bias_deg`` (and ``fault_compass_onset_s``), ``fault_depth_drift_m_s``. A
run with a fault is a single run (the fleet has no faults).

A parameter's table has exactly one of: ``relative = x`` (uniform, nominal ·(1 ± x)),
``low``/``high`` (uniform), ``distribution = "normal"`` with ``sigma`` or
``sigma_relative`` (and optional ``mean``, default the nominal), or ``values = [...]``. On a
grid, a uniform range also needs ``points = k`` (k evenly spaced values, ends included);
normal parameters cannot be swept.

Parameter names: every hydrodynamic coefficient (``C_Xuu`` ... ``C_Ndr``), the added mass
``added_mass_X|Y|Z|K|M|N`` [kg or kg m²], ``speed_m_s``, ``current_speed_m_s``,
``current_direction_deg``, ``initial_north_m``, ``initial_east_m``, ``initial_yaw_deg``,
``noise_seed``, and the controller's ``order``, ``wsu`` and ``gamma``. What a row does not
sample keeps the scenario's value (``[run] speed_m_s``, ``[start]``, ``[controller]``, the
nominal plant); the current is zero unless sampled. Every error is a
:class:`~auvsim.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.faults import FaultsConfig
from auvsim.physics.native_hydro import COEFFICIENT_ORDER
from auvsim.physics.ocean import (
    CurrentConfig,
    GaussMarkov,
    OceanConfig,
    SeafloorConfig,
    WavesConfig,
)
from auvsim.physics.vehicle import TOTAL_INERTIA, VehicleParams
from auvsim.scenarios.faults_table import FAULT_PARAMETERS, fault_nominal, faults_with
from auvsim.scenarios.tomlconfig import nearest, parse_toml

DESIGNS = ("seeds", "latin_hypercube", "grid", "list")
ADDED_MASS = {f"added_mass_{axis}": total for axis, total in zip("XYZKMN", TOTAL_INERTIA)}
RUN_PARAMETERS = (
    "speed_m_s", "current_speed_m_s", "current_direction_deg", "initial_north_m",
    "initial_east_m", "initial_yaw_deg", "noise_seed", "order", "wsu", "gamma",
)  # fmt: skip
OCEAN_PARAMETERS = (
    "current_sigma_m_s", "current_correlation_time_s", "current_direction_sigma_deg",
    "current_direction_correlation_time_s", "current_exponent", "current_reference_depth_m",
    "wave_hs_m", "wave_tp_s", "wave_gamma", "wave_direction_deg", "wave_spreading",
    "wave_seed", "seafloor_depth_m", "ocean_seed",
)  # fmt: skip
PARAMETERS = (*COEFFICIENT_ORDER, *ADDED_MASS, *RUN_PARAMETERS, *OCEAN_PARAMETERS,
              *FAULT_PARAMETERS)  # fmt: skip
INTEGER_PARAMETERS = ("noise_seed", "order", "wave_seed", "ocean_seed")
_TOP_KEYS = ("scenario", "design", "runs", "seed", "noise_seed0", "duration_s", "timestep_s",
             "chunk_size", "parameters", "description")  # fmt: skip
_PARAM_KEYS = ("relative", "low", "high", "distribution", "sigma", "sigma_relative", "mean",
               "values", "points")  # fmt: skip


@dataclass(frozen=True)
class Parameter:
    """How one parameter varies: ``kind`` "uniform" (low, high), "normal" (mean, sigma) or
    "values"; ``points`` for a swept uniform range."""

    name: str
    kind: str
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    sigma: float = math.nan
    values: tuple = ()
    points: int = 0

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Map uniform samples in [0, 1) to this parameter's values (inverse CDF)."""
        if self.kind == "uniform":
            out = self.low + u * (self.high - self.low)
        elif self.kind == "normal":
            from scipy.stats import norm

            out = self.mean + self.sigma * norm.ppf(u)
        else:
            index = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
            out = np.asarray(self.values)[index]
        return out.astype(int) if self.name in INTEGER_PARAMETERS else out

    def grid_values(self) -> tuple:
        if self.kind == "values":
            return self.values
        values = np.linspace(self.low, self.high, self.points)
        return tuple(int(v) for v in values) if self.name in INTEGER_PARAMETERS else tuple(values)


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring)."""

    source: str
    scenario: str
    design: str = "latin_hypercube"
    runs: int = 0
    seed: int = 0
    noise_seed0: int = 0
    duration_s: float | None = None
    timestep_s: float | None = None
    chunk_size: int = 100
    parameters: tuple[Parameter, ...] = ()
    description: str = ""
    text: str = field(default="", repr=False)

    @property
    def digest(self) -> str:
        """Hash of everything that decides the results (for safe resuming)."""
        keys = ("scenario", "design", "runs", "seed", "noise_seed0", "duration_s", "chunk_size")
        body = {k: getattr(self, k) for k in keys}
        if self.timestep_s is not None:  # absent: the digest of a spec written before the key
            body["timestep_s"] = self.timestep_s
        body["parameters"] = [p.__dict__ for p in self.parameters]
        return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)


def nominal_value(name: str, params: VehicleParams, scenario) -> float:
    """The value a parameter has when it is not varied."""
    if name in COEFFICIENT_ORDER:
        return float(params[name])
    if name in ADDED_MASS:
        i = TOTAL_INERTIA.index(ADDED_MASS[name])
        return float(params.added_mass_tuple[i])
    if name in OCEAN_PARAMETERS:
        return _ocean_nominal(name, scenario.ocean)
    if name in FAULT_PARAMETERS:
        return fault_nominal(name, scenario.faults)
    if name in ("current_speed_m_s", "current_direction_deg") and scenario.ocean is not None:
        current = scenario.ocean.current or CurrentConfig()
        if name == "current_speed_m_s":
            return current.speed_m_s
        return math.degrees(current.direction_rad)
    north, east, _ = scenario.start.position_ned_m
    return {
        "speed_m_s": scenario.run.speed_m_s, "noise_seed": scenario.run.seed,
        "order": scenario.controller.order, "wsu": scenario.controller.wsu,
        "gamma": scenario.controller.gamma, "initial_north_m": north, "initial_east_m": east,
        "initial_yaw_deg": scenario.start.yaw_deg or 0.0,
    }.get(name, 0.0)  # fmt: skip


def _ocean_nominal(name: str, ocean: OceanConfig | None) -> float:
    ocean = ocean or OceanConfig()
    current = ocean.current or CurrentConfig()
    speed = current.speed_process or GaussMarkov(current.speed_m_s, 0.0, 60.0)
    direction = current.direction_process or GaussMarkov(current.direction_rad, 0.0, 60.0)
    waves = ocean.waves or WavesConfig()
    floor = ocean.seafloor or SeafloorConfig()
    return {
        "current_sigma_m_s": speed.sigma,
        "current_correlation_time_s": speed.correlation_time_s,
        "current_direction_sigma_deg": math.degrees(direction.sigma),
        "current_direction_correlation_time_s": direction.correlation_time_s,
        "current_exponent": current.exponent,
        "current_reference_depth_m": current.reference_depth_m,
        "wave_hs_m": waves.hs_m, "wave_tp_s": waves.tp_s, "wave_gamma": waves.gamma,
        "wave_direction_deg": math.degrees(waves.direction_rad),
        "wave_spreading": waves.spreading, "wave_seed": waves.seed,
        "seafloor_depth_m": floor.depth_m, "ocean_seed": ocean.seed,
    }[name]  # fmt: skip


def ocean_for(row: dict, scenario, source: str = "campaign") -> OceanConfig | None:
    """The ocean of one run: the scenario's ``[ocean]`` with the row's ocean parameters
    applied, the row's ``current_speed_m_s`` and ``current_direction_deg`` among them (a
    row's current is the ocean's current: its mean speed and direction, a uniform current
    where the scenario has none); None if neither has an ocean (a row's current of speed 0
    alone is still water)."""
    ocean = scenario.ocean
    given = [k for k in OCEAN_PARAMETERS if k in row]
    if (
        (ocean is not None and ocean.current is not None)
        or any(k.startswith("current_") for k in given)
        or float(row.get("current_speed_m_s", 0.0)) != 0.0
    ):
        given += [k for k in ("current_speed_m_s", "current_direction_deg") if k in row]
    if not given:
        return ocean
    ocean = ocean or OceanConfig()
    try:
        return _apply_ocean(row, ocean, given)
    except ConfigError as exc:
        raise ConfigError(f"{source}: run {row['run']}: {exc} (narrow its range)") from exc


def _apply_ocean(row: dict, ocean: OceanConfig, given) -> OceanConfig:
    current = ocean.current
    if any(k.startswith("current_") for k in given):
        current = current or CurrentConfig()
        speed = float(row.get("current_speed_m_s", current.speed_m_s))
        direction = math.radians(float(row.get("current_direction_deg",
                                               math.degrees(current.direction_rad))))  # fmt: skip
        speed_gm, dir_gm = current.speed_process, current.direction_process
        if speed_gm is not None or "current_sigma_m_s" in row or (
            "current_correlation_time_s" in row
        ):  # fmt: skip
            base = speed_gm or GaussMarkov(speed, 0.0, 60.0)
            speed_gm = GaussMarkov(speed, float(row.get("current_sigma_m_s", base.sigma)),
                                   float(row.get("current_correlation_time_s",
                                                 base.correlation_time_s)),
                                   base.low, base.high)  # fmt: skip
        if dir_gm is not None or "current_direction_sigma_deg" in row or (
            "current_direction_correlation_time_s" in row
        ):  # fmt: skip
            base = dir_gm or GaussMarkov(direction, 0.0, 60.0)
            sigma = math.radians(float(row.get("current_direction_sigma_deg",
                                               math.degrees(base.sigma))))  # fmt: skip
            tau = float(row.get("current_direction_correlation_time_s", base.correlation_time_s))
            dir_gm = GaussMarkov(direction, sigma, tau, base.low, base.high)
        profile = current.profile
        if "current_exponent" in row or "current_reference_depth_m" in row:
            profile = "power"
        current = replace(
            current, speed_m_s=speed, direction_rad=direction, speed_process=speed_gm,
            direction_process=dir_gm, profile=profile,
            exponent=float(row.get("current_exponent", current.exponent)),
            reference_depth_m=float(row.get("current_reference_depth_m",
                                            current.reference_depth_m)),
        )  # fmt: skip
    waves = ocean.waves
    if any(k.startswith("wave_") for k in given):
        waves = waves or WavesConfig()
        waves = replace(
            waves, hs_m=float(row.get("wave_hs_m", waves.hs_m)),
            tp_s=float(row.get("wave_tp_s", waves.tp_s)),
            gamma=float(row.get("wave_gamma", waves.gamma)),
            direction_rad=math.radians(float(row.get("wave_direction_deg",
                                                     math.degrees(waves.direction_rad)))),
            spreading=float(row.get("wave_spreading", waves.spreading)),
            seed=int(row.get("wave_seed", waves.seed)),
        )  # fmt: skip
    floor = ocean.seafloor
    if "seafloor_depth_m" in row:
        floor = replace(floor or SeafloorConfig(), depth_m=float(row["seafloor_depth_m"]),
                        grid=None)  # fmt: skip
    return OceanConfig(current, waves, floor, ocean.free_surface,
                       int(row.get("ocean_seed", ocean.seed)))  # fmt: skip


def _number(where: str, value, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where} = {value!r}: expected a finite number")
    if positive and value <= 0:
        raise ConfigError(f"{where} = {value!r}: expected > 0")
    return float(value)


def _parameter(source: str, name: str, table, design: str, nominal: float) -> Parameter:
    where = f"{source}: [parameters] {name}"
    if name not in PARAMETERS:
        raise ConfigError(f"{where}: unknown parameter; {nearest(name, PARAMETERS)}")
    if not isinstance(table, dict):
        raise ConfigError(f"{where} = {table!r}: expected a table, e.g. {{ relative = 0.1 }}")
    for key in table:
        if key not in _PARAM_KEYS:
            raise ConfigError(f"{where}.{key}: unknown key; {nearest(key, _PARAM_KEYS)}")
    points = table.get("points", 0)
    if "points" in table and (
        isinstance(points, bool) or not isinstance(points, int) or points < 1
    ):
        raise ConfigError(f"{where}.points = {points!r}: expected an integer >= 1")
    kind = table.get("distribution", "uniform")
    if kind not in ("uniform", "normal"):
        raise ConfigError(f"{where}.distribution = {kind!r}: expected 'uniform' or 'normal'")
    ways = [k for k in ("relative", "low", "values") if k in table]
    ways += ["distribution = 'normal'"] if kind == "normal" else []
    if len(ways) != 1:
        raise ConfigError(
            f"{where}: expected exactly one of relative, low/high, distribution = 'normal', "
            f"values (got {ways or 'none'})"
        )
    way = "distribution" if kind == "normal" else ways[0]
    allowed = {
        "relative": ("relative", "points"),
        "low": ("low", "high", "points"),
        "values": ("values",),
        "distribution": ("sigma", "sigma_relative", "mean"),
    }[way]
    for key in table:
        if key != "distribution" and key not in allowed:
            raise ConfigError(
                f"{where}.{key}: not used with {ways[0]} (expected exactly one way; its keys: "
                f"{', '.join(allowed)})"
            )
    if way == "values":
        values = table["values"]
        if not isinstance(values, list) or not values:
            raise ConfigError(
                f"{where}.values = {values!r}: empty range, expected a non-empty list"
            )
        numbers = [_number(f"{where}.values", v) for v in values]
        if name in INTEGER_PARAMETERS:
            if any(v != int(v) for v in numbers):
                raise ConfigError(f"{where}.values = {values!r}: expected integers")
            numbers = [int(v) for v in numbers]
        return Parameter(name, "values", values=tuple(numbers))
    if way == "distribution":
        if design == "grid":
            raise ConfigError(f"{where}: a normal parameter cannot be swept on a grid")
        if ("sigma" in table) == ("sigma_relative" in table):
            raise ConfigError(f"{where}: expected one of sigma or sigma_relative")
        mean = _number(f"{where}.mean", table.get("mean", nominal))
        if "sigma" in table:
            sigma = _number(f"{where}.sigma", table["sigma"], positive=True)
        else:
            sigma = _number(f"{where}.sigma_relative", table["sigma_relative"], True) * abs(mean)
            if sigma == 0:
                raise ConfigError(f"{where}: sigma_relative of a zero mean is an empty range")
        return Parameter(name, "normal", mean=mean, sigma=sigma)
    if way == "relative":
        x = _number(f"{where}.relative", table["relative"], positive=True)
        low, high = sorted((nominal * (1 - x), nominal * (1 + x)))
        if low == high:
            raise ConfigError(f"{where}.relative: the nominal value is 0, an empty range")
    else:
        if "low" not in table or "high" not in table:
            raise ConfigError(f"{where}: expected both low and high")
        low = _number(f"{where}.low", table["low"])
        high = _number(f"{where}.high", table["high"])
        if not low < high:
            raise ConfigError(f"{where}: low = {low!r}, high = {high!r}: empty range (low < high)")
    if design == "grid" and not points:
        raise ConfigError(f"{where}: a swept range needs points = k on a grid")
    return Parameter(name, "uniform", low=low, high=high, points=int(points))


def parse_campaign_spec(text: str, source: str = "<string>", base_dir: Path | None = None):
    """Parse and validate a spec; the nominal values come from its scenario and the
    default model. Returns ``(CampaignSpec, Scenario)``."""
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.scenarios.scenario import load_scenario, with_duration, with_timestep

    data = parse_toml(text, source)
    for key in data:
        if key not in _TOP_KEYS:
            raise ConfigError(f"{source}: unknown key '{key}'; {nearest(key, _TOP_KEYS)}")
    name = data.get("scenario", "steering")
    if not isinstance(name, str):
        raise ConfigError(f"{source}: scenario = {name!r}: expected a name or a TOML path")
    if base_dir is not None and (name.endswith(".toml") or "/" in name):
        name = str((base_dir / name).resolve()) if not Path(name).is_absolute() else name
    design = data.get("design", "latin_hypercube")
    if design not in DESIGNS:
        raise ConfigError(f"{source}: design = {design!r}: expected one of {', '.join(DESIGNS)}")

    def integer(key, default, minimum):
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ConfigError(f"{source}: {key} = {value!r}: expected an integer >= {minimum}")
        return value

    runs = data.get("runs")
    if design in ("seeds", "latin_hypercube") and runs is None:
        raise ConfigError(f"{source}: runs: required for design {design!r} (N >= 1)")
    if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int) or runs <= 0):
        raise ConfigError(f"{source}: runs = {runs!r}: expected an integer N >= 1")
    duration = data.get("duration_s")
    if duration is not None:
        duration = _number(f"{source}: duration_s", duration, positive=True)
    scenario = with_duration(load_scenario(name), duration, f"{source}: duration_s")
    if scenario.follows_path:
        raise ConfigError(
            f"{source}: scenario = {name!r}: a path-following scenario (it has a [path] table); "
            "the campaign's metrics (yaw MSE, R_a) are those of a steering scenario"
        )
    timestep = data.get("timestep_s")
    if timestep is not None:
        timestep = _number(f"{source}: timestep_s", timestep, positive=True)
    scenario = with_timestep(scenario, timestep, f"{source}: timestep_s")
    table = data.get("parameters", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [parameters] must be a table")
    params = load_vehicle().params
    parameters = tuple(
        _parameter(source, key, value, design, nominal_value(key, params, scenario))
        for key, value in table.items()
    )
    if design == "seeds" and parameters:
        raise ConfigError(
            f"{source}: [parameters] {parameters[0].name}: design 'seeds' varies only the noise "
            "seed; expected no [parameters] (or design 'latin_hypercube', 'grid' or 'list')"
        )
    if design == "grid":
        size = math.prod(len(p.grid_values()) for p in parameters)
        if runs is not None and runs != size:
            raise ConfigError(f"{source}: runs = {runs}: the grid has {size} points")
        runs = size
    if design == "list":
        runs = _list_size(source, parameters, runs)
    spec = CampaignSpec(
        source=source, scenario=name, design=design, runs=int(runs),
        seed=integer("seed", 0, 0), noise_seed0=integer("noise_seed0", 0, 0),
        duration_s=duration, timestep_s=timestep, chunk_size=integer("chunk_size", 100, 1),
        parameters=parameters,
        description=str(data.get("description", "")), text=text,
    )  # fmt: skip
    return spec, scenario


def _list_size(source: str, parameters, runs) -> int:
    """Runs of a ``list`` design: the common length of every parameter's ``values``."""
    if not parameters:
        raise ConfigError(f"{source}: [parameters]: design 'list' needs at least one parameter")
    for p in parameters:
        if p.kind != "values":
            raise ConfigError(
                f"{source}: [parameters] {p.name}: design 'list' takes values = [...] only"
            )
    sizes = {p.name: len(p.values) for p in parameters}
    if len(set(sizes.values())) != 1:
        raise ConfigError(
            f"{source}: [parameters]: design 'list' needs lists of one length, got "
            + ", ".join(f"{k} {v}" for k, v in sizes.items())
        )
    size = next(iter(sizes.values()))
    if runs is not None and runs != size:
        raise ConfigError(f"{source}: runs = {runs}: the lists have {size} values")
    return size


def seed_campaign_spec(scenario: str | Path, runs: int, *, seed0: int = 0,
                       duration_s: float | None = None, chunk_size: int = 10):  # fmt: skip
    """The spec of ``auvsim campaign SCENARIO --runs N``: design ``seeds``, run i with noise
    seed ``seed0 + i``. Returns ``(CampaignSpec, Scenario)``; its text is a spec file.

    A scenario given as a file path is made absolute (the spec travels to Dask workers).
    """
    name = str(scenario)
    if name.endswith(".toml") or "/" in name:
        name = str(Path(name).resolve())
    lines = [f"scenario = {json.dumps(name)}", 'design = "seeds"', f"runs = {int(runs)}",
             f"noise_seed0 = {int(seed0)}", f"chunk_size = {int(chunk_size)}"]  # fmt: skip
    if duration_s is not None:
        lines.append(f"duration_s = {float(duration_s)!r}")
    source = f"campaign {scenario}"
    return parse_campaign_spec("\n".join(lines) + "\n", source)


def is_campaign_spec(name_or_path: str | Path) -> bool:
    """True for an existing TOML file with a top-level ``[parameters]``, ``design`` or
    ``runs`` (keys no scenario file has)."""
    path = Path(name_or_path)
    if path.suffix != ".toml" or not path.is_file():
        return False
    try:
        data = parse_toml(path.read_text(encoding="utf-8"), str(path))
    except ConfigError:
        return False
    return any(key in data for key in ("parameters", "design", "runs"))


def load_campaign_spec(path: str | Path):
    """Read a spec file: ``(CampaignSpec, Scenario)``; errors name the file and key."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: campaign spec not found (expected a TOML file)")
    return parse_campaign_spec(path.read_text(encoding="utf-8"), str(path), path.parent)


def sample(spec: CampaignSpec) -> list[dict]:
    """One dict per run: ``run`` (index), ``noise_seed`` and every varied parameter.

    Seeds: no parameter, ``noise_seed = noise_seed0 + run``; Latin hypercube:
    ``scipy.stats.qmc.LatinHypercube(d, seed=spec.seed)``, one dimension per parameter
    mapped through its inverse CDF; grid: the Cartesian product in the parameters' order (the
    last varies fastest); list: row i takes every parameter's i-th value.
    """
    names = spec.names
    if spec.design == "list":
        columns = [p.values for p in spec.parameters]
    elif spec.design == "grid":
        columns = list(zip(*itertools.product(*(p.grid_values() for p in spec.parameters))))
        if not names:
            columns = []
    else:
        from scipy.stats import qmc

        if names:
            u = qmc.LatinHypercube(d=len(names), seed=spec.seed).random(spec.runs)
            columns = [p.from_unit(u[:, j]) for j, p in enumerate(spec.parameters)]
        else:
            columns = []
    rows = []
    for i in range(spec.runs):
        row = {"run": i, "noise_seed": spec.noise_seed0 + i}
        for name, column in zip(names, columns, strict=True):
            value = column[i]
            row[name] = int(value) if name in INTEGER_PARAMETERS else float(value)
        rows.append(row)
    return rows


def plant_params(row: dict, nominal: VehicleParams, source: str = "campaign") -> VehicleParams:
    """``nominal`` with the row's coefficients and added masses applied."""
    changes = {k: float(v) for k, v in row.items() if k in COEFFICIENT_ORDER}
    for name, total in ADDED_MASS.items():
        if name in row:
            i = TOTAL_INERTIA.index(total)
            value = float(row[name])
            if value < 0:
                raise ConfigError(
                    f"{source}: run {row['run']}: {name} = {value:.6g}: added mass must be "
                    ">= 0 (narrow its range)"
                )
            changes[total] = nominal.rigid_mass_tuple[i] + value
    return nominal.with_coefficients(**changes) if changes else nominal


@dataclass(frozen=True)
class RunInputs:
    """What one vehicle of a campaign gets from its sampled row (:func:`run_inputs`).

    Attributes
    ----------
    params : VehicleParams
        The plant (the row's coefficients and added masses on the nominal ones).
    noise_seed : int
        Seed of the scenario's w1/w2 streams.
    speed_m_s : float
        Surge speed through the water held [m/s].
    position_ned_m : tuple of 3 float
        Initial position, NED [m] (the scenario's ``[start]`` unless sampled).
    yaw_rad : float
        Initial heading [rad] (the scenario's ``[start] yaw_deg`` unless sampled).
    order, wsu, gamma : int, float, float
        Controller setting (the scenario's ``[controller]`` unless sampled).
    ocean : OceanConfig or None
        The run's ocean (:func:`ocean_for`), the row's current in it
        (``current_speed_m_s`` towards ``current_direction_deg``, clockwise from north).
    faults : FaultsConfig or None
        The run's faults: the scenario's ``[faults]`` with the row's fault parameters
        (:func:`auvsim.scenarios.faults_table.faults_with`).
    """

    params: VehicleParams
    noise_seed: int
    speed_m_s: float
    position_ned_m: tuple[float, float, float]
    yaw_rad: float
    order: int
    wsu: float
    gamma: float
    ocean: OceanConfig | None = None
    faults: FaultsConfig | None = None


def run_inputs(row: dict, scenario, nominal: VehicleParams, source: str = "campaign") -> RunInputs:
    """The one place a sampled row becomes a vehicle's inputs (see :class:`RunInputs`)."""
    c, start = scenario.controller, scenario.start
    north, east, down = start.position_ned_m
    ocean = ocean_for(row, scenario, source)
    return RunInputs(
        params=plant_params(row, nominal, source),
        noise_seed=int(row["noise_seed"]),
        speed_m_s=float(row.get("speed_m_s", scenario.run.speed_m_s)),
        position_ned_m=(
            float(row.get("initial_north_m", north)),
            float(row.get("initial_east_m", east)),
            float(down),
        ),  # fmt: skip
        yaw_rad=math.radians(float(row.get("initial_yaw_deg", start.yaw_deg or 0.0))),
        order=int(row.get("order", c.order)),
        wsu=float(row.get("wsu", c.wsu)),
        gamma=float(row.get("gamma", c.gamma)),
        ocean=ocean,
        faults=faults_with(row, scenario.faults, source),
    )
