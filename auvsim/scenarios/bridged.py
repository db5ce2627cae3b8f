"""HIL / SITL scenario files: one TOML file for a run with a real autopilot in the loop.

Shipped: ``auvsim/scenarios/hil/px4_infante.toml`` (``auvsim hil --scenario px4_infante``)
and ``hil/ardusub_infante.toml`` (``auvsim sitl --scenario ardusub_infante``). Every key is
optional; a key the file sets replaces the command's default, and a flag given on the
command line wins over the file. Tables and keys (units in the names):

- ``[autopilot]`` ``kind`` ("px4" | "ardusub", must match the command), ``url`` (px4),
  ``port`` (ardusub), ``duration_s``, ``max_speed_factor``, ``timeout_s``, ``rate_hz`` (px4).
- ``[start]`` ``depth_m``, ``yaw_deg``, ``speed_m_s``, ``at_rest``.
- ``[sensors]`` ``preset`` ("typical" | "off"), ``seed`` and any
  :class:`auvsim.physics.sensors.SensorNoise` field (e.g. ``gyro_bias_sigma``).
- ``[channels]`` px4: ``rudder``, ``stern``, ``thrust`` (0-based output indices) and
  ``rudder_sign``, ``stern_sign``, ``thrust_sign``; ardusub: ``frame`` ("simplerov3" |
  "direct"), the three signs, ``rudder_scale``, ``stern_scale``, ``thrust_scale``,
  ``pwm_min_us``, ``pwm_trim_us``, ``pwm_max_us``.
- ``[gps]`` (px4) ``mode`` ("surface" | "always" | "off"), ``rate_hz``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.physics.sensors import SensorNoise
from auvsim.scenarios.tomlconfig import (
    Section,
    check_keys,
    is_file_reference,
    nearest,
    parse_toml,
)

KINDS = ("px4", "ardusub")
SHIPPED_DIR = Path(__file__).resolve().parent / "hil"
_NOISE_KEYS = tuple(f.name for f in fields(SensorNoise))
_AUTOPILOT = {
    "px4": ("kind", "url", "duration_s", "max_speed_factor", "timeout_s", "rate_hz"),
    "ardusub": ("kind", "port", "duration_s", "max_speed_factor", "timeout_s"),
}
_CHANNELS = {
    "px4": ("rudder", "stern", "thrust", "rudder_sign", "stern_sign", "thrust_sign"),
    "ardusub": (
        "frame", "rudder_sign", "stern_sign", "thrust_sign", "rudder_scale", "stern_scale",
        "thrust_scale", "pwm_min_us", "pwm_trim_us", "pwm_max_us",
    ),
}  # fmt: skip


@dataclass(frozen=True)
class BridgedScenario:
    """A parsed HIL/SITL scenario: its autopilot kind and the command arguments it sets
    (``argparse`` destination names of ``auvsim hil`` / ``auvsim sitl``)."""

    name: str
    kind: str
    arguments: dict = field(default_factory=dict)


def shipped_names() -> list[str]:
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.toml"))


def load_bridged_scenario(name_or_path: str | Path) -> BridgedScenario:
    """A shipped scenario by name (:func:`shipped_names`) or a TOML file by path.

    Raises
    ------
    ConfigError
        Unknown name, unreadable file, or a bad table/key/value (naming file, table, key).
    """
    if is_file_reference(name_or_path):
        text_path = Path(name_or_path)
    elif str(name_or_path) in shipped_names():
        text_path = SHIPPED_DIR / f"{name_or_path}.toml"
    else:
        raise ConfigError(
            f"unknown HIL scenario {str(name_or_path)!r}; "
            f"{nearest(str(name_or_path), shipped_names())} or a path to a .toml file"
        )
    try:
        text = text_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{text_path}: cannot read HIL scenario: {exc}") from None
    return parse_bridged_scenario(text, text_path.stem, str(text_path))


def parse_bridged_scenario(text: str, name: str = "scenario", source: str = "<string>"):
    data = parse_toml(text, source)
    check_keys(source, "the file", data, ("autopilot", "start", "sensors", "channels", "gps"))
    autopilot = data.get("autopilot", {})
    kind = autopilot.get("kind") if isinstance(autopilot, dict) else None
    if kind not in KINDS:
        raise ConfigError(f"{source}: [autopilot] kind = {kind!r}: expected one of {KINDS}")
    args: dict = {}
    a = Section(source, "autopilot", autopilot, _AUTOPILOT[kind])
    if "url" in a.table:
        args["autopilot"] = _string(a, "url")
    if "port" in a.table:
        args["port"] = int(a.number("port", 9002))
    for key, dest in (("duration_s", "duration"), ("max_speed_factor", "max_speed_factor")):
        if key in a.table:
            args[dest] = a.positive(key, 1.0)
    if "timeout_s" in a.table:
        args["timeout"] = a.positive("timeout_s", 1.0)
    if "rate_hz" in a.table:
        args["rate"] = a.positive("rate_hz", 250.0)
    s = Section(
        source, "start", data.get("start", {}), ("depth_m", "yaw_deg", "speed_m_s", "at_rest")
    )
    for key, dest in (("depth_m", "depth"), ("yaw_deg", "yaw"), ("speed_m_s", "speed")):
        if key in s.table:
            args[dest] = s.number(key, 0.0)
    if "at_rest" in s.table:
        args["at_rest"] = _bool(s, "at_rest")
    n = Section(source, "sensors", data.get("sensors", {}), ("preset", "seed", *_NOISE_KEYS))
    if "preset" in n.table:
        args["sensor_noise"] = _choice(n, "preset", ("off", "typical"))
    if "seed" in n.table:
        args["seed"] = int(n.number("seed", 0))
    noise = [f"{k}={n.number(k, 0.0)!r}" for k in _NOISE_KEYS if k in n.table]
    if noise:
        args["noise"] = noise
    c = Section(source, "channels", data.get("channels", {}), _CHANNELS[kind])
    _channels(c, kind, args)
    g = Section(source, "gps", data.get("gps", {}), ("mode", "rate_hz") if kind == "px4" else ())
    if "mode" in g.table:
        args["gps"] = _choice(g, "mode", ("surface", "always", "off"))
    if "rate_hz" in g.table:
        args["gps_rate"] = g.positive("rate_hz", 10.0)
    return BridgedScenario(name, kind, args)


def _channels(c: Section, kind: str, args: dict) -> None:
    names = ("rudder", "stern", "thrust")
    if kind == "px4" and any(k in c.table for k in names):
        defaults = (2, 1, 3)
        args["channels"] = [int(c.number(k, d)) for k, d in zip(names, defaults)]
    if any(f"{k}_sign" in c.table for k in names):
        args["signs"] = [c.number(f"{k}_sign", -1.0 if k == "rudder" else 1.0) for k in names]
    if kind == "ardusub":
        if "frame" in c.table:
            args["frame"] = _choice(c, "frame", ("simplerov3", "direct"))
        if any(f"{k}_scale" in c.table for k in names):
            args["scales"] = [c.positive(f"{k}_scale", 1.0) for k in names]
        pwm = ("pwm_min_us", "pwm_trim_us", "pwm_max_us")
        if any(k in c.table for k in pwm):
            args["pwm_range"] = [c.positive(k, d) for k, d in zip(pwm, (1100, 1500, 1900))]


def _string(section: Section, key: str) -> str:
    value = section.table[key]
    if not isinstance(value, str):
        raise ConfigError(f"{section.where(key)} = {value!r}: expected a string")
    return value


def _bool(section: Section, key: str) -> bool:
    value = section.table[key]
    if not isinstance(value, bool):
        raise ConfigError(f"{section.where(key)} = {value!r}: expected true or false")
    return value


def _choice(section: Section, key: str, valid) -> str:
    value = section.table[key]
    if value not in valid:
        raise ConfigError(f"{section.where(key)} = {value!r}: expected one of {valid}")
    return value


def apply_scenario(args, scenario: BridgedScenario, defaults: dict, command: str) -> None:
    """Set ``args`` from ``scenario`` where the command line left the default."""
    expected = {"hil": "px4", "sitl": "ardusub"}[command]
    if scenario.kind != expected:
        raise ConfigError(
            f"HIL scenario {scenario.name!r} is for {scenario.kind}: run it with "
            f"`auvsim {'hil' if scenario.kind == 'px4' else 'sitl'} --scenario ...`"
        )
    for dest, value in scenario.arguments.items():
        if getattr(args, dest) == defaults.get(dest):
            setattr(args, dest, value)
