"""Argument types and checks shared by the commands: each bad value is one line that names
the option and what was expected, before anything runs."""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

from auvsim.errors import ConfigError


def positive_int(text: str) -> int:
    """An integer >= 1 (``--steps``, ``--repeats``, ``--runs``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (rates, durations [s])."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def check_output_dir(path: Path, option: str = "--out") -> Path:
    """Create ``path`` if needed and prove it writable, so that a run does not end in an
    unwritable directory; raises :class:`ConfigError` naming ``option``."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise ConfigError(f"{option} {path}: not a writable directory ({exc.strerror})") from exc
    return path
