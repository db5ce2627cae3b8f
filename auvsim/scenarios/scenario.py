"""Scenario files: one TOML format for steering (paper §5.1) and path following (§5.2).

A scenario follows a path because it has a ``[path]`` table; without one it tracks a yaw
schedule (``[reference]``). Every key has a default (the paper's W_su = 1 steering run), so
a user file needs only what it changes::

    description = "free text"

    [run]
    duration_s = 600.0          # > 0 [s]; a path run also stops at the path's end
    speed_m_s = 2.0             # surge speed u > 0 [m/s]
    timestep_s = 0.01           # physics step > 0 [s]
    control_period_s = 0.1      # integer multiple of timestep_s [s]
    seed = 0                    # integer >= 0: same seed, same run

    [controller]
    kind = "nhsf"               # "nhsf" | "linear" | "afpid" | "python" (runs.controller_factory)
    factory = "my_laws:make"    # kind "python" only, and required there: the user's
                                # factory "package.module:function" (controllers.base)
    order = 2                   # Taylor order of the NHSF law, integer >= 1
    wsu = 1.0                   # control weight W_su > 0
    gamma = 1.0                 # L2-gain bound > 0
    fin_limit_deg = 45.0        # rudder (and stern-plane) limit, 0 < . <= 90 [deg]
    # beyond the paper (issue 19; kind "nhsf" only, all off by default):
    integral = false            # integral action: the law also feeds back the integral of
                                # psi - psi_d (and of z - z_d on a 3-D path), anti-windup
    integral_weight = 0.1       # W_i > 0, penalty on that integral [1/s]
    servo_in_model = false      # the fin servo (first order) as a state of the synthesis
    servo_tau_s = 0.2           # its time constant > 0 [s] (model/infante.xml's servo)
    abs_terms = "square"        # v|v|, r|r| in the synthesis: "square" (paper: v^2),
                                # "drop", or "odd" (a (sqrt(a^2 + eps^2) - eps))
    abs_epsilon = 1.0           # eps of "odd" > 0 (m/s for v, rad/s for r)

    [reference]                 # steering only (no [path])
    yaw_deg = [30.0, 10.0, -20.0]   # desired yaw angles [deg], one per switch period
    switch_period_s = 200.0          # > 0 [s]

    [disturbance]               # default: the paper's noise for steering, none for a path
    c_s1 = 1.0                  # w1 into sway (paper Table 2)
    c_s2 = 1.0                  # w1 into yaw rate
    c_s3 = 0.1                  # w2 onto the yaw measurement
    sample_time_s = 0.1         # noise hold time T_s > 0 [s]

    [disturbance.process]       # w1
    kind = "band_limited"       # "band_limited" | "gaussian" | "non_gaussian" | "none"
    psd = 10.0                  # band_limited: PSD >= 0; samples of variance psd / T_s

    [disturbance.measurement]   # w2
    kind = "band_limited"
    psd = 1e-5

    [path]                      # path following: as controllers.paths.path_from_spec accepts
    kind = "expression"         # "straight" | "spline" | "circle" | "expression"
    x = "50*cos(0.02*s)"        # sympy-style expressions in s (expression kind)
    y = "50*sin(0.02*s)"
    z = "10 + 0.02*s"           # depth, positive down [m]
    s_range = [0.0, 600.0]

    [guidance]                  # path following only
    lookahead_m = 10.0          # Xi of eqs. (26)-(27), > 0 [m]
    integral_gain = 0.0         # >= 0: integral line-of-sight (Borhaug, Pavlov and
                                # Pettersen 2008) on the cross-track error; 0 = eq. (26)
    s0 = 0.0                    # initial virtual target; default: the path point
                                # closest to the start
    turn_feedforward = true     # regulate about the steady turn of the path's curvature

    [start]
    position_ned_m = [0.0, 0.0, 0.0]   # [m]
    yaw_deg = 0.0               # default: 0 (steering), the path angle at s0 (path)

    [ocean]                     # optional; without it the water is still (auvsim.physics.ocean)
    seed = 0                    # Gauss-Markov noise seed, integer >= 0
    free_surface = false        # buoyancy and tau_h scale with the submerged hull fraction

    [ocean.current]
    speed_m_s = 0.3             # at the surface (profile factor 1), >= 0 [m/s]
    direction_deg = 90.0        # towards, clockwise from north [deg]
    profile = "power"           # "uniform" | "power" | "table"
    exponent = 0.142857         # power: f = ((D - d) / D)^exponent, > 0
    reference_depth_m = 40.0    # power: D > 0, where the current vanishes [m]
    depth_m = [0.0, 20.0, 40.0] # table: depths, strictly increasing [m] ...
    factor = [1.0, 0.7, 0.0]    # ... and the speed factor at each
    gradient_per_s = [[0.0, 0.0], [0.0, 0.0]]   # d(c_n, c_e)/d(n, e) [1/s]

    [ocean.current.speed]       # optional first-order Gauss-Markov speed (mean speed_m_s)
    sigma = 0.05                # stationary standard deviation >= 0 [m/s]
    correlation_time_s = 60.0   # > 0 [s]
    min = 0.0                   # bounds [m/s] (default 0 and unbounded)
    max = 1.0

    [ocean.current.direction]   # optional Gauss-Markov direction (mean direction_deg)
    sigma_deg = 10.0
    correlation_time_s = 120.0
    min_deg = 60.0              # bounds [deg] (default unbounded)
    max_deg = 120.0

    [ocean.waves]
    kind = "spectrum"           # "spectrum" | "regular" (one Airy wave: height_m, period_s)
    hs_m = 2.0                  # significant height >= 0 [m]
    tp_s = 8.0                  # peak period > 0 [s]
    spectrum = "jonswap"        # "jonswap" | "pierson_moskowitz"
    gamma = 3.3                 # JONSWAP peak enhancement >= 1
    direction_deg = 0.0         # towards, clockwise from north [deg]
    spreading = 0.0             # cos^(2s) spreading exponent s >= 0 (0: long-crested)
    components = 50             # integer >= 1
    seed = 0                    # phases and directions
    height_m = 1.0              # regular: crest-to-trough height >= 0 [m]
    period_s = 9.0              # regular: period > 0 [s]

    [ocean.seafloor]
    depth_m = 40.0              # flat bottom > 0 [m] ...
    grid = "bathymetry.npz"     # ... or a grid (relative to this file; see load_bathymetry)
    contact = true              # the hull collides with it

    [faults]                    # optional: what breaks and when (auvsim.scenarios.faults_table)
    [faults.stuck_fin]
    fin = "rudder"              # "rudder" | "stern"
    onset_s = 60.0              # from then on [s]
    angle_deg = 10.0            # default: where the fin is then

    [link.gcs]                  # optional: the ground-station link's impairment, as
    loss = 0.05                 # --link-impair (auvsim.scenarios.link_table)

Keys per noise kind: band_limited: ``psd`` (default 10 for the process channel, 1e-5 for
the measurement channel), ``mean`` (default 0); gaussian: ``mean``, ``variance``
(required); non_gaussian: ``mean``, ``variance``, ``skewness``, ``kurtosis`` (non-excess,
normal = 3; all but mean required); none: no keys (the channel is off).

:func:`load_scenario` takes a shipped name (``steering``, ``path_circle``, ...; see
:func:`list_scenarios`) or a path to any TOML file. Every error is an
:class:`auvsim.errors.ConfigError` naming the file, the section and key, and the allowed
values or the nearest valid name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path as FilePath

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.faults import FaultsConfig
from auvsim.physics.noise import (
    INTERVAL_GUARD,
    Gaussian,
    HeldNoise,
    MomentMatched,
    band_limited_white_noise,
    spawn_rngs,
)
from auvsim.physics.ocean import OceanConfig
from auvsim.physics.simulator import control_substeps
from auvsim.scenarios.faults_table import parse_faults
from auvsim.scenarios.link_table import VEHICLE_LINKS, parse_link
from auvsim.scenarios.ocean_tables import parse_ocean
from auvsim.scenarios.tomlconfig import (
    Section,
    check_keys,
    nearest,
    parse_toml,
    read_scenario_text,
    shipped_names,
)
from controllers.paths import PathError, ReferencePath, closest_parameter, path_from_spec

__all__ = [
    "ControllerConfig",
    "DisturbanceConfig",
    "GuidanceConfig",
    "NoiseConfig",
    "ReferenceConfig",
    "RunConfig",
    "Scenario",
    "StartConfig",
    "list_scenarios",
    "load_scenario",
    "parse_controller",
    "parse_factory_reference",
    "parse_run",
    "parse_scenario",
]

CONTROLLER_KINDS = ("nhsf", "linear", "afpid", "python")
NOISE_KINDS = ("band_limited", "gaussian", "non_gaussian", "none")
NOISE_KEYS = {
    "band_limited": ("psd", "mean"),
    "gaussian": ("mean", "variance"),
    "non_gaussian": ("mean", "variance", "skewness", "kurtosis"),
    "none": (),
}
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


# ---------------------------------------------------------------------------------------
# the dataclass tree


@dataclass(frozen=True)
class RunConfig:
    """[run]: timing, speed and seed (see the module docstring for ranges)."""

    duration_s: float = 600.0
    speed_m_s: float = 2.0
    timestep_s: float = 0.01
    control_period_s: float = 0.1
    seed: int = 0

    @property
    def control_substeps(self) -> int:
        """Physics steps per control step (validated to be an integer)."""
        return round(self.control_period_s / self.timestep_s)


@dataclass(frozen=True)
class ControllerConfig:
    """[controller]: which law and its design weights.

    ``factory`` is set for kind ``"python"`` only: the user's controller factory as
    ``"package.module:function"`` (see :mod:`controllers.base` for its signature), and
    ``factory_field`` says where it was given, for error messages (``"FILE: [controller]
    factory"`` or a command-line option).
    """

    kind: str = "nhsf"
    order: int = 2
    wsu: float = 1.0
    gamma: float = 1.0
    fin_limit_deg: float = 45.0
    factory: str | None = None
    factory_field: str = field(default="[controller] factory", compare=False)
    integral: bool = False
    integral_weight: float = 0.1
    servo_in_model: bool = False
    servo_tau_s: float = 0.2
    abs_terms: str = "square"
    abs_epsilon: float = 1.0

    @property
    def beyond_paper(self) -> dict:
        """The synthesis options beyond the paper, as keywords of
        :func:`controllers.nhsf.steering_controller` (empty when all are off)."""
        out = {}
        if self.integral:
            out.update(integral=True, integral_weight=self.integral_weight)
        if self.servo_in_model:
            out["servo_tau_s"] = self.servo_tau_s
        if self.abs_terms != "square":
            out["abs_terms"] = self.abs_terms
            if self.abs_terms == "odd":
                out["abs_epsilon"] = self.abs_epsilon
        return out

    @property
    def stateful(self) -> bool:
        """The law keeps state between control steps (integral or servo estimate)."""
        return self.integral or self.servo_in_model

    @property
    def fin_limit_rad(self) -> float:
        """Rudder limit [rad]."""
        return math.radians(self.fin_limit_deg)


@dataclass(frozen=True)
class ReferenceConfig:
    """[reference]: piecewise-constant desired yaw.

    ``yaw_deg[i]`` holds over ``[i T, (i+1) T)`` with ``T = switch_period_s``; the last one
    holds to the end of the run. The vehicle starts at yaw 0, so the first step is at t = 0.
    """

    yaw_deg: tuple[float, ...] = (30.0, 10.0, -20.0)
    switch_period_s: float = 200.0

    def desired_yaw_rad(self, t_s):
        """Desired yaw ψ_d(t) [rad] (scalar or array of times [s])."""
        if isinstance(t_s, float):  # the per-control-step path, without arrays
            i = min(
                max(math.floor(t_s / self.switch_period_s + INTERVAL_GUARD), 0),
                len(self.yaw_deg) - 1,
            )
            return math.radians(self.yaw_deg[i])
        t = np.asarray(t_s, dtype=float)
        i = np.clip(np.floor(t / self.switch_period_s + INTERVAL_GUARD), 0, len(self.yaw_deg) - 1)
        out = np.radians(np.asarray(self.yaw_deg, dtype=float))[i.astype(int)]
        return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class NoiseConfig:
    """[disturbance.process] or [disturbance.measurement]: one noise channel."""

    kind: str = "band_limited"
    psd: float = 0.0
    mean: float = 0.0
    variance: float = 1.0
    skewness: float = 0.0
    kurtosis: float = 3.0

    def distribution(self, sample_time_s: float):
        """The per-sample distribution (see :mod:`auvsim.physics.noise`), ``None`` for kind none."""
        if self.kind == "none":
            return None
        if self.kind == "band_limited":
            return band_limited_white_noise(self.psd, sample_time_s, self.mean)
        if self.kind == "gaussian":
            return Gaussian(self.mean, self.variance)
        return MomentMatched(self.mean, self.variance, self.skewness, self.kurtosis)


@dataclass(frozen=True)
class DisturbanceConfig:
    """[disturbance]: input coefficients and the two noise channels w1, w2 (docs/design.md §6)."""

    c_s1: float = 1.0
    c_s2: float = 1.0
    c_s3: float = 0.1
    sample_time_s: float = 0.1
    process: NoiseConfig = field(default_factory=lambda: NoiseConfig("band_limited", psd=10.0))
    measurement: NoiseConfig = field(default_factory=lambda: NoiseConfig("band_limited", psd=1e-5))

    def make_noises(self, seed: int) -> tuple[HeldNoise | None, HeldNoise | None]:
        """Held noise signals ``(w1, w2)`` from independent streams spawned from ``seed``
        (``None`` for a channel of kind none); call ``w1(t_s)`` for the value at t."""
        rngs = spawn_rngs(seed, 2)
        out = []
        for spec, rng in zip((self.process, self.measurement), rngs, strict=True):
            dist = spec.distribution(self.sample_time_s)
            out.append(None if dist is None else HeldNoise(dist, self.sample_time_s, rng))
        return out[0], out[1]


#: The disturbance of a path scenario without a [disturbance] table: no random input.
QUIET = DisturbanceConfig(process=NoiseConfig("none"), measurement=NoiseConfig("none"))


@dataclass(frozen=True)
class GuidanceConfig:
    """[guidance]: lookahead Xi [m], the initial target parameter (``None``: closest),
    whether the steering law regulates about the steady turn the path's curvature asks
    for (``turn_feedforward``, see :class:`controllers.guidance.TurnFeedforward`) and the
    integral line-of-sight gain sigma (``integral_gain``, 0: the paper's eq. 26; see
    :class:`controllers.guidance.PathFollower`)."""

    lookahead_m: float = 10.0
    s0: float | None = None
    turn_feedforward: bool = True
    integral_gain: float = 0.0


@dataclass(frozen=True)
class StartConfig:
    """[start]: initial position NED [m] and heading [deg] (``None``: 0 when steering, the
    path angle at s0 when following a path)."""

    position_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float | None = None


@dataclass(frozen=True)
class Scenario:
    """One experiment: ``name`` (file stem), ``source`` (file path or "<string>").

    ``path`` (built and validated, with its TOML table ``path_spec``) is set for a
    path-following scenario, whose guidance is the Serret-Frenet law; otherwise
    ``reference`` is the yaw schedule the vehicle tracks.
    """

    name: str
    source: str
    description: str = ""
    run: RunConfig = field(default_factory=RunConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    reference: ReferenceConfig | None = field(default_factory=ReferenceConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    path: ReferencePath | None = None
    path_spec: dict | None = None
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    start: StartConfig = field(default_factory=StartConfig)
    ocean: OceanConfig | None = None
    faults: FaultsConfig | None = None
    link: dict = field(default_factory=dict)  # {"gcs": LinkImpairment} (scenarios.link_table)

    @property
    def follows_path(self) -> bool:
        """True for a path-following scenario (it has a ``[path]`` table)."""
        return self.path is not None

    @property
    def s0(self) -> float:
        """Initial virtual-target parameter: ``[guidance] s0`` or the closest path point."""
        if self.guidance.s0 is not None:
            return self.guidance.s0
        return closest_parameter(self.path, self.start.position_ned_m)

    @property
    def start_yaw_rad(self) -> float | None:
        """``[start] yaw_deg`` [rad], ``None`` if not given."""
        return None if self.start.yaw_deg is None else math.radians(self.start.yaw_deg)


# ---------------------------------------------------------------------------------------
# parsing


def parse_run(source: str, table) -> RunConfig:
    s = Section(source, "run", table, tuple(RunConfig.__dataclass_fields__))
    d = RunConfig()
    timestep = s.positive("timestep_s", d.timestep_s, " s")
    period = s.positive("control_period_s", d.control_period_s, " s")
    try:
        control_substeps(period, timestep)
    except ConfigError as exc:
        raise ConfigError(f"{source}: [run] {exc}") from exc
    return RunConfig(
        duration_s=s.positive("duration_s", d.duration_s, " s"),
        speed_m_s=s.positive("speed_m_s", d.speed_m_s, " m/s"),
        timestep_s=timestep,
        control_period_s=period,
        seed=s.integer("seed", d.seed, 0),
    )


def parse_factory_reference(reference, field_name: str) -> tuple[str, str]:
    """``(module, attribute)`` of a controller factory ``"package.module:function"``.

    ``attribute`` may be dotted (``"module:Class.create"``). ``field_name`` names the key or
    option in the error, e.g. ``"steering.toml: [controller] factory"`` or
    ``"--controller"``.

    Raises
    ------
    auvsim.errors.ConfigError
        Not a string, no ``:``, or either side not a dotted Python name.
    """
    expected = "expected 'package.module:function' (an importable module, ':', the factory's name)"
    if not isinstance(reference, str):
        raise ConfigError(f"{field_name} = {reference!r}: {expected}")
    if ":" not in reference:
        raise ConfigError(f"{field_name} = {reference!r}: no ':' between module and function; "
                          f"{expected}")  # fmt: skip
    module, _, attribute = reference.partition(":")
    for part, what in ((module, "module"), (attribute, "function")):
        if not part or not all(name.isidentifier() for name in part.split(".")):
            raise ConfigError(
                f"{field_name} = {reference!r}: {what} {part!r} is not a dotted Python name; "
                f"{expected}"
            )
    return module, attribute


def parse_controller(source: str, table) -> ControllerConfig:
    fields_ = tuple(f for f in ControllerConfig.__dataclass_fields__ if f != "factory_field")
    s = Section(source, "controller", table, fields_)
    d = ControllerConfig()
    limit = s.number("fin_limit_deg", d.fin_limit_deg)
    if not 0 < limit <= 90:
        raise ConfigError(f"{s.where('fin_limit_deg')} = {limit!r}: expected 0 < . <= 90 deg")
    kind = s.choice("kind", d.kind, CONTROLLER_KINDS)
    factory = s.table.get("factory")
    if kind == "python":
        if factory is None:
            raise ConfigError(
                f"{s.where('factory')}: required for kind 'python' (expected "
                "'package.module:function', see controllers.base)"
            )
        parse_factory_reference(factory, s.where("factory"))
    elif factory is not None:
        raise ConfigError(
            f"{s.where('factory')}: only for kind 'python' (this [controller] has kind '{kind}')"
        )
    beyond = ("integral", "integral_weight", "servo_in_model", "servo_tau_s", "abs_terms",
              "abs_epsilon")  # fmt: skip
    given = [key for key in beyond if key in s.table]
    if given and kind != "nhsf":
        raise ConfigError(
            f"{s.where(given[0])}: only for kind 'nhsf' (this [controller] has kind '{kind}')"
        )
    return ControllerConfig(
        kind=kind,
        order=s.integer("order", d.order, 1),
        wsu=s.positive("wsu", d.wsu),
        gamma=s.positive("gamma", d.gamma),
        fin_limit_deg=limit,
        factory=factory,
        factory_field=s.where("factory"),
        integral=s.boolean("integral", d.integral),
        integral_weight=s.positive("integral_weight", d.integral_weight, " 1/s"),
        servo_in_model=s.boolean("servo_in_model", d.servo_in_model),
        servo_tau_s=s.positive("servo_tau_s", d.servo_tau_s, " s"),
        abs_terms=s.choice("abs_terms", d.abs_terms, ("square", "drop", "odd")),
        abs_epsilon=s.positive("abs_epsilon", d.abs_epsilon),
    )


def _reference(source: str, table) -> ReferenceConfig:
    s = Section(source, "reference", table, tuple(ReferenceConfig.__dataclass_fields__))
    d = ReferenceConfig()
    yaw = s.table.get("yaw_deg", list(d.yaw_deg))
    if (
        not isinstance(yaw, list)
        or not yaw
        or any(isinstance(a, bool) or not isinstance(a, int | float) for a in yaw)
        or not all(math.isfinite(a) for a in yaw)
    ):
        raise ConfigError(
            f"{s.where('yaw_deg')} = {yaw!r}: expected a non-empty list of finite angles [deg]"
        )
    return ReferenceConfig(
        yaw_deg=tuple(float(a) for a in yaw),
        switch_period_s=s.positive("switch_period_s", d.switch_period_s, " s"),
    )


def _noise(source: str, name: str, table, default: NoiseConfig) -> NoiseConfig:
    s = Section(source, name, table, tuple(NoiseConfig.__dataclass_fields__))
    kind = s.choice("kind", default.kind, NOISE_KINDS)
    allowed = NOISE_KEYS[kind]
    for key in s.table:
        if key != "kind" and key not in allowed:
            raise ConfigError(
                f"{s.where(key)}: not used by kind '{kind}' (its keys: "
                f"{', '.join(allowed) or 'none'})"
            )
    required = {"gaussian": ("variance",), "non_gaussian": ("variance", "skewness", "kurtosis")}
    for key in required.get(kind, ()):
        if key not in s.table:
            raise ConfigError(f"{s.where(key)}: required for kind '{kind}'")
    psd_default = default.psd if kind == default.kind else 0.0
    psd = s.number("psd", psd_default)
    if psd < 0:
        raise ConfigError(f"{s.where('psd')} = {psd!r}: expected >= 0 (a power spectral density)")
    spec = NoiseConfig(
        kind=kind,
        psd=psd,
        mean=s.number("mean", 0.0),
        variance=s.positive("variance", 1.0) if "variance" in allowed else 1.0,
        skewness=s.number("skewness", 0.0),
        kurtosis=s.number("kurtosis", 3.0),
    )
    if kind == "non_gaussian":
        bound = spec.skewness**2 + 1.0
        if spec.kurtosis <= bound:
            raise ConfigError(
                f"{s.where('kurtosis')} = {spec.kurtosis!r}: expected kurtosis > skewness² + 1 "
                f"= {bound:.6g} (skewness = {spec.skewness!r}; non-excess, normal = 3)"
            )
        try:
            spec.distribution(1.0)  # fit now, so a bad pair fails at load time
        except ConfigError as exc:
            raise ConfigError(f"{source}: [{name}]: {exc}") from exc
    return spec


def parse_disturbance(source: str, table, d: DisturbanceConfig) -> DisturbanceConfig:
    """[disturbance] and its sub-tables over the defaults ``d`` -> :class:`DisturbanceConfig`."""
    s = Section(source, "disturbance", table, tuple(DisturbanceConfig.__dataclass_fields__))
    return DisturbanceConfig(
        c_s1=s.number("c_s1", d.c_s1),
        c_s2=s.number("c_s2", d.c_s2),
        c_s3=s.number("c_s3", d.c_s3),
        sample_time_s=s.positive("sample_time_s", d.sample_time_s, " s"),
        process=_noise(source, "disturbance.process", s.table.get("process", {}), d.process),
        measurement=_noise(
            source, "disturbance.measurement", s.table.get("measurement", {}), d.measurement
        ),
    )


def _path(source: str, table) -> tuple[ReferencePath, dict]:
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
        integral_gain=_non_negative(s, "integral_gain", 0.0),
    )


def _non_negative(s: Section, key: str, default: float) -> float:
    value = s.number(key, default)
    if value < 0:
        raise ConfigError(f"{s.where(key)} = {value!r}: expected >= 0")
    return value


def _start(source: str, table) -> StartConfig:
    s = Section(source, "start", table, tuple(StartConfig.__dataclass_fields__))
    yaw = s.number("yaw_deg", 0.0) if "yaw_deg" in s.table else None
    return StartConfig(s.vector("position_ned_m", [0.0, 0.0, 0.0], 3, " [m]"), yaw)


_TOP_KEYS = ("description", "run", "controller", "reference", "disturbance", "path",
             "guidance", "start", "ocean", "env", "faults", "link")  # fmt: skip
#: Sections that only one kind of scenario has.
_STEERING_ONLY, _PATH_ONLY = ("reference",), ("guidance",)


def scenario_from_dict(data: dict, name: str = "scenario", source: str = "<dict>") -> Scenario:
    """Build and validate a :class:`Scenario` from an already-parsed TOML table."""
    for key in data:
        if key not in _TOP_KEYS:
            raise ConfigError(
                f"{source}: unknown section or key '{key}'; {nearest(key, _TOP_KEYS)}"
            )
    if "env" in data:  # the learning environments' table: checked here, read by auvsim.envs
        from auvsim.scenarios.env_table import parse_env_table

        parse_env_table(source, data["env"], None if source.startswith("<") else
                        FilePath(source).parent)  # fmt: skip
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"{source}: description = {description!r}: expected a string")
    follows_path = "path" in data
    for key in _STEERING_ONLY if follows_path else _PATH_ONLY:
        if key in data:
            raise ConfigError(
                f"{source}: [{key}] is only for a "
                + ("steering scenario (this one has a [path] table)" if follows_path
                   else "path-following scenario (one with a [path] table)")
            )  # fmt: skip
    parts = dict(
        run=parse_run(source, data.get("run", {})),
        controller=parse_controller(source, data.get("controller", {})),
        disturbance=parse_disturbance(
            source, data.get("disturbance", {}), QUIET if follows_path else DisturbanceConfig()
        ),
        start=_start(source, data.get("start", {})),
        ocean=parse_ocean(source, data["ocean"]) if "ocean" in data else None,
        faults=parse_faults(source, data["faults"]) if "faults" in data else None,
        link=parse_link(source, data.get("link", {}), VEHICLE_LINKS),
    )
    if follows_path:
        path, spec = _path(source, data["path"])
        parts.update(reference=None, path=path, path_spec=spec,
                     guidance=_guidance(source, data.get("guidance", {})))  # fmt: skip
    else:
        parts.update(reference=_reference(source, data.get("reference", {})))
    return Scenario(name=name, source=source, description=description, **parts)


def parse_scenario(text: str, name: str = "scenario", source: str = "<string>") -> Scenario:
    """Parse TOML text into a validated :class:`Scenario`.

    Raises
    ------
    auvsim.errors.ConfigError
        Malformed TOML (message has ``source`` and the line and column), unknown key, or a
        value out of range.
    """
    data = parse_toml(text, source)
    return scenario_from_dict(data, name=name, source=source)


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``auvsim/scenarios/`` (steering and path)."""
    return shipped_names()


def load_scenario(name_or_path: str | FilePath) -> Scenario:
    """Load a shipped scenario by name (e.g. ``"steering"``, ``"beyond/steering_servo"``:
    :func:`auvsim.scenarios.catalogue.onboard_names`) or any TOML file by path.

    Any other string is taken as a path if it ends in ``.toml`` or contains a path
    separator.
    """
    from auvsim.scenarios.catalogue import onboard_names

    text, name, source = read_scenario_text(name_or_path, onboard_names())
    return parse_scenario(text, name=name, source=source)


def with_timestep(scenario, timestep_s: float | None, field_name: str = "timestep_s"):
    """``scenario`` (steering or path) with ``[run] timestep_s`` replaced, if given [s].

    The step is checked as the scenario's own (:func:`parse_run`): finite, > 0, and an
    integer fraction of ``[run] control_period_s``
    (:func:`auvsim.physics.simulator.control_substeps`); ``field_name`` leads the error.
    """
    if timestep_s is None:
        return scenario
    if not (math.isfinite(timestep_s) and timestep_s > 0):
        raise ConfigError(f"{field_name} = {timestep_s}: expected a finite value > 0 s")
    try:
        control_substeps(scenario.run.control_period_s, timestep_s)
    except ConfigError as exc:
        raise ConfigError(f"{field_name}: {exc}") from exc
    return replace(scenario, run=replace(scenario.run, timestep_s=float(timestep_s)))


def with_duration(scenario, duration_s: float | None, field_name: str = "--duration"):
    """``scenario`` (steering or path) with ``[run] duration_s`` replaced, if given [s]."""
    if duration_s is None:
        return scenario
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"{field_name} {duration_s}: expected a finite value > 0 s")
    return replace(scenario, run=replace(scenario.run, duration_s=float(duration_s)))
