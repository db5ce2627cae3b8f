"""Angle arithmetic shared by the control laws (and re-exported by :mod:`auvsim.physics.frames`)."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(angle_rad):
    """Wrap an angle (or array of angles) to (-pi, pi] [rad]."""
    if isinstance(angle_rad, float | int):  # the per-step path: no numpy overhead
        wrapped = math.remainder(angle_rad, 2 * math.pi)
        return wrapped + 2 * math.pi if wrapped <= -math.pi else wrapped
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle_rad, dtype=float), 2 * np.pi)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped
