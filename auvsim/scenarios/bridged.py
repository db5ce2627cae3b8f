"""Bridged scenario files: one TOML file for a run with a real autopilot in the loop.

Shipped in ``auvsim/scenarios/autopilot/``: ``px4_infante.toml`` (``auvsim hil
px4_infante``) and ``ardusub_infante.toml`` (``auvsim sitl ardusub_infante``). Every key is
optional: a key the file sets replaces the command's default, and a flag given on the
command line wins over the file. Tables and keys (units in the names):

- ``description``: one line, shown by ``auvsim run --list``.
- ``[autopilot]`` ``kind`` ("px4" | "ardusub", must match the command), ``url`` (where the
  autopilot is: px4 ``tcpin:``/``udpin:``/``tcp:``/``udpout:HOST:PORT``, ardusub
  ``udpin:HOST:PORT``), ``duration_s``, ``speed_factor`` (at most this many times real
  time, or ``"max"``: as fast as the autopilot answers), ``timeout_s``, ``rate_hz`` (px4).
- ``[start]`` ``depth_m``, ``yaw_deg``, ``speed_m_s``, ``at_rest``.
- ``[sensors]`` ``preset`` ("typical" | "off"), ``seed`` (of the sensor noise) and any
  :class:`auvsim.physics.inertial_sensors.SensorNoise` field (e.g. ``gyro_bias_sigma``).
- ``[channels]`` px4: ``rudder``, ``stern``, ``thrust`` (0-based output indices) and
  ``rudder_sign``, ``stern_sign``, ``thrust_sign``; ardusub: ``frame`` ("simplerov5" |
  "simplerov3" | "direct"), the three signs, ``rudder_scale``, ``stern_scale``, ``thrust_scale``,
  ``pwm_min_us``, ``pwm_trim_us``, ``pwm_max_us``.
- ``[gps]`` (px4) ``mode`` ("surface" | "always" | "off"), ``rate_hz``.
- ``[disturbance]`` and ``[ocean]``: the world, as in every scenario
  (:mod:`auvsim.scenarios.scenario`): the paper's w1 on the hull and w2 in the yaw the
  autopilot's compass reads; currents, waves, the free surface and the seafloor (whose
  depth the DVL's bottom lock sees). Without them: no disturbance, still water.
- ``[faults]``: what breaks and when (:mod:`auvsim.scenarios.faults_table`), as in every
  scenario: the world applies it to the autopilot's commands and instruments.
- ``[link.autopilot]``: the autopilot link's impairment (:mod:`auvsim.scenarios.link_table`),
  as ``--link-impair``, which replaces it.
- ``[navigation]`` the underwater navigation instruments (:mod:`auvsim.physics.navigation_sensors`,
  fed as :mod:`telemetry.autopilots.navigation` says): ``dvl`` ("a50" | "off"),
  ``usbl`` ("ugps_g2" | "off") (the DVL locks on the world's seafloor, ``[ocean.seafloor]``
  altitude gate) and (ardusub) ``url``, the MAVLink port of SITL they go to
  (``tcp:127.0.0.1:5762``, SERIAL1).

:func:`load_bridged_scenario` returns a :class:`BridgedScenario` of typed settings, each
None where the file is silent; :func:`merged` lays one such set over another (the command
line's over the file's over the command's defaults).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.physics.faults import FaultsConfig
from auvsim.physics.inertial_sensors import SensorNoise
from auvsim.physics.ocean import OceanConfig, SeafloorConfig
from auvsim.scenarios.faults_table import parse_faults
from auvsim.scenarios.link_table import AUTOPILOT_LINKS, parse_link
from auvsim.scenarios.scenario import QUIET, DisturbanceConfig, parse_disturbance, parse_ocean
from auvsim.scenarios.tomlconfig import (
    Section,
    check_keys,
    is_file_reference,
    nearest,
    parse_toml,
    shipped_dir,
)

KINDS = ("px4", "ardusub")
#: The command that flies each kind.
COMMANDS = {"px4": "hil", "ardusub": "sitl"}
FRAMES = ("simplerov5", "simplerov3", "direct")
GPS_MODES = ("surface", "always", "off")
SENSOR_PRESETS = ("off", "typical")
DVL_MODELS = ("a50", "off")
USBL_MODELS = ("ugps_g2", "off")
NOISE_KEYS = tuple(f.name for f in fields(SensorNoise))
_AUTOPILOT = {
    "px4": ("kind", "url", "duration_s", "speed_factor", "timeout_s", "rate_hz"),
    "ardusub": ("kind", "url", "duration_s", "speed_factor", "timeout_s"),
}
_CHANNELS = {
    "px4": ("rudder", "stern", "thrust", "rudder_sign", "stern_sign", "thrust_sign"),
    "ardusub": (
        "frame", "rudder_sign", "stern_sign", "thrust_sign", "rudder_scale", "stern_scale",
        "thrust_scale", "pwm_min_us", "pwm_trim_us", "pwm_max_us",
    ),
}  # fmt: skip
_ACTUATORS = ("rudder", "stern", "thrust")


@dataclass(frozen=True)
class AutopilotSettings:
    """``[autopilot]``: where the autopilot is and how long and fast the run goes.

    ``speed_factor`` is at most that many times real time; ``math.inf`` is as fast as the
    autopilot answers. ``timeout_s`` is the autopilot silence before the fail-safe [s],
    ``rate_hz`` the sensor (= control) rate of a PX4 run.
    """

    url: str | None = None
    duration_s: float | None = None
    speed_factor: float | None = None
    timeout_s: float | None = None
    rate_hz: float | None = None


@dataclass(frozen=True)
class StartSettings:
    """``[start]``: depth [m], heading [deg], surge speed [m/s], at rest (zero thrust)."""

    depth_m: float | None = None
    yaw_deg: float | None = None
    speed_m_s: float | None = None
    at_rest: bool | None = None


@dataclass(frozen=True)
class SensorSettings:
    """``[sensors]``: noise preset, seed of the sensor noise and per-field overrides
    (:class:`auvsim.physics.inertial_sensors.SensorNoise` field name -> value, merged key by
    key)."""

    preset: str | None = None
    seed: int | None = None
    overrides: dict[str, float] = field(default_factory=dict)

    def noise(self, where: str = "[sensors]") -> SensorNoise:
        """The :class:`SensorNoise` of the preset with the overrides applied."""
        try:
            return SensorNoise.from_mapping(
                {"preset": self.preset or "off", **self.overrides}, where
            )
        except ValueError as exc:
            raise ConfigError(str(exc)) from None


@dataclass(frozen=True)
class ChannelSettings:
    """``[channels]``: the actuator map, each triple in (rudder, stern plane, thrust) order.

    ``outputs`` are PX4's 0-based output indices, ``signs`` and ``scales`` multiply each
    channel, ``pwm_range_us`` is ArduSub's motor (min, trim, max) [us], ``frame`` its mixer.
    """

    outputs: tuple[int, int, int] | None = None
    signs: tuple[float, float, float] | None = None
    scales: tuple[float, float, float] | None = None
    pwm_range_us: tuple[float, float, float] | None = None
    frame: str | None = None


@dataclass(frozen=True)
class GpsSettings:
    """``[gps]``: when HIL_GPS is sent (``mode``) and how often [Hz]."""

    mode: str | None = None
    rate_hz: float | None = None


@dataclass(frozen=True)
class NavigationSettings:
    """``[navigation]``: DVL and USBL models (``"off"``: none) and, for ArduSub, the MAVLink
    URL the readings go to. The DVL locks on the world's seafloor (``[ocean.seafloor]``)."""

    dvl: str | None = None
    usbl: str | None = None
    url: str | None = None

    @property
    def enabled(self) -> bool:
        return (self.dvl or "off") != "off" or (self.usbl or "off") != "off"

    def suite(self, seed: int, ocean: OceanConfig | None, gps_max_depth_m: float = 0.3):
        """The :class:`auvsim.physics.navigation_sensors.NavigationSuite` of these settings
        (None if both instruments are off); a DVL needs the world's seafloor (``ocean``)."""
        from auvsim.physics import navigation_sensors

        if not self.enabled:
            return None
        if self.dvl == "a50" and (ocean is None or ocean.seafloor is None):
            raise ConfigError(
                f"[navigation] dvl = {self.dvl!r} locks on the seafloor: set [ocean.seafloor] "
                "depth_m (or --seafloor-depth M)"
            )
        return navigation_sensors.NavigationSuite(
            seed,
            dvl=navigation_sensors.DVL_A50 if self.dvl == "a50" else None,
            usbl=navigation_sensors.USBL_UGPS_G2 if self.usbl == "ugps_g2" else None,
            gps_max_depth_m=gps_max_depth_m,
        )


@dataclass(frozen=True)
class BridgedScenario:
    """A run with an autopilot in the loop; every setting None where it is not set."""

    name: str
    kind: str
    autopilot: AutopilotSettings = AutopilotSettings()
    start: StartSettings = StartSettings()
    sensors: SensorSettings = SensorSettings()
    channels: ChannelSettings = ChannelSettings()
    gps: GpsSettings = GpsSettings()
    navigation: NavigationSettings = NavigationSettings()
    disturbance: DisturbanceConfig | None = None
    ocean: OceanConfig | None = None
    faults: FaultsConfig | None = None
    link: dict | None = None  # {"autopilot": LinkImpairment} (scenarios.link_table)


#: Settings replaced as a whole by a later layer (not merged key by key).
_WHOLE = ("disturbance", "ocean", "faults", "link")


def merged(base, override):
    """``base`` with every setting of ``override`` that is not None (recursively through
    the tables; sensor overrides key by key). Used as ``merged(merged(defaults, file),
    flags)``: flags win over the file, the file over the defaults."""
    changes = {}
    for f in fields(override):
        if f.name in ("name", "kind"):
            continue
        value, old = getattr(override, f.name), getattr(base, f.name)
        if f.name in _WHOLE:
            if value is not None:
                changes[f.name] = value
        elif dataclasses.is_dataclass(value):
            changes[f.name] = merged(old, value)
        elif isinstance(value, dict):
            changes[f.name] = {**old, **value}
        elif value is not None:
            changes[f.name] = value
    return dataclasses.replace(base, **changes)


def with_seafloor(ocean: OceanConfig | None, depth_m: float | None) -> OceanConfig | None:
    """``ocean`` with a flat seafloor at ``depth_m`` [m] (None: unchanged; no ocean: one
    with only that seafloor)."""
    if depth_m is None:
        return ocean
    if not (math.isfinite(depth_m) and depth_m > 0):
        raise ConfigError(f"seafloor depth {depth_m!r}: expected a depth > 0 m")
    floor = SeafloorConfig(depth_m=float(depth_m))
    return dataclasses.replace(ocean or OceanConfig(), seafloor=floor)


def shipped_names() -> list[str]:
    return sorted(p.name[: -len(".toml")] for p in _shipped().iterdir() if p.name.endswith(".toml"))


def _shipped():
    return shipped_dir() / "autopilot"


def load_bridged_scenario(name_or_path: str | Path) -> BridgedScenario:
    """A shipped scenario by name (:func:`shipped_names`) or a TOML file by path.

    Raises
    ------
    ConfigError
        Unknown name, unreadable file, or a bad table/key/value (naming file, table, key).
    """
    if is_file_reference(name_or_path):
        path = Path(name_or_path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) else exc
            raise ConfigError(f"{path}: cannot read the scenario file ({reason})") from None
        return parse_bridged_scenario(text, path.stem, str(path))
    name = str(name_or_path)
    if name not in shipped_names():
        raise ConfigError(
            f"unknown autopilot scenario {name!r}; {nearest(name, shipped_names())} "
            "or a path to a .toml file"
        )
    resource = _shipped() / f"{name}.toml"
    return parse_bridged_scenario(resource.read_text(encoding="utf-8"), name, str(resource))


def parse_bridged_scenario(text: str, name: str = "scenario", source: str = "<string>"):
    """The :class:`BridgedScenario` of TOML ``text`` (``source`` names it in errors)."""
    data = parse_toml(text, source)
    check_keys(
        source, "the file", data,
        ("description", "autopilot", "start", "sensors", "channels", "gps", "navigation",
         "disturbance", "ocean", "faults", "link"),
    )  # fmt: skip
    table = data.get("autopilot", {})
    kind = table.get("kind") if isinstance(table, dict) else None
    if kind not in KINDS:
        raise ConfigError(f"{source}: [autopilot] kind = {kind!r}: expected one of {KINDS}")
    a = Section(source, "autopilot", table, _AUTOPILOT[kind])
    autopilot = AutopilotSettings(
        url=_string(a, "url") if "url" in a.table else None,
        duration_s=_positive(a, "duration_s"),
        speed_factor=_speed_factor(a) if "speed_factor" in a.table else None,
        timeout_s=_positive(a, "timeout_s"),
        rate_hz=_positive(a, "rate_hz"),
    )
    s = Section(
        source, "start", data.get("start", {}), ("depth_m", "yaw_deg", "speed_m_s", "at_rest")
    )
    start = StartSettings(
        depth_m=_number(s, "depth_m"),
        yaw_deg=_number(s, "yaw_deg"),
        speed_m_s=_number(s, "speed_m_s"),
        at_rest=s.boolean("at_rest", False) if "at_rest" in s.table else None,
    )
    n = Section(source, "sensors", data.get("sensors", {}), ("preset", "seed", *NOISE_KEYS))
    sensors = SensorSettings(
        preset=n.choice("preset", "off", SENSOR_PRESETS) if "preset" in n.table else None,
        seed=n.integer("seed", 0, 0) if "seed" in n.table else None,
        overrides={k: n.number(k, 0.0) for k in NOISE_KEYS if k in n.table},
    )
    channels = _channels(Section(source, "channels", data.get("channels", {}), _CHANNELS[kind]))
    g = Section(source, "gps", data.get("gps", {}), ("mode", "rate_hz") if kind == "px4" else ())
    gps = GpsSettings(
        mode=g.choice("mode", "surface", GPS_MODES) if "mode" in g.table else None,
        rate_hz=_positive(g, "rate_hz"),
    )
    if "seafloor_depth_m" in data.get("navigation", {}):
        raise ConfigError(
            f"{source}: [navigation] seafloor_depth_m: the seafloor is the world's; set "
            "[ocean.seafloor] depth_m instead"
        )
    keys = ("dvl", "usbl", *(("url",) if kind == "ardusub" else ()))
    v = Section(source, "navigation", data.get("navigation", {}), keys)
    navigation = NavigationSettings(
        dvl=v.choice("dvl", "off", DVL_MODELS) if "dvl" in v.table else None,
        usbl=v.choice("usbl", "off", USBL_MODELS) if "usbl" in v.table else None,
        url=_string(v, "url") if "url" in v.table else None,
    )
    disturbance = None
    if "disturbance" in data:
        disturbance = parse_disturbance(source, data["disturbance"], QUIET)
    ocean = parse_ocean(source, data["ocean"]) if "ocean" in data else None
    faults = parse_faults(source, data["faults"]) if "faults" in data else None
    link = parse_link(source, data["link"], AUTOPILOT_LINKS) if "link" in data else None
    return BridgedScenario(name, kind, autopilot, start, sensors, channels, gps, navigation,
                           disturbance, ocean, faults, link)  # fmt: skip


def _channels(c: Section) -> ChannelSettings:
    def triple(keys, defaults, read):
        if not any(k in c.table for k in keys):
            return None
        return tuple(read(k, d) for k, d in zip(keys, defaults, strict=True))

    outputs = triple(_ACTUATORS, (2, 1, 3), lambda k, d: c.integer(k, d, 0))
    signs = triple([f"{k}_sign" for k in _ACTUATORS], (-1.0, 1.0, 1.0), c.number)
    scales = triple([f"{k}_scale" for k in _ACTUATORS], (1.0, 1.0, 1.0), c.positive)
    pwm = triple(("pwm_min_us", "pwm_trim_us", "pwm_max_us"), (1100, 1500, 1900), c.positive)
    frame = c.choice("frame", "simplerov3", FRAMES) if "frame" in c.table else None
    return ChannelSettings(outputs, signs, scales, pwm, frame)


def _number(section: Section, key: str) -> float | None:
    return section.number(key, 0.0) if key in section.table else None


def _positive(section: Section, key: str) -> float | None:
    return section.positive(key, 1.0) if key in section.table else None


def _speed_factor(section: Section) -> float:
    """A number > 0 or ``"max"`` (-> inf: as fast as the autopilot answers)."""
    if section.table["speed_factor"] == "max":
        return math.inf
    try:
        return section.positive("speed_factor", 1.0)
    except ConfigError:
        value = section.table["speed_factor"]
        raise ConfigError(
            f'{section.where("speed_factor")} = {value!r}: expected a number > 0 or "max"'
        ) from None


def _string(section: Section, key: str) -> str:
    value = section.table[key]
    if not isinstance(value, str):
        raise ConfigError(f"{section.where(key)} = {value!r}: expected a string")
    return value


def check_kind(scenario: BridgedScenario, command: str) -> None:
    """Refuse a scenario for another autopilot than ``command``'s."""
    if COMMANDS[scenario.kind] != command:
        raise ConfigError(
            f"scenario {scenario.name!r} is for {scenario.kind}: run it with "
            f"`auvsim {COMMANDS[scenario.kind]} {scenario.name}`"
        )
