"""The one call signature every runtime controller shares."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Controller(Protocol):
    """A feedback law ``command = controller(t_s, x)``.

    ``x`` is the plane's error state, e.g. steering ``[v, r, psi - psi_d]`` (m/s, rad/s,
    rad, yaw error wrapped to (-pi, pi]) or diving ``[w, q, theta, z - z_d]``. The return
    value is the actuator command [rad], already saturated at the controller's limit.
    """

    def __call__(self, t_s: float, x: np.ndarray) -> float: ...

    def reset(self) -> None:
        """Forget any internal state (integrators, filters) before a new run."""


def saturate(value: float, limit: float) -> float:
    """Clip ``value`` to ``[-limit, limit]``; NaN stays NaN (so the simulator sees it)."""
    if value != value:  # NaN: min/max would silently turn it into a limit
        return value
    return max(-limit, min(limit, value))


class LinearStateFeedback:
    """``u = sat(-K x)``: a stateless linear law (the first-order H-infinity law, stand-ins).

    Parameters
    ----------
    gain : array_like
        Row gain K, same length as x.
    limit_rad : float
        Actuator saturation [rad].
    """

    def __init__(self, gain, limit_rad: float):
        self.gain = np.asarray(gain, dtype=float)
        if limit_rad <= 0:
            raise ValueError(f"limit_rad = {limit_rad}: expected > 0")
        self.limit_rad = float(limit_rad)

    def __call__(self, t_s: float, x: np.ndarray) -> float:
        return saturate(-float(self.gain @ x), self.limit_rad)

    def reset(self) -> None:
        pass
