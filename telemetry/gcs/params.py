"""MAVLink parameter protocol on the vehicle side (https://mavlink.io/en/services/parameter.html).

Imports nothing from :mod:`auvsim`. Every parameter is a ``MAV_PARAM_TYPE_REAL32`` (the
vehicle announces ``MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT``); integer-valued ones are
checked to be whole numbers. :class:`ParamProtocol` answers PARAM_REQUEST_LIST (every
PARAM_VALUE, with index and count), PARAM_REQUEST_READ (by name, or by index when
``param_index >= 0``) and PARAM_SET. A PARAM_SET is checked first against the
:class:`ParamSpec` range, then by the vehicle's ``validate(name, value)`` callback, which
may refuse with a reason: a refused value is answered with PARAM_VALUE carrying the
value kept and a STATUSTEXT saying why, so a ground station shows the old value.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from telemetry.gcs.identity import statustext

PARAM_ID_CHARS = 16


class ParamError(ValueError):
    """A parameter definition is invalid (name too long, default out of range)."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``name`` (<= 16 chars), ``default``, closed range, meaning + unit."""

    name: str
    default: float
    minimum: float
    maximum: float
    description: str
    integer: bool = False

    def __post_init__(self):
        if not 0 < len(self.name) <= PARAM_ID_CHARS or not self.name.isascii():
            raise ParamError(f"parameter name {self.name!r}: expected 1..16 ASCII characters")
        if self.range_problem(self.default):
            raise ParamError(
                f"{self.name}: default {self.default}: {self.range_problem(self.default)}"
            )

    def range_problem(self, value: float) -> str | None:
        """Why ``value`` is outside this parameter's range, or None."""
        if not math.isfinite(value):
            return "not finite"
        if not self.minimum <= value <= self.maximum:
            return f"outside {self.minimum:g}..{self.maximum:g}"
        if self.integer and value != round(value):
            return "not a whole number"
        return None


def decode_param_id(raw) -> str:
    """PARAM_* ``param_id`` as a str (pymavlink gives str or bytes, NUL padded)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]


class ParamProtocol:
    """Parameter store + protocol state; replies are ``(partner, message)`` pairs.

    Parameters
    ----------
    specs : sequence of ParamSpec
        In announcement order (the PARAM_VALUE index).
    validate : callable, optional
        ``validate(name, value) -> None | str``: None accepts (the vehicle applies the
        value at its next control step), a string refuses with that reason.
    system_id, component_id : int
        Ours; requests addressed elsewhere are ignored.
    """

    def __init__(
        self,
        specs: Sequence[ParamSpec],
        validate: Callable[[str, float], str | None] | None = None,
        system_id: int = 1,
        component_id: int = 1,
    ):
        self.specs = {spec.name: spec for spec in specs}
        if len(self.specs) != len(specs):
            raise ParamError("duplicate parameter names")
        self.names = [spec.name for spec in specs]
        self.values = {spec.name: float(spec.default) for spec in specs}
        self.validate = validate
        self.system_id, self.component_id = system_id, component_id
        self.refused: list[tuple[str, float, str]] = []

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def value_message(self, name: str):
        """PARAM_VALUE of ``name`` (current value, REAL32, index, count)."""
        return mavlink.MAVLink_param_value_message(
            name.encode("ascii"), self.values[name], mavlink.MAV_PARAM_TYPE_REAL32,
            len(self.names), self.names.index(name),
        )  # fmt: skip

    def set(self, name: str, value: float) -> str | None:
        """Set a value as PARAM_SET would: None if accepted, else the reason it was refused."""
        spec = self.specs.get(name)
        if spec is None:
            return f"unknown parameter {name!r}"
        value = float(value)
        problem = spec.range_problem(value)
        if problem is None and self.validate is not None:
            problem = self.validate(name, value)
        if problem is not None:
            self.refused.append((name, value, problem))
            return problem
        self.values[name] = value
        return None

    def handle(self, msg, partner) -> list:
        """Replies to one received message (``[]`` if not a parameter message for us)."""
        kind = msg.get_type()
        if not kind.startswith("PARAM_") or kind == "PARAM_VALUE":
            return []
        if msg.target_system not in (0, self.system_id) or msg.target_component not in (
            0, self.component_id, mavlink.MAV_COMP_ID_ALL,
        ):  # fmt: skip
            return []
        if kind == "PARAM_REQUEST_LIST":
            return [(partner, self.value_message(name)) for name in self.names]
        if kind == "PARAM_REQUEST_READ":
            if msg.param_index >= 0:
                if msg.param_index >= len(self.names):
                    return []  # spec: no answer for an unknown parameter
                return [(partner, self.value_message(self.names[msg.param_index]))]
            name = decode_param_id(msg.param_id)
            return [(partner, self.value_message(name))] if name in self.values else []
        if kind == "PARAM_SET":
            name = decode_param_id(msg.param_id)
            if name not in self.values:
                return [(partner, statustext(f"PARAM_SET: unknown parameter {name}"))]
            problem = self.set(name, msg.param_value)
            replies = [(partner, self.value_message(name))]
            if problem is not None:
                text = f"{name} {msg.param_value:g} refused: {problem}"
                replies.append((partner, statustext(text, mavlink.MAV_SEVERITY_ERROR)))
            return replies
        return []
