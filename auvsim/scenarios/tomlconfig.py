"""Shared helpers of the TOML scenario loaders (:mod:`auvsim.scenarios.scenario`,
:mod:`auvsim.scenarios.path`): typed keys with errors naming ``source: [section] key``,
unknown keys rejected with the nearest valid name, and name-or-path file lookup.

Shipped scenarios live in ``auvsim/scenarios/``.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from auvsim.errors import ConfigError


def nearest(word: str, valid) -> str:
    """``"did you mean 'x'? (valid: a, b, ...)"`` for an unknown ``word``."""
    valid = list(valid)
    best = difflib.get_close_matches(word, valid, n=1, cutoff=0.0)
    hint = f"did you mean '{best[0]}'? " if best else ""
    return f"{hint}(valid: {', '.join(valid)})"


def check_keys(source: str, where: str, table: dict, valid) -> None:
    """Raise :class:`ConfigError` on the first key of ``table`` not in ``valid``."""
    valid = tuple(valid)
    for key in table:
        if key not in valid:
            raise ConfigError(f"{source}: unknown key '{key}' in {where}; {nearest(key, valid)}")


class Section:
    """Reads typed keys out of one TOML table and rejects the ones left over."""

    def __init__(self, source: str, name: str, table: Any, valid: tuple[str, ...]):
        self.source, self.name = source, name
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: [{name}] must be a table, got {type(table).__name__}")
        check_keys(source, f"[{name}]", table, valid)
        self.table = table

    def where(self, key: str) -> str:
        return f"{self.source}: [{self.name}] {key}"

    def number(self, key: str, default: float) -> float:
        value = self.table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{self.where(key)} = {value!r}: expected a number")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{self.where(key)} = {value!r}: expected a finite number")
        return value

    def positive(self, key: str, default: float, unit: str = "") -> float:
        value = self.number(key, default)
        if value <= 0:
            raise ConfigError(f"{self.where(key)} = {value!r}: expected > 0{unit}")
        return value

    def integer(self, key: str, default: int, minimum: int) -> int:
        value = self.table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{self.where(key)} = {value!r}: expected an integer >= {minimum}")
        if value < minimum:
            raise ConfigError(f"{self.where(key)} = {value!r}: expected an integer >= {minimum}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        value = self.table.get(key, default)
        if not isinstance(value, bool):
            raise ConfigError(f"{self.where(key)} = {value!r}: expected true or false")
        return value

    def choice(self, key: str, default: str, choices: tuple[str, ...]) -> str:
        value = self.table.get(key, default)
        if not isinstance(value, str):
            raise ConfigError(f"{self.where(key)} = {value!r}: expected one of {choices}")
        if value not in choices:
            raise ConfigError(
                f"{self.where(key)}: unknown value '{value}'; {nearest(value, choices)}"
            )
        return value

    def vector(self, key: str, default, length: int, unit: str = "") -> tuple[float, ...]:
        """A list of ``length`` finite numbers."""
        value = self.table.get(key, default)
        if (
            not isinstance(value, list | tuple)
            or len(value) != length
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
            or not all(math.isfinite(v) for v in value)
        ):
            raise ConfigError(
                f"{self.where(key)} = {value!r}: expected a list of {length} finite numbers{unit}"
            )
        return tuple(float(v) for v in value)


def parse_toml(text: str, source: str) -> dict:
    """TOML text -> dict; malformed TOML -> :class:`ConfigError` naming ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: malformed TOML: {exc}") from exc


def shipped_dir():
    """The ``auvsim/scenarios`` resource directory."""
    return resources.files("auvsim") / "scenarios"


def shipped_names() -> list[str]:
    """Stems of the shipped ``.toml`` files."""
    return sorted(
        p.name[: -len(".toml")] for p in shipped_dir().iterdir() if p.name.endswith(".toml")
    )


def is_file_reference(name_or_path: str | Path) -> bool:
    """A :class:`Path`, or a string ending in ``.toml`` or containing ``/``."""
    text = str(name_or_path)
    return isinstance(name_or_path, Path) or text.endswith(".toml") or "/" in text


def read_scenario_text(name_or_path: str | Path, names: list[str]) -> tuple[str, str, str]:
    """``(text, name, source)`` of a shipped scenario (one of ``names``) or a TOML file."""
    text_form = str(name_or_path)
    if is_file_reference(name_or_path) and text_form not in names:
        path = Path(name_or_path)
        if not path.is_file():
            raise ConfigError(f"{path}: scenario file not found")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{path}: cannot read scenario file: {exc}") from exc
        return text, path.stem, str(path)
    if text_form not in names:
        raise ConfigError(
            f"unknown scenario '{text_form}'; {nearest(text_form, names)} "
            "-- or give a path to a .toml file"
        )
    resource = shipped_dir() / f"{text_form}.toml"
    return resource.read_text(encoding="utf-8"), text_form, str(resource)
